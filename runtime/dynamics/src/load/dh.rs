//! Denavit-Hartenberg tables in TOML, standard and modified (Craig) conventions.
//!
//! ```toml
//! name = "paper-arm"
//! convention = "modified"        # or "standard"
//! gravity = [0.0, 0.0, -9.81]    # world frame, m/s^2
//! [base]                         # optional: DH frame 0 in the world (translation, rpy)
//! [tool]                         # optional: tool frame in the last DH frame (translation, rpy)
//! translation = [0.1, 0.0, 0.0]
//!
//! [[links]]
//! name = "joint1"                # optional
//! type = "revolute"              # or "prismatic"
//! alpha_prev = 0.0               # modified: alpha_{i-1}, a_{i-1}; standard: alpha, a
//! a_prev = 0.0
//! d = 0.15
//! theta = 0.0                    # constant joint angle of a prismatic joint
//! offset = 0.0                   # added to q
//! limits = { lower = -1.5708, upper = 1.5708, velocity = 1.41, acceleration = 4.19 }
//! mass = 0.18
//! com = [0.075, 0.0, 0.0]        # in DH frame i
//! inertia = [[4.81e-3, 0, 0], [0, 4.81e-2, 0], [0, 0, 4.81e-2]]   # about the COM, DH frame i axes
//! armature = 0.0                 # optional: rotor inertia through the gear, J_rotor N^2 [kg m^2]
//! damping = 0.0                  # optional: viscous [N m s/rad], carried, not applied
//! friction = 0.0                 # optional: Coulomb [N m], carried, not applied
//! ```
//!
//! * Modified: `T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`. The joint frame of the
//!   model is DH frame i itself; COM and inertia are taken as given.
//! * Standard: `A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`. The joint frame i of the model is DH
//!   frame i-1 moved by joint i; body data given in the distal DH frame i (as the Robotics Toolbox
//!   does) are moved into it by `X_i = Rz(offset) Tz(d) Tx(a) Rx(alpha)` (prismatic:
//!   `Rz(theta) Tz(offset + d) Tx(a) Rx(alpha)`), and `X_n` becomes part of the tool frame.
//!
//! Revolute joints: `theta_i = q_i + offset_i`; prismatic: `d_i + offset_i + q_i`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::{deserialize_toml, isometry, mat3, rpy};
use crate::error::{Error, Result};
use crate::model::{Drive, FieldPaths, Inertia, JointKind, JointSpec, Limits, Model, Validation};

#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum Convention {
    Standard,
    Modified,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: Option<String>,
    convention: Convention,
    gravity: [f64; 3],
    base: Option<Pose>,
    tool: Option<Pose>,
    links: Vec<Link>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Pose {
    #[serde(default)]
    translation: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

impl Pose {
    fn isometry(&self) -> Isometry3<f64> {
        isometry(&rpy(self.rpy), Vector3::from(self.translation))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Link {
    name: Option<String>,
    #[serde(rename = "type")]
    kind: JointKind,
    alpha_prev: Option<f64>,
    a_prev: Option<f64>,
    alpha: Option<f64>,
    a: Option<f64>,
    #[serde(default)]
    d: f64,
    #[serde(default)]
    theta: f64,
    #[serde(default)]
    offset: f64,
    limits: Option<DhLimits>,
    mass: f64,
    com: [f64; 3],
    inertia: [[f64; 3]; 3],
    #[serde(default)]
    armature: f64,
    #[serde(default)]
    damping: f64,
    #[serde(default)]
    friction: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DhLimits {
    lower: f64,
    upper: f64,
    velocity: Option<f64>,
    acceleration: Option<f64>,
    effort: Option<f64>,
}

fn rz(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t),
    )
}
fn rx(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t),
    )
}
fn tz(d: f64) -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, d)
}
fn tx(a: f64) -> Isometry3<f64> {
    Isometry3::translation(a, 0.0, 0.0)
}

