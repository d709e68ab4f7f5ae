//! `tellegen ros2`: the arm on a ROS 2 domain beside a running set (read-only), as rmw_zenoh's
//! nodes see it (`tellegen_ros2::role`).

use anyhow::{Context, Result};
use tellegen_launch::SetConfig;
use tellegen_ros2::role::{self, Ros2Config};
use tellegen_ros2::wire::Distro;

use super::connection::{Conn, serve};

/// Each option in place of the set file's `[ros2]` key (docs/ros2.md), whose defaults it
/// shows.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Where the ROS domain's Zenoh router listens (repeatable; default: tcp/localhost:7447,
    /// rmw_zenohd's).
    #[arg(long, value_name = "ENDPOINT")]
    domain_connect: Vec<String>,
    /// Where the node listens for the domain's other nodes (rmw_zenoh's nodes connect to each
    /// other directly once the router told them of each other; default: tcp/127.0.0.1:0).
    #[arg(long, value_name = "ENDPOINT")]
    domain_listen: Vec<String>,
    /// `ROS_DOMAIN_ID` (default: the environment's `ROS_DOMAIN_ID`, else the set file's, else
    /// 0).
    #[arg(long, value_name = "ID")]
    domain_id: Option<u32>,
    /// Whose rmw_zenoh the wire follows: jazzy (and later) or humble (no type hashes; default:
    /// jazzy).
    #[arg(long, value_parser = parse_distro)]
    distro: Option<Distro>,
    /// The node's namespace (default: /).
    #[arg(long)]
    namespace: Option<String>,
    /// The node's name (default: `tellegen_<robot>`).
    #[arg(long)]
    node: Option<String>,
    /// Publish joint states, transforms and reactions at most this often \[Hz\] (default: each
    /// one the bridge sends).
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
    /// Take joint trajectories on `/tellegen/<robot>/joint_trajectory` (the set file's `[ros2]
    /// commands`): only on a domain the set file secures (`[ros2.tls]`, `access_control`).
    #[arg(long)]
    commands: bool,
}

pub fn run(a: Args, set: SetConfig) -> Result<()> {
    // as a process of a set, it ends with the launcher, as the set's other processes do: a
    // role that outlived it would go on answering for the arm on the ROS domain (and, taking
    // commands, sending tasks to whatever set runs there next)
    tellegen_launch::launcher::bind_to_launcher()?;
    let from_environment = match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) => Some(
            v.trim()
                .parse()
                .with_context(|| format!("ROS_DOMAIN_ID={v}: not a domain id (0 to 232)"))?,
        ),
        Err(_) => None,
    };
    let mut ros2 = set.ros2.clone().unwrap_or_default();
    if !a.domain_connect.is_empty() {
        ros2.connect = a.domain_connect;
    }
    if !a.domain_listen.is_empty() {
        ros2.listen = a.domain_listen;
    }
    ros2.domain_id = a.domain_id.or(from_environment).unwrap_or(ros2.domain_id);
    ros2.namespace = a.namespace.unwrap_or(ros2.namespace);
    ros2.distro = a.distro.unwrap_or(ros2.distro);
    ros2.node = a.node.or(ros2.node);
    ros2.rate_hz = a.rate.or(ros2.rate_hz);
    ros2.commands |= a.commands;
    ros2.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    // commands go to the planner as tasks, which a secured set grants `cli` (and the launcher)
    let identity = match ros2.commands {
        true => "cli",
        false => "monitor",
    };
    let (set, transport) = a.conn.remote(set, identity)?;
    let description = description(&set)?;
    let domain = ros2.domain();
    let config = Ros2Config {
        set: transport.zenoh,
        node: ros2
            .node
            .clone()
            .unwrap_or_else(|| Ros2Config::default_node(&set.robot)),
        robot: set.robot,
        model: set.model,
        description,
        domain,
        domain_id: ros2.domain_id,
        distro: ros2.distro,
        namespace: ros2.namespace,
        rate_hz: ros2.rate_hz,
        commands: ros2.commands,
    };
    let report = serve(|stop| async move {
        let ready = |d: &tellegen_ros2::domain::Domain| {
            let n = d.node();
            println!(
                "ros2: node {}{} on ROS domain {} (session {}), connecting to {}{}",
                n.namespace.trim_end_matches('/'),
                format_args!("/{}", n.name),
                n.domain,
                n.zid,
                ros2.connect.join(", "),
                match ros2.commands {
                    true => "; taking joint trajectories and FollowJointTrajectory goals",
                    false => "; read-only",
                }
            );
        };
        Ok(role::run(config, ready, stop).await?)
    })?;
    println!("ros2: {report}");
    Ok(())
}

/// The URDF text of the set's model file, if it is one (else the description is generated).
pub(crate) fn description(set: &SetConfig) -> Result<Option<String>> {
    match &set.model_file {
        Some(p)
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("urdf")) =>
        {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Ok(Some(text))
        }
        _ => Ok(None),
    }
}

/// A distribution as the set file names it (`Distro`'s serde names, the one list).
fn parse_distro(s: &str) -> Result<Distro, String> {
    use serde::Deserialize;
    use serde::de::value::{Error, StrDeserializer};
    Distro::deserialize(StrDeserializer::<Error>::new(s)).map_err(|e| e.to_string())
}
