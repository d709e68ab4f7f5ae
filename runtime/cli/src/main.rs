#![doc = include_str!("../README.md")]

mod commands;

use std::path::Path;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use tellegen_launch::SetConfig;

#[derive(Parser)]
#[command(
    name = "tellegen",
    version,
    about = "Energy-graph robot-arm dynamics and control runtime"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Offline(Offline),
    #[command(flatten)]
    Set(SetCommand),
}

/// The subcommands that need no set file.
#[derive(Subcommand)]
enum Offline {
    /// Print the energy graph's incidence table (Figure 8) and write it as Graphviz DOT.
    Graph(commands::graph::Args),
    /// Evaluate the dynamics of a model at given states (JSON in, JSON out), for checks from outside.
    Dynamics(commands::dynamics::Args),
    /// A model's named frames at one state: placements, velocities, Jacobians (JSON), the centre
    /// of mass and its Jacobian, energies, gravity torques.
    Frames(commands::frames::Args),
    /// The equations of motion in closed form (text, LaTeX, or generated Rust / C).
    ClosedForm(commands::closed_form::Args),
    /// The paper's experiment (section 3): the 3-DoF arm moves its gripper from A to B in 2 s.
    CaseStudy(commands::case_study::Args),
    /// Plots of a recording (q, q', q'', torques, tracking error, reactions) as PNG and SVG.
    Plot(commands::monitor::PlotArgs),
    /// A cell's certificates for TLS links: an authority and one certificate per identity.
    Certs(commands::certs::Args),
    /// Bring up a real HerkuleX bus: `servos scan --bus serial:///dev/ttyUSB0`.
    #[command(subcommand)]
    Servos(commands::servos::Command),
}

/// The subcommands of a set: each reads its set file (`--config`, default: the embedded
/// simulated set) once, before anything else.
#[derive(Subcommand)]
enum SetCommand {
    /// Run the daemon set (bridge, torque process, planner) from a set file, or the embedded
    /// simulated set performing the case study (`--sim`).
    Up(commands::daemon::UpArgs),
    /// The servo bridge process.
    Bridge(commands::daemon::ProcessArgs),
    /// The torque process (computed-torque control on the graph-dynamics model).
    Torque(commands::daemon::ProcessArgs),
    /// The planner process (inverse kinematics, trapezoidal profiles, tasks).
    Planner(commands::daemon::ProcessArgs),
    /// Send a task to a running set: `--to 269,155 --in 2s`, `--point X,Y,Z` or `--joints 0.1,0.2,0.3`.
    Move(commands::daemon::MoveArgs),
    /// Engage (or `--release`) the e-stop of a running set: the bridge brakes.
    Estop(commands::daemon::EStopArgs),
    /// Recover a running set without a restart: the bridge clears the servos' status errors
    /// and its envelope's hold, and lets a joint outside its limits be driven back inside
    /// (`move --joints`, at a quarter of the speed limits).
    Recover(commands::daemon::RecoverArgs),
    /// Record a running set's messages to an MCAP file (JSON with JSON schemas), read-only.
    Record(commands::monitor::RecordArgs),
    /// Republish a recording at real or scaled speed (commands left out unless asked).
    Replay(commands::monitor::ReplayArgs),
    /// The terminal monitor: processes, task, joints, torques, reactions and servos of a running set.
    Top(commands::monitor::TopArgs),
    /// The monitoring topics as JSON under `tellegen-json/...`, rate-limited, for other clients.
    Mirror(commands::monitor::MirrorArgs),
    /// The live web dashboard of a running set (plots, the arm, servo and process status),
    /// read-only.
    Dashboard(commands::monitor::DashboardArgs),
    /// The arm on a ROS 2 domain, read-only, as rmw_zenoh's nodes see it: joint states, /tf,
    /// /robot_description, reactions and diagnostics of a running set.
    Ros2(commands::ros2::Args),
    /// The arm live in the Foxglove app (its WebSocket protocol): transforms, the URDF, joint
    /// states, torques, reactions and diagnostics of a running set, read-only.
    Foxglove(commands::foxglove::Args),
    /// The simulated HerkuleX bus behind a pseudo-terminal (`--pty`), for any serial client.
    SimBus(commands::sim_bus::Args),
    /// A Zenoh router joining the hosts of a set (peers and clients connect to it by their set
    /// file's `[zenoh] connect`).
    Router(commands::router::Args),
}

