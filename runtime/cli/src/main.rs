//! `tellegen`: the one user-facing command. Each subcommand is a thin layer over library calls.

mod commands;
mod plot;

use clap::{Parser, Subcommand};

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
    /// The paper's experiment (section 3): the 3-DoF arm moves its gripper from A to B in 2 s.
    CaseStudy(commands::case_study::Args),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Graph(a) => commands::graph::run(a),
        Command::Dynamics(a) => commands::dynamics::run(a),
        Command::CaseStudy(a) => commands::case_study::run(a),
    }
}
