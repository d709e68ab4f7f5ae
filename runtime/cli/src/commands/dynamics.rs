//! `tellegen dynamics --model FILE --states STATES.json`: for each state `{q, qd, qdd, tau}` the
//! inverse dynamics of `(q, qd, qdd)`, the mass matrix, the bias `h = C q' + g`, the forward
//! dynamics of `tau` and the joint reactions (`[fx, fy, fz, nx, ny, nz]` per joint, in the joint
//! frame, moment about its origin, from body i-1 onto body i), as JSON on standard output:
//! `{"model", "joint_names", "states": [...]}`, `joint_names` the order of `q` and of every
//! vector (the file's depth-first order, Pinocchio's).

use std::path::PathBuf;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use tellegen_dynamics::{Data, bias, forward_dynamics, joint_reactions, mass_matrix};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    model: super::ModelArgs,
    /// JSON list of states `{"q": [..], "qd": [..], "qdd": [..], "tau": [..]}`.
    #[arg(long, value_name = "FILE")]
    states: PathBuf,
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
    let mut data = Data::new(&model);
    let mut out = Vec::with_capacity(states.len());
    for (k, s) in states.iter().enumerate() {
        let ctx = || format!("{}: state [{k}]", args.states.display());
        let reactions =
            joint_reactions(&model, &mut data, &s.q, &s.qd, &s.qdd, None).with_context(ctx)?;
        let reactions = reactions.iter().map(|w| w.to_array()).collect();
        let tau = data.tau.as_slice().to_vec();
        let a = mass_matrix(&model, &mut data, &s.q).with_context(ctx)?;
        let mass_matrix = a.row_iter().map(|r| r.iter().copied().collect()).collect();
        let h = bias(&model, &mut data, &s.q, &s.qd)
            .with_context(ctx)?
            .as_slice()
            .to_vec();
        let qdd = forward_dynamics(&model, &mut data, &s.q, &s.qd, &s.tau, None)
            .with_context(ctx)?
            .as_slice()
            .to_vec();
        out.push(Output {
            tau,
            mass_matrix,
            bias: h,
            qdd,
            reactions,
        });
    }
    let report = Report {
        model: &model.name,
        joint_names: model.joint_names().collect(),
        states: out,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
