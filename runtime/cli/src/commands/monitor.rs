//! `tellegen record`, `replay`, `plot`: MCAP recordings of a running set, read-only.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use tellegen_dashboards::{mirror, plots, record, recording, replay, top, web};
use tellegen_msgs::keys;

use tellegen_launch::SetConfig;

use super::connection::{Conn, Remote, serve};

#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Output file.
    #[arg(long, short = 'o', value_name = "FILE")]
    output: PathBuf,
    /// Key expressions to record (default: every monitoring key of the set's robot and its
    /// torque commands; not with `--profile ros2`).
    #[arg(conflicts_with = "profile")]
    keys: Vec<String>,
    /// What the file holds: `tellegen`, the set's messages as they are (JSON); `ros2`, the
    /// arm as the `ros2` role publishes it (CDR with `ros2msg` schemas: a ROS 2 bag that
    /// Foxglove, Rerun and `ros2 bag play` open).
    #[arg(long, value_enum, default_value_t = RecordProfile::Tellegen)]
    profile: RecordProfile,
    /// Longest time a message waits in memory before it is in the file \[ms\].
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(10..=60_000))]
    flush_ms: u64,
}

/// The MCAP profiles `record` writes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordProfile {
    Tellegen,
    Ros2,
}

pub fn record(a: RecordArgs, set: SetConfig) -> Result<()> {
    let (set, transport) = a.conn.remote(set, "monitor")?;
    let kind = a.profile;
    let profile = match kind {
        RecordProfile::Tellegen => record::Profile::Tellegen {
            keys: match a.keys.is_empty() {
                true => record::watched(Some(&set.robot)),
                false => a.keys,
            },
        },
        RecordProfile::Ros2 => {
            record::Profile::Ros2(Box::new(tellegen_dashboards::ros2_recording::Ros2Profile {
                description: super::ros2::description(&set)?,
                namespace: set.ros2.clone().unwrap_or_default().namespace,
                robot: set.robot.clone(),
                model: set.model.clone(),
            }))
        }
    };
    let what = match &profile {
        record::Profile::Tellegen { keys } => keys.join(" "),
        record::Profile::Ros2(p) => format!("robot {} as ROS 2 topics", p.robot),
    };
    let config = record::RecordConfig {
        zenoh: transport.zenoh,
        profile,
        output: a.output.clone(),
        flush_every: Duration::from_millis(a.flush_ms),
    };
    let report = serve(|stop| async move {
        let ready = || {
            println!(
                "recording {what} to {} (Ctrl-C to stop)",
                a.output.display()
            )
        };
        Ok(record::run(config, ready, stop).await?)
    })?;
    let undecoded = match kind {
        RecordProfile::Tellegen => "kept raw",
        RecordProfile::Ros2 => "left out",
    };
    println!(
        "wrote {} messages ({} {undecoded}: they did not decode)",
        report.written, report.raw
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// The recording.
    input: PathBuf,
    /// Speed factor (2 = twice as fast).
    #[arg(long, default_value_t = 1.0, conflicts_with = "fast")]
    speed: f64,
    /// As fast as possible.
    #[arg(long)]
    fast: bool,
    /// Also republish torque commands and e-stops (never next to a live arm).
    #[arg(long)]
    allow_commands: bool,
    /// Longest wait for a subscriber before the clock starts \[s\].
    #[arg(long, default_value_t = 5.0)]
    wait: f64,
}

pub fn replay(a: ReplayArgs, set: SetConfig) -> Result<()> {
    anyhow::ensure!(
        a.speed.is_finite() && a.speed > 0.0,
        "--speed {}: must be a positive number",
        a.speed
    );
    anyhow::ensure!(
        a.wait.is_finite() && a.wait >= 0.0,
        "--wait {}: must be a number of seconds",
        a.wait
    );
    let (set, transport) = a.conn.remote(set, "replay")?;
    if a.allow_commands {
        // one commander per robot: never beside a live arm or its torque process on this host
        let dir = tellegen_transport::RunDir::of(&set.robot)?;
        for role in ["torque", "bridge"] {
            if let Some(holder) = dir.claimed(role)? {
                anyhow::bail!(
                    "--allow-commands: a {role} of robot `{}` is running on this host ({holder}); \
                     a replay never commands beside a live set",
                    set.robot
                );
            }
        }
    }
    let config = replay::ReplayConfig {
        zenoh: transport.zenoh,
        input: a.input.clone(),
        speed: if a.fast { f64::INFINITY } else { a.speed },
        allow_commands: a.allow_commands,
        wait_for_subscriber: Duration::from_secs_f64(a.wait),
    };
    // drawn on a terminal only (hidden when stderr is a pipe or a file)
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template(
            "replay {bar:40} {pos}/{len} messages, {elapsed} ({eta} left)",
        )
        .expect("a valid template"),
    );
    let shown = bar.clone();
    let report = serve(|stop| async move {
        let progress = |done: u64, total: u64| {
            shown.set_length(total);
            shown.set_position(done);
        };
        Ok(replay::run(config, progress, stop).await?)
    })?;
    bar.finish_and_clear();
    if !report.matched {
        eprintln!("replay: no subscriber matched within {} s", a.wait);
    }
    println!(
        "published {} messages, left out {} command messages, {} did not encode",
        report.published, report.skipped_commands, report.unencodable
    );
    if let Some(d) = report.damage {
        eprintln!("{}: damaged: {d}", a.input.display());
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// The recording.
    input: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/plots")]
    out: PathBuf,
    /// Robot id (default: every robot in the recording).
    #[arg(long)]
    robot: Option<String>,
}

pub fn plot(a: PlotArgs) -> Result<()> {
    let rec = recording::read(&a.input)?;
    if let Some(d) = &rec.damage {
        eprintln!("{}: damaged: {d}", a.input.display());
    }
    let robots = match a.robot {
        Some(r) => vec![r],
        None => plots::robots(&rec),
    };
    anyhow::ensure!(
        !robots.is_empty(),
        "{}: no messages to plot",
        a.input.display()
    );
    for robot in robots {
        let written = plots::write(&rec, &robot, &a.out)
            .with_context(|| format!("plotting robot {robot}"))?;
        for stem in written {
            println!("wrote {}.png and .svg", stem.display());
        }
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct TopArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Every robot on the network, not only the set's.
    #[arg(long)]
    all_robots: bool,
    /// Watch this many seconds, print one frame as text and exit (no terminal needed).
    #[arg(long, value_name = "SECONDS")]
    once: Option<f64>,
    /// Size of the `--once` frame.
    #[arg(long, default_value_t = 140)]
    width: u16,
    #[arg(long, default_value_t = 30)]
    height: u16,
}

pub fn top(a: TopArgs, set: SetConfig) -> Result<()> {
    let (set, transport) = a.conn.remote(set, "monitor")?;
    let robot = (!a.all_robots).then_some(&set.robot);
    let config = top::TopConfig {
        zenoh: transport.zenoh,
        keys: record::watched(robot),
        tokens: keys::alive_wildcard(robot),
        refresh: Duration::from_millis(200),
    };
    match a.once {
        Some(s) => {
            anyhow::ensure!(
                s.is_finite() && s > 0.0,
                "--once {s}: must be a positive number of seconds"
            );
            let frame = serve(|_| async move {
                Ok(top::once(config, Duration::from_secs_f64(s), a.width, a.height).await?)
            })?;
            print!("{frame}");
        }
        None => serve(|stop| async move { Ok(top::run(config, stop).await?) })?,
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct MirrorArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Most messages per second and key.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
}

pub fn mirror(a: MirrorArgs, set: SetConfig) -> Result<()> {
    anyhow::ensure!(
        a.rate.is_finite() && a.rate > 0.0,
        "--rate {}: must be a positive number",
        a.rate
    );
    let (set, mut transport) = a.conn.remote(set, "mirror")?;
    // Zenoh peers do not forward for each other: clients reach the mirror directly, so it
    // listens (loopback, an ephemeral port, unless --listen says otherwise)
    if transport.zenoh.listen.is_empty() {
        transport.zenoh.listen = vec!["tcp/127.0.0.1:0".into()];
    }
    let config = mirror::MirrorConfig {
        zenoh: transport.zenoh,
        keys: keys::monitor_wildcards(Some(&set.robot)),
        rate_hz: a.rate,
    };
    let robot = set.robot.clone();
    let report = serve(|stop| async move {
        let ready = || {
            println!(
                "mirroring tellegen/{robot}/... as JSON on {}/{robot}/... at most {} Hz per key",
                mirror::JSON_ROOT,
                a.rate
            )
        };
        Ok(mirror::run(config, ready, stop).await?)
    })?;
    println!(
        "mirrored {}, skipped {} by the rate limit, {} did not decode",
        report.mirrored, report.skipped, report.undecodable
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct DashboardArgs {
    #[command(flatten)]
    pub(crate) remote: Remote,
    /// Address of the web server (loopback by default; `0.0.0.0:8080` serves the network).
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: std::net::SocketAddr,
    /// Frames per second pushed to each browser.
    #[arg(long, default_value_t = 20.0)]
    rate: f64,
}

pub fn dashboard(a: DashboardArgs, set: SetConfig) -> Result<()> {
    anyhow::ensure!(
        a.rate.is_finite() && (0.5..=100.0).contains(&a.rate),
        "--rate {}: must be between 0.5 and 100 frames per second",
        a.rate
    );
    let (set, transport) = a.remote.client(set, "monitor")?;
    let robot = set.robot.clone();
    let config = web::DashboardConfig {
        zenoh: transport.zenoh,
        keys: record::watched(Some(&robot)),
        tokens: keys::alive_wildcard(Some(&robot)),
        model: set.model,
        http: a.listen,
        rate_hz: a.rate,
    };
    let report = serve(|stop| async move {
        let ready = |addr| {
            println!(
                "dashboard of {robot} on http://{addr}/ (Ctrl-C to stop; every user of this host can \
                 read it)"
            )
        };
        Ok(web::run(config, ready, stop).await?)
    })?;
    println!(
        "dashboard: {} frames, {} browser streams",
        report.frames, report.clients
    );
    Ok(())
}
