//! `tellegen foxglove`: the arm live in the Foxglove app, beside a running set (read-only),
//! through the Foxglove SDK's WebSocket server (`tellegen_dashboards::foxglove`).

use anyhow::Result;
use tellegen_dashboards::foxglove::{self, FoxgloveConfig};
use tellegen_launch::SetConfig;

use super::connection::{Remote, serve};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub(crate) remote: Remote,
    /// Address of the WebSocket server (loopback by default, the app's default port; every
    /// user of the host can connect to it, the protocol has no access control).
    #[arg(long, default_value = "127.0.0.1:8765")]
    listen: std::net::SocketAddr,
    /// Send joint states, transforms and reactions at most this often \[Hz\] (default: each
    /// one the bridge sends).
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
}

pub fn run(a: Args, set: SetConfig) -> Result<()> {
    if let Some(rate) = a.rate {
        anyhow::ensure!(
            rate.is_finite() && rate > 0.0,
            "--rate {rate}: must be a positive number of messages a second"
        );
    }
    let (set, transport) = a.remote.client(set, "monitor")?;
    let robot = set.robot.clone();
    let config = FoxgloveConfig {
        zenoh: transport.zenoh,
        description: super::ros2::description(&set)?,
        robot: set.robot,
        model: set.model,
        listen: a.listen,
        rate_hz: a.rate,
    };
    let report = serve(|stop| async move {
        let ready = |addr| {
            println!(
                "foxglove: {robot} on ws://{addr} (Ctrl-C to stop; open it in Foxglove with \
                 \"Open connection\"; every user of this host can read it)"
            )
        };
        Ok(foxglove::run(config, ready, stop).await?)
    })?;
    println!("foxglove: {report}");
    Ok(())
}
