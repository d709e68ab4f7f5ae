//! `tellegen closed-form`: the equations of motion of a model in closed form (the graph
//! procedure run on symbols), printed in the paper's notation or as Rust / C source.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use tellegen_closed_form::codegen::{self, Language};
use tellegen_closed_form::print::{self, Notation};
use tellegen_closed_form::{Options, ParamClass, derive};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `a_ij`, `b_i` as plain text.
    Text,
    /// The same as a LaTeX `aligned` block.
    Latex,
    /// Rust functions `inverse_dynamics`, `mass_matrix`, `rhs`, `reactions`.
    Rust,
    /// The same in C99 (`#include <math.h>`).
    C,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    model: super::ModelArgs,
    /// Keep model parameters as symbols: all of them, or a comma-separated choice of
    /// `mass`, `length`, `com`, `inertia` (default: every parameter is a number).
    #[arg(long, value_name = "CLASSES", num_args = 0..=1, default_missing_value = "all",
          value_parser = parse_classes)]
    symbolic_params: Option<Classes>,
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// Also print the joint reactions (text and LaTeX; generated code always has them).
    #[arg(long)]
    reactions: bool,
    /// Prefix of the C function names (default: the model name and `_`).
    #[arg(long)]
    prefix: Option<String>,
    /// Write to this file instead of standard output.
    #[arg(long, short = 'o', value_name = "FILE")]
    output: Option<PathBuf>,
}

/// The parameter classes of `--symbolic-params` (one clap value).
#[derive(Clone, Debug)]
struct Classes(Vec<ParamClass>);

fn parse_classes(s: &str) -> Result<Classes, String> {
    if s == "all" {
        return Ok(Classes(ParamClass::ALL.to_vec()));
    }
    s.split(',')
        .map(|c| {
            ParamClass::ALL
                .into_iter()
                .find(|k| k.name() == c.trim())
                .ok_or_else(|| {
                    format!("`{c}` is not a parameter class (all, mass, length, com, inertia)")
                })
        })
        .collect::<Result<_, _>>()
        .map(Classes)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let model = args.model.load_or_paper_arm()?;
    let options = Options {
        symbolic: args.symbolic_params.map(|c| c.0).unwrap_or_default(),
    };
    let cf = derive(&model, &options)?;
    let ops = |roots: &[u32]| codegen::shared_ops(&cf.arena, roots).total();
    eprintln!(
        "closed form of `{}` ({} joints) derived in {:.1} ms: {} operations requested by the \
         procedure; shared, after folding: torques {}, A {}, B {}",
        cf.model,
        cf.dof(),
        cf.elapsed.as_secs_f64() * 1e3,
        cf.arena.requested(),
        ops(&cf.tau),
        ops(&cf.mass_matrix),
        ops(&cf.rhs),
    );
    let text = match args.format {
        Format::Text => print::print(&cf, Notation::Text, args.reactions)?,
        Format::Latex => print::print(&cf, Notation::Latex, args.reactions)?,
        Format::Rust => codegen::generate(&cf, Language::Rust, ""),
        Format::C => {
            let prefix = args.prefix.unwrap_or_else(|| codegen::c_prefix(&cf.model));
            codegen::generate(&cf, Language::C, &prefix)
        }
    };
    match &args.output {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
        }
        None => std::io::stdout().write_all(text.as_bytes())?,
    }
    Ok(())
}
