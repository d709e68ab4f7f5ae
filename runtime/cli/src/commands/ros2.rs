//! `tellegen ros2`: the arm on a ROS 2 domain beside a running set (read-only), as rmw_zenoh's
//! nodes see it (`tellegen_ros2::role`).

use anyhow::{Context, Result};
use tellegen_launch::SetConfig;
use tellegen_ros2::role::{self, Ros2Config};
use tellegen_transport::{Mode, ZenohConfig};

use super::daemon::{Conn, serve};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Where the ROS domain's Zenoh router listens (repeatable; rmw_zenohd's default).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/localhost:7447")]
    domain_connect: Vec<String>,
    /// Where the node listens for the domain's other nodes (rmw_zenoh's nodes connect to each
    /// other directly once the router told them of each other; default: an ephemeral TCP port
    /// on loopback).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:0")]
    domain_listen: Vec<String>,
    /// `ROS_DOMAIN_ID` (default: the environment's `ROS_DOMAIN_ID`, else 0).
    #[arg(long, value_name = "ID")]
    domain_id: Option<u32>,
    /// The node's namespace.
    #[arg(long, default_value = "/")]
    namespace: String,
    /// The node's name (default: `tellegen_<robot>`).
    #[arg(long)]
    node: Option<String>,
    /// Publish joint states, transforms and reactions at most this often [Hz] (default: each
    /// one the bridge sends).
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
}

pub fn run(a: Args, set: SetConfig) -> Result<()> {
    if let Some(hz) = a.rate {
        anyhow::ensure!(
            hz.is_finite() && hz > 0.0,
            "--rate {hz}: must be a positive rate"
        );
    }
    anyhow::ensure!(
        a.namespace.starts_with('/'),
        "--namespace {}: a ROS namespace starts with `/`",
        a.namespace
    );
    let (set, transport) = a.conn.remote(set, "monitor")?;
    let description = match &set.model_file {
        Some(p)
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("urdf")) =>
        {
            Some(std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        }
        _ => None,
    };
    let domain_id = match (a.domain_id, std::env::var("ROS_DOMAIN_ID")) {
        (Some(id), _) => id,
        (None, Ok(v)) => v
            .trim()
            .parse()
            .with_context(|| format!("ROS_DOMAIN_ID={v}: not a domain id (0 to 232)"))?,
        (None, Err(_)) => 0,
    };
    // rmw_zenoh's session default: a peer that finds the others through the router, no
    // multicast
    let domain = ZenohConfig {
        mode: Mode::Peer,
        connect: a.domain_connect.clone(),
        listen: a.domain_listen.clone(),
        ..ZenohConfig::default()
    };
    let config = Ros2Config {
        set: transport.zenoh,
        node: a
            .node
            .clone()
            .unwrap_or_else(|| Ros2Config::default_node(&set.robot)),
        robot: set.robot,
        model: set.model,
        description,
        domain,
        domain_id,
        namespace: a.namespace,
        rate_hz: a.rate,
    };
    let report = serve(|stop| async move {
        let ready = |d: &tellegen_ros2::domain::Domain| {
            let n = d.node();
            println!(
                "ros2: node {}{} on ROS domain {} (session {}), connecting to {}",
                n.namespace.trim_end_matches('/'),
                format_args!("/{}", n.name),
                n.domain,
                n.zid,
                a.domain_connect.join(", ")
            );
        };
        Ok(role::run(config, ready, stop).await?)
    })?;
    println!("ros2: {report}");
    Ok(())
}
