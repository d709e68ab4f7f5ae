//! `tellegen graph`: the energy graph of a chain or a tree.

use std::path::PathBuf;

use anyhow::Context;
use tellegen_dynamics::EnergyGraph;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of joints of a chain (default: the graph of --model, or a 3-joint chain, the
    /// paper's arm).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=200))]
    joints: Option<u32>,
    #[command(flatten)]
    model: super::ModelArgs,
    /// Write the graph as Graphviz DOT to this file (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    dot: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (g, names) = match (args.joints, &args.model.model) {
        (Some(n), _) => (EnergyGraph::new(n as usize), None),
        (None, Some(_)) => {
            let model = args.model.load_or_paper_arm()?;
            let names: Vec<String> = model.joint_names().map(str::to_owned).collect();
            (EnergyGraph::of(&model), Some(names))
        }
        (None, None) => (EnergyGraph::new(3), None),
    };
    let n = g.n;
    let shape = if g.is_chain() {
        format!("a {n}-joint chain")
    } else {
        let roots = g.parents.iter().filter(|p| p.is_none()).count();
        format!("a {n}-joint tree ({roots} on the base)")
    };
    println!(
        "energy graph of {shape}: {} vertices, {} edges ({} branches, {} reaction chords, {} external chords)",
        g.vertex_count(),
        g.edge_count(),
        2 * n,
        g.reaction_chord_count(),
        n
    );
    if let Some(names) = names {
        println!("joints (C_i is the mass centre of the body joint i moves):");
        for (i, name) in names.iter().enumerate() {
            let on = g.parents[i].map_or_else(|| "the base".to_owned(), |p| format!("{}", p + 1));
            println!("  {:>3} {name} (on {on})", i + 1);
        }
    }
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
