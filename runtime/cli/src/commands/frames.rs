//! `tellegen frames --model FILE [--q ...] [--qd ...] [--frame NAME]... [--reference R]`: the
//! model's named frames at one state, as JSON on standard output: each frame's placement in the
//! world, spatial velocity and 6 x n Jacobian (rows `[linear; angular]`, Pinocchio's order) in the
//! chosen reference; and the model's centre of mass, its Jacobian, the energies and the gravity
//! torques. `joint_names` gives the order of `q`, `qd` and of the Jacobians' columns.

use anyhow::{Context, bail};
use serde::Serialize;
use tellegen_dynamics::{
    Data, Reference, center_of_mass, center_of_mass_jacobian, frame_jacobian, frame_placement,
    gravity_torque, kinetic_energy, potential_energy,
};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    model: super::ModelArgs,
    /// Joint values in the order `joint_names` prints (default: all 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Option<Vec<f64>>,
    /// Joint velocities (default: all 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Option<Vec<f64>>,
    /// Only these frames (repeatable; default: all).
    #[arg(long = "frame", value_name = "NAME")]
    frames: Vec<String>,
    /// Where velocities and Jacobians are expressed.
    #[arg(long, value_enum, default_value = "local-world-aligned")]
    reference: Expressed,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Expressed {
    /// World axes, the velocity of the body point at the world origin.
    World,
    /// The frame's own axes, the velocity of its origin.
    Local,
    /// World axes, the velocity of the frame's origin.
    LocalWorldAligned,
}

impl From<Expressed> for Reference {
    fn from(e: Expressed) -> Reference {
        match e {
            Expressed::World => Reference::World,
            Expressed::Local => Reference::Local,
            Expressed::LocalWorldAligned => Reference::LocalWorldAligned,
        }
    }
}

#[derive(Serialize)]
struct FrameOut<'a> {
    name: &'a str,
    kind: tellegen_dynamics::FrameKind,
    /// The joint whose body carries the frame (`null`: the base).
    joint: Option<&'a str>,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    /// `[vx, vy, vz, wx, wy, wz]`.
    velocity: [f64; 6],
    jacobian: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct Report<'a> {
    model: &'a str,
    joint_names: Vec<&'a str>,
    q: Vec<f64>,
    qd: Vec<f64>,
    reference: Reference,
    frames: Vec<FrameOut<'a>>,
    center_of_mass: Option<[f64; 3]>,
    center_of_mass_jacobian: Option<Vec<Vec<f64>>>,
    kinetic_energy: f64,
    potential_energy: f64,
    gravity_torques: Vec<f64>,
}

/// A model whose moving bodies are all massless has no centre of mass: `None`, not an error.
fn unless_massless<T>(r: tellegen_dynamics::Result<T>) -> anyhow::Result<Option<T>> {
    match r {
        Ok(x) => Ok(Some(x)),
        Err(tellegen_dynamics::Error::Massless) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.model.model.is_none() {
        bail!("--model FILE is required");
    }
    let model = args.model.load_or_paper_arm()?;
    let n = model.nv();
    let names: Vec<&str> = model.joint_names().collect();
    let q = args.q.unwrap_or_else(|| vec![0.0; n]);
    let qd = args.qd.unwrap_or_else(|| vec![0.0; n]);
    for (flag, v) in [("--q", &q), ("--qd", &qd)] {
        if v.len() != n {
            bail!(
                "{flag}: {} values for the model's {n} joints ({})",
                v.len(),
                names.join(", ")
            );
        }
    }
    let selected: Vec<usize> = if args.frames.is_empty() {
        (0..model.frames.len()).collect()
    } else {
        args.frames
            .iter()
            .map(|f| {
                model.frame(f).with_context(|| {
                    let all: Vec<&str> = model.frames.iter().map(|f| f.name.as_str()).collect();
                    format!(
                        "--frame {f}: no such frame (the model has: {})",
                        all.join(", ")
                    )
                })
            })
            .collect::<anyhow::Result<_>>()?
    };
    let reference = Reference::from(args.reference);
    let mut data = Data::new(&model);
    let mut frames = Vec::with_capacity(selected.len());
    for i in selected {
        let f = &model.frames[i];
        // the velocity is J q' (frame_velocity's own, tested equal), without a second pass
        let j = frame_jacobian(&model, &mut data, &q, i, reference)?;
        let v = j * nalgebra::DVector::from_column_slice(&qd);
        let jacobian = rows(j);
        let p = frame_placement(&model, &data, i)?;
        let r = p.rotation.to_rotation_matrix().into_inner();
        frames.push(FrameOut {
            name: &f.name,
            kind: f.kind,
            joint: f.parent.map(|j| names[j]),
            rotation: std::array::from_fn(|a| std::array::from_fn(|b| r[(a, b)])),
            translation: p.translation.vector.into(),
            velocity: std::array::from_fn(|k| v[k]),
            jacobian,
        });
    }
    let com = unless_massless(center_of_mass(&model, &mut data, &q).map(Into::into))?;
    let com_jacobian = unless_massless(center_of_mass_jacobian(&model, &mut data, &q).map(rows))?;
    let report = Report {
        model: &model.name,
        joint_names: names.clone(),
        center_of_mass: com,
        center_of_mass_jacobian: com_jacobian,
        kinetic_energy: kinetic_energy(&model, &mut data, &q, &qd)?,
        potential_energy: potential_energy(&model, &mut data, &q)?,
        gravity_torques: gravity_torque(&model, &mut data, &q)?.as_slice().to_vec(),
        q,
        qd,
        reference,
        frames,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