impl SetCommand {
    /// `--config`, if given.
    fn config(&self) -> Option<&Path> {
        match self {
            SetCommand::Up(a) => a.conn.config(),
            SetCommand::Bridge(a) | SetCommand::Torque(a) | SetCommand::Planner(a) => {
                a.conn.config()
            }
            SetCommand::Move(a) => a.conn.config(),
            SetCommand::Estop(a) => a.conn.config(),
            SetCommand::Recover(a) => a.conn.config(),
            SetCommand::Record(a) => a.conn.config(),
            SetCommand::Replay(a) => a.conn.config(),
            SetCommand::Top(a) => a.conn.config(),
            SetCommand::Mirror(a) => a.conn.config(),
            SetCommand::Dashboard(a) => a.remote.config.as_deref(),
            SetCommand::Ros2(a) => a.conn.config(),
            SetCommand::Foxglove(a) => a.remote.config.as_deref(),
            SetCommand::SimBus(a) => a.config.as_deref(),
            SetCommand::Router(a) => a.config.as_deref(),
        }
    }

    fn run(self, set: SetConfig) -> anyhow::Result<()> {
        use commands::{daemon, monitor};
        match self {
            SetCommand::Up(a) => daemon::up(a, set),
            SetCommand::Bridge(a) => daemon::bridge(a, set),
            SetCommand::Torque(a) => daemon::torque(a, set),
            SetCommand::Planner(a) => daemon::planner(a, set),
            SetCommand::Move(a) => daemon::move_(a, set),
            SetCommand::Estop(a) => daemon::estop(a, set),
            SetCommand::Recover(a) => daemon::recover(a, set),
            SetCommand::Record(a) => monitor::record(a, set),
            SetCommand::Replay(a) => monitor::replay(a, set),
            SetCommand::Top(a) => monitor::top(a, set),
            SetCommand::Mirror(a) => monitor::mirror(a, set),
            SetCommand::Dashboard(a) => monitor::dashboard(a, set),
            SetCommand::Ros2(a) => commands::ros2::run(a, set),
            SetCommand::Foxglove(a) => commands::foxglove::run(a, set),
            SetCommand::SimBus(a) => commands::sim_bus::run(a, set),
            SetCommand::Router(a) => commands::router::run(a, set),
        }
    }
}

impl Offline {
    fn run(self) -> anyhow::Result<()> {
        use commands::*;
        match self {
            Offline::Graph(a) => graph::run(a),
            Offline::Dynamics(a) => dynamics::run(a),
            Offline::Frames(a) => frames::run(a),
            Offline::ClosedForm(a) => closed_form::run(a),
            Offline::CaseStudy(a) => case_study::run(a),
            Offline::Plot(a) => monitor::plot(a),
            Offline::Certs(a) => certs::run(a),
            Offline::Servos(c) => servos::run(c),
        }
    }
}

/// Log to stderr; with `access_controlled` (the set runs Zenoh's access control) also what the
/// access control refuses, which Zenoh reports at TRACE only (the layer reads one Zenoh event per
/// message received, so it is installed only where it has something to report).
fn logging(access_controlled: bool) {
    use tracing_subscriber::prelude::*;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        // Zenoh's Unix-socket link warns on every connection it makes (its client end has
        // no path), not only on failures: a client probes the socket itself (`Remote`)
        "info,zenoh=warn,zenoh_link_unixsock_stream=error,iceoryx2_bb_loggers=error".into()
    });
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .with_filter(filter)
                .with_filter(tracing_subscriber::filter::filter_fn(|meta| {
                    !tellegen_transport::closing_noise(meta)
                })),
        )
        .with(access_controlled.then(tellegen_transport::access_log::refusals))
        .init();
}

fn main() -> anyhow::Result<()> {
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match cli.command {
        Command::Offline(c) => {
            logging(false);
            c.run()
        }
        Command::Set(c) => {
            // the one parse of the set file in this process
            let set = SetConfig::load_or_sim(c.config())?;
            logging(set.transport.zenoh.access_control.is_some());
            c.run(set)
        }
    }
}
