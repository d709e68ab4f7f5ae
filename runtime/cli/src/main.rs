//! `tellegen`: the one user-facing command. Each subcommand is a thin layer over library calls.

mod commands;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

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
    /// Print the energy graph's incidence table (Figure 8) and write it as Graphviz DOT.
    Graph(commands::graph::Args),
    /// Evaluate the dynamics of a model at given states (JSON in, JSON out), for checks from outside.
    Dynamics(commands::dynamics::Args),
    /// The equations of motion in closed form (text, LaTeX, or generated Rust / C).
    ClosedForm(commands::closed_form::Args),
    /// The paper's experiment (section 3): the 3-DoF arm moves its gripper from A to B in 2 s.
    CaseStudy(commands::case_study::Args),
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
    /// Plots of a recording (q, q', q'', torques, tracking error, reactions) as PNG and SVG.
    Plot(commands::monitor::PlotArgs),
    /// The simulated HerkuleX bus behind a pseudo-terminal (`--pty`), for any serial client.
    SimBus(commands::sim_bus::Args),
    /// A Zenoh router joining the hosts of a set (peers and clients connect to it by their set
    /// file's `[zenoh] connect`).
    Router(commands::router::Args),
    /// A cell's certificates for TLS links: an authority and one certificate per identity.
    Certs(commands::certs::Args),
}

/// Whether the subcommand's set file (its `--config`, as clap parsed it) runs Zenoh's access
/// control: only then is the refusal log installed (it reads one Zenoh event per message
/// received). A set file that does not load is the subcommand's to report.
fn access_controlled(matches: &clap::ArgMatches) -> bool {
    matches
        .subcommand()
        .and_then(|(_, m)| m.try_get_one::<std::path::PathBuf>("config").ok().flatten())
        .is_some_and(|f| {
            tellegen_launch::SetConfig::load(f)
                .is_ok_and(|s| s.transport.zenoh.access_control.is_some())
        })
}

fn main() -> anyhow::Result<()> {
    use tracing_subscriber::prelude::*;
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| "info,zenoh=warn,iceoryx2_bb_loggers=error".into());
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .with_filter(filter),
        )
        // what the access control refuses, which Zenoh reports at TRACE only
        .with(access_controlled(&matches).then(tellegen_transport::access_log::refusals))
        .init();
    match cli.command {
        Command::Graph(a) => commands::graph::run(a),
        Command::Dynamics(a) => commands::dynamics::run(a),
        Command::CaseStudy(a) => commands::case_study::run(a),
        Command::ClosedForm(a) => commands::closed_form::run(a),
        Command::Up(a) => commands::daemon::up(a),
        Command::Bridge(a) => commands::daemon::bridge(a),
        Command::Torque(a) => commands::daemon::torque(a),
        Command::Planner(a) => commands::daemon::planner(a),
        Command::Move(a) => commands::daemon::move_(a),
        Command::Estop(a) => commands::daemon::estop(a),
        Command::SimBus(a) => commands::sim_bus::run(a),
        Command::Certs(a) => commands::certs::run(a),
        Command::Router(a) => commands::router::run(a),
        Command::Record(a) => commands::monitor::record(a),
        Command::Replay(a) => commands::monitor::replay(a),
        Command::Plot(a) => commands::monitor::plot(a),
        Command::Top(a) => commands::monitor::top(a),
        Command::Mirror(a) => commands::monitor::mirror(a),
        Command::Dashboard(a) => commands::monitor::dashboard(a),
    }
}
