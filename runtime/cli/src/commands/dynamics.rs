//! `tellegen dynamics --model FILE --states STATES.json`: for each state `{q, qd, qdd, tau}` the
//! inverse dynamics of `(q, qd, qdd)`, the mass matrix, the bias `h = C q' + g`, the forward
//! dynamics of `tau` and the joint reactions (`[fx, fy, fz, nx, ny, nz]` per joint, in the joint
//! frame, moment about its origin, from body i-1 onto body i), as JSON on standard output:
//! `{"model", "joint_names", "reaction_joints", "states": [...]}`, `joint_names` the order of `q`
//! and of every vector (the file's depth-first order, Pinocchio's), `reaction_joints` the order of
//! the reactions. With `--mimic coupled` the vectors are in the independent coordinates (every
//! joint that mimics nothing) and the reactions are every joint's, mimics included.

use std::path::PathBuf;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use tellegen_dynamics::coupled::{self, Coupled, CoupledData};
use tellegen_dynamics::{Data, Model, bias, forward_dynamics, joint_reactions, mass_matrix};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    model: super::ModelArgs,
    /// JSON list of states `{"q": [..], "qd": [..], "qdd": [..], "tau": [..]}`.
    #[arg(long, value_name = "FILE")]
    states: PathBuf,
    /// URDF `<mimic>` joints: `independent` (every joint its own coordinate, Pinocchio's
    /// default) or `coupled` (each follows its source: the dynamics in the independent
    /// coordinates, Pinocchio's `mimic=True`).
    #[arg(long, value_enum, default_value_t = Mimic::Independent)]
    mimic: Mimic,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Mimic {
    Independent,
    Coupled,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

#[derive(Serialize)]
struct Report<'a> {
    model: &'a str,
    joint_names: Vec<&'a str>,
    reaction_joints: Vec<&'a str>,
    states: Vec<Output>,
}

#[derive(Serialize)]
struct Output {
    tau: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias: Vec<f64>,
    qdd: Vec<f64>,
    reactions: Vec<[f64; 6]>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.model.model.is_none() {
        bail!("--model FILE is required");
    }
    let model = args.model.load_or_paper_arm()?;
    let text = std::fs::read_to_string(&args.states)
        .with_context(|| format!("reading {}", args.states.display()))?;
    let mut de = serde_json::Deserializer::from_str(&text);
    let states: Vec<State> = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        anyhow::anyhow!(
            "{}: at `{}`: {} (expected a JSON list of {{q, qd, qdd, tau}})",
            args.states.display(),
            e.path(),
            e.inner()
        )
    })?;
    let mut dynamics = match args.mimic {
        Mimic::Independent => Dynamics::Independent(Box::new(Data::new(&model)), model),
        Mimic::Coupled => {
            let c = Coupled::new(model)?;
            Dynamics::Coupled(Box::new(CoupledData::new(&c)), c)
        }
    };
    let mut out = Vec::with_capacity(states.len());
    for (k, s) in states.iter().enumerate() {
        let ctx = || format!("{}: state [{k}]", args.states.display());
        out.push(dynamics.evaluate(s).with_context(ctx)?);
    }
    let model = dynamics.model();
    let report = Report {
        model: &model.name,
        joint_names: dynamics.joint_names(),
        reaction_joints: model.joint_names().collect(),
        states: out,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// The model's algorithms, on its joints or in the independent coordinates of its mimics.
enum Dynamics {
    Independent(Box<Data>, Model),
    Coupled(Box<CoupledData>, Coupled),
}

fn rows(a: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    a.row_iter().map(|r| r.iter().copied().collect()).collect()
}

impl Dynamics {
    fn model(&self) -> &Model {
        match self {
            Dynamics::Independent(_, m) => m,
            Dynamics::Coupled(_, c) => c.model(),
        }
    }

    fn joint_names(&self) -> Vec<&str> {
        match self {
            Dynamics::Independent(_, m) => m.joint_names().collect(),
            Dynamics::Coupled(_, c) => c.joint_names().collect(),
        }
    }

    fn evaluate(&mut self, s: &State) -> tellegen_dynamics::Result<Output> {
        Ok(match self {
            Dynamics::Independent(data, model) => {
                let r = joint_reactions(model, data, &s.q, &s.qd, &s.qdd, None)?;
                let reactions = r.iter().map(|w| w.to_array()).collect();
                Output {
                    tau: data.tau.as_slice().to_vec(),
                    mass_matrix: rows(mass_matrix(model, data, &s.q)?),
                    bias: bias(model, data, &s.q, &s.qd)?.as_slice().to_vec(),
                    qdd: forward_dynamics(model, data, &s.q, &s.qd, &s.tau, None)?
                        .as_slice()
                        .to_vec(),
                    reactions,
                }
            }
            Dynamics::Coupled(d, c) => {
                let r = coupled::joint_reactions(c, d, &s.q, &s.qd, &s.qdd, None)?;
                let reactions = r.iter().map(|w| w.to_array()).collect();
                Output {
                    tau: coupled::inverse_dynamics(c, d, &s.q, &s.qd, &s.qdd, None)?
                        .as_slice()
                        .to_vec(),
                    mass_matrix: rows(coupled::mass_matrix(c, d, &s.q)?),
                    bias: coupled::bias(c, d, &s.q, &s.qd)?.as_slice().to_vec(),
                    qdd: coupled::forward_dynamics(c, d, &s.q, &s.qd, &s.tau, None)?
                        .as_slice()
                        .to_vec(),
                    reactions,
                }
            }
        })
    }
}