/// The pair `(alpha, a)` for the convention, refusing the other convention's keys.
fn twist(source: &str, i: usize, l: &Link, conv: Convention) -> Result<(f64, f64)> {
    let (used, unused, names) = match conv {
        Convention::Modified => (
            (l.alpha_prev, l.a_prev),
            (l.alpha, l.a),
            ("alpha_prev", "a_prev", "alpha", "a"),
        ),
        Convention::Standard => (
            (l.alpha, l.a),
            (l.alpha_prev, l.a_prev),
            ("alpha", "a", "alpha_prev", "a_prev"),
        ),
    };
    for (val, key) in [(unused.0, names.2), (unused.1, names.3)] {
        if let Some(v) = val {
            return Err(Error::invalid(
                source,
                format!("links[{i}].{key}"),
                v,
                format!(
                    "not a parameter of the {} convention (use `{}` / `{}`)",
                    if conv == Convention::Modified {
                        "modified"
                    } else {
                        "standard"
                    },
                    names.0,
                    names.1
                ),
            ));
        }
    }
    Ok((used.0.unwrap_or(0.0), used.1.unwrap_or(0.0)))
}

/// Parse a DH table.
pub fn from_str(text: &str, source: &str, validation: Validation) -> Result<Model> {
    let file: File = deserialize_toml(text, source)?;
    let base = file
        .base
        .as_ref()
        .map(Pose::isometry)
        .unwrap_or_else(Isometry3::identity);
    let mut tool = file
        .tool
        .as_ref()
        .map(Pose::isometry)
        .unwrap_or_else(Isometry3::identity);
    let mut specs = Vec::with_capacity(file.links.len());
    // standard DH: the constant part X_{i-1} of the previous row becomes joint i's placement
    let mut previous = base;
    for (i, l) in file.links.iter().enumerate() {
        let (alpha, a) = twist(source, i, l, file.convention)?;
        for (key, v) in [
            ("d", l.d),
            ("theta", l.theta),
            ("offset", l.offset),
            ("alpha", alpha),
            ("a", a),
        ] {
            if !v.is_finite() {
                return Err(Error::invalid(
                    source,
                    format!("links[{i}].{key}"),
                    v,
                    "not finite",
                ));
            }
        }
        let prismatic = l.kind == JointKind::Prismatic;
        let (placement, body_in_joint) = match file.convention {
            Convention::Modified => {
                let screw = if prismatic {
                    rz(l.theta) * tz(l.d + l.offset)
                } else {
                    rz(l.offset) * tz(l.d)
                };
                let pre = if i == 0 { base } else { Isometry3::identity() };
                (pre * rx(alpha) * tx(a) * screw, Isometry3::identity())
            }
            Convention::Standard => {
                let x = if prismatic {
                    rz(l.theta) * tz(l.offset + l.d) * tx(a) * rx(alpha)
                } else {
                    rz(l.offset) * tz(l.d) * tx(a) * rx(alpha)
                };
                let p = std::mem::replace(&mut previous, x);
                (p, x)
            }
        };
        let body = Inertia {
            mass: l.mass,
            com: Vector3::from(l.com),
            inertia_com: mat3(l.inertia),
        }
        .transformed(&body_in_joint);
        let limits = match &l.limits {
            Some(x) => Limits {
                lower: x.lower,
                upper: x.upper,
                velocity: x.velocity,
                acceleration: x.acceleration,
                effort: x.effort,
            },
            None => Limits::NONE,
        };
        let r = placement.rotation.to_rotation_matrix().into_inner();
        specs.push(JointSpec {
            name: l.name.clone().unwrap_or_else(|| format!("joint{}", i + 1)),
            kind: l.kind,
            parent: i.checked_sub(1),
            axis: Vector3::z(),
            placement_rotation: r,
            placement_translation: placement.translation.vector,
            limits,
            body,
            drive: Drive {
                armature: l.armature,
                damping: l.damping,
                friction: l.friction,
            },
            fields: FieldPaths::under(&format!("links[{i}]"), None),
        });
    }
    if file.convention == Convention::Standard {
        tool = previous * tool;
    }
    let name = file.name.unwrap_or_else(|| "robot".into());
    Model::from_specs(
        source,
        &name,
        specs,
        Vector3::from(file.gravity),
        tool,
        validation,
    )
}
