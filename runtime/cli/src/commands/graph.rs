//! `tellegen graph`: the energy graph of a chain.

use std::path::PathBuf;

use anyhow::Context;
use tellegen_dynamics::EnergyGraph;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of joints (default: that of --model, or 3 for the paper's arm).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=200))]
    joints: Option<u32>,
    #[command(flatten)]
    model: super::ModelArgs,
    /// Write the graph as Graphviz DOT to this file (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    dot: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let n = match (args.joints, &args.model.model) {
        (Some(n), _) => n as usize,
        (None, Some(_)) => {
            let model = args.model.load_or_paper_arm()?;
            model.require_chain("`tellegen graph`")?;
            model.nv()
        }
        (None, None) => 3,
    };
    let g = EnergyGraph::new(n);
    println!(
        "energy graph of a {n}-joint chain: {} vertices, {} edges ({} branches, {} reaction chords, {} external chords)",
        g.vertex_count(),
        g.edge_count(),
        2 * n,
        2 * n - 1,
        n
    );
    println!("incidence (+1 leaves, -1 enters; [2i] = external force on C_i):");
    print!("{}", g.table());
    if let Some(path) = args.dot {
        let dot = g.to_dot();
        if path.as_os_str() == "-" {
            print!("{dot}");
        } else {
            std::fs::write(&path, dot).with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
