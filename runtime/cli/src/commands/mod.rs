//! One module per subcommand.

pub mod case_study;
pub mod certs;
pub mod closed_form;
pub mod connection;
pub mod daemon;
pub mod dynamics;
pub mod foxglove;
pub mod frames;
pub mod graph;
pub mod monitor;
pub mod ros2;
pub mod router;
pub mod servos;
pub mod sim_bus;

use std::path::PathBuf;

use anyhow::Context;
use tellegen_dynamics::{Model, Validation, load_model};

/// Model selection shared by the subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct ModelArgs {
    /// Model file: DH table (.toml), URDF (.urdf) or joint-frame JSON (.json).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Refuse bodies that are no rigid bodies on their own (principal moments breaking the
    /// triangle inequality, as Corke's PUMA 560 link 1) instead of loading them with a warning.
    #[arg(long)]
    pub strict: bool,
}

impl ModelArgs {
    pub fn validation(&self) -> Validation {
        Validation {
            strict: self.strict,
        }
    }

    /// Load `--model`, or the embedded paper arm when it is absent; the model's warnings go to
    /// standard error.
    pub fn load_or_paper_arm(&self) -> anyhow::Result<Model> {
        let model = match &self.model {
            Some(p) => load_model(p, self.validation())
                .with_context(|| format!("loading model {}", p.display()))?,
            None => tellegen_dynamics::load::builtin("paper-arm", self.validation())?,
        };
        for w in &model.warnings {
            eprintln!("warning: {w}");
        }
        Ok(model)
    }
}

/// Parse `x,y,z`-style lists of numbers.
pub fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|e| format!("`{x}` is not a number: {e}"))
        })
        .collect::<Result<_, _>>()?;
    let arr: [f64; N] = v
        .try_into()
        .map_err(|v: Vec<f64>| format!("expected {N} comma-separated numbers, got {}", v.len()))?;
    if let Some(x) = arr.iter().find(|x| !x.is_finite()) {
        return Err(format!("{x} is not finite"));
    }
    Ok(arr)
}
