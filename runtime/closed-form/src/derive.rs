//! The derivation: the reference path of `tellegen_dynamics::paper` (section 2.2.4, equation by
//! equation) run on symbols. Nothing here restates the dynamics: the torques, reactions, `A`
//! and `B` are what `solve_graph`, `drive_and_reactions`, `eq33_mass_matrix_of` and
//! `eq35_right_hand_side_of` compute when their scalars are [`Expr`] instead of `f64`.

use std::time::{Duration, Instant};

use nalgebra::{Matrix3, Vector3};
use tellegen_dynamics::paper::{self, Coordinate, GraphScalar, Parameters};
use tellegen_dynamics::{JointKind, Model};

use crate::error::{Error, Result};
use crate::expr::{Arena, Expr, with_arena};
use crate::symbols::{ParamClass, Symbol, Symbols};

/// Longest chain the symbolic path takes. A 30-joint chain derives in about 0.15 s, but its
/// `A` alone is some 90 000 shared operations (BENCHMARKS.md), and the work grows as n^3:
/// beyond this the generated code stops being a sensible artefact, and the limit keeps a
/// mistaken input from filling memory.
pub const MAX_DOF: usize = 30;

/// Numbers smaller than this (placement rotations of `+-90 deg` DH twists, the `1e-17` left by
/// `cos(pi/2)`) are taken as exact zeros, and entries this close to `+-1` as `+-1`: the model
/// changes by less than its own rounding, and the structure (which products vanish) shows.
pub const SNAP: f64 = 1e-13;

/// Which model parameters stay symbols; the others are numbers folded into the expressions.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Options {
    /// The parameter classes kept as symbols (none: every parameter a number).
    pub symbolic: Vec<ParamClass>,
}

/// The equations of motion of one model in closed form: roots in one shared expression graph.
#[derive(Debug, Clone)]
pub struct ClosedForm {
    /// The model's name.
    pub model: String,
    /// Each joint's kind (revolute or prismatic), base to tip.
    pub kinds: Vec<JointKind>,
    /// The atoms the expressions are made of.
    pub symbols: Symbols,
    /// The shared expression graph that the roots below index.
    pub arena: Arena,
    /// Inverse dynamics `T_i(q, q', q'')`.
    pub tau: Vec<u32>,
    /// `A(q)`, row-major, full (symmetric: `a_ij` and `a_ji` are one node).
    pub mass_matrix: Vec<u32>,
    /// `B(q, q', T) = T - h(q, q')`.
    pub rhs: Vec<u32>,
    /// Joint reactions at `C_{p(i),i}` (`C_{i-1,i}` in a chain), joint frame i: `[fx, fy, fz, nx, ny, nz]` per joint
    /// (same convention as `tellegen_dynamics::joint_reactions`).
    pub reactions: Vec<[u32; 6]>,
    /// Wall time of the derivation.
    pub elapsed: Duration,
}

impl ClosedForm {
    /// Degrees of freedom (joints).
    pub fn dof(&self) -> usize {
        self.kinds.len()
    }
}

fn snap(x: f64) -> f64 {
    if x.abs() < SNAP {
        0.0
    } else if (x.abs() - 1.0).abs() < SNAP {
        x.signum()
    } else {
        x
    }
}

/// Builds the parameters: symbols for the chosen classes where the model's value is not zero
/// (a zero stays an exact zero, so the structure of the chain shows), numbers elsewhere.
fn parameters(model: &Model, options: &Options, symbols: &mut Symbols) -> Parameters<Expr> {
    let mut value = |class: ParamClass, joint: usize, component: &'static str, x: f64| {
        let x = snap(x);
        if x != 0.0 && options.symbolic.contains(&class) {
            Expr::atom(symbols.push(Symbol::Parameter {
                class,
                joint,
                component,
                value: x,
            }))
        } else {
            Expr::constant(x)
        }
    };
    const AXES: [&str; 3] = ["x", "y", "z"];
    const PAIRS: [[&str; 3]; 3] = [["xx", "xy", "xz"], ["xy", "yy", "yz"], ["xz", "yz", "zz"]];
    let joints = model
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let translation = Vector3::from_fn(|r, _| {
                value(
                    ParamClass::Length,
                    i,
                    AXES[r],
                    j.placement.translation.vector[r],
                )
            });
            let mass = value(ParamClass::Mass, i, "", j.body.mass);
            let com = Vector3::from_fn(|r, _| value(ParamClass::Com, i, AXES[r], j.body.com[r]));
            // one symbol per independent entry of the symmetric tensor
            let mut upper = [[Expr::constant(0.0); 3]; 3];
            for r in 0..3 {
                for c in r..3 {
                    upper[r][c] = value(
                        ParamClass::Inertia,
                        i,
                        PAIRS[r][c],
                        j.body.inertia_com[(r, c)],
                    );
                }
            }
            let inertia_com = Matrix3::from_fn(|r, c| upper[r.min(c)][r.max(c)]);
            paper::JointParameters {
                kind: j.kind,
                parent: j.parent,
                axis: j.axis.into_inner().map(snap),
                rotation: j
                    .placement
                    .rotation
                    .to_rotation_matrix()
                    .into_inner()
                    .map(snap),
                translation,
                mass,
                com,
                inertia_com,
            }
        })
        .collect();
    Parameters {
        joints,
        gravity: model.gravity.map(|g| Expr::constant(snap(g))),
    }
}

/// Whether the torques, `B` and the reactions are independent of the first joint coordinate.
///
/// Moving the whole chain about (revolute) or along (prismatic) the first joint axis changes
/// no body-frame quantity, so the kinetic energy, and with it `A(q)` and the velocity terms,
/// never depend on `q_1`. Gravity does not either when the first joint is prismatic (a uniform
/// field does the same work wherever the chain is) or revolute about an axis parallel to
/// gravity. In those cases the derivation sets `q_1 = 0` and the world-frame terms of the
/// procedure lose a rotation; `A` is derived with `q_1 = 0` in every case. In a tree the first
/// joint moves its own subtree only, and nothing outside it depends on `q_1` at all. The
/// generated-code tests evaluate at random `q_1` and check against the numeric core.
pub fn first_coordinate_free(model: &Model) -> bool {
    let j = &model.joints[0];
    let axis = j.placement.rotation * j.axis.into_inner();
    j.kind == JointKind::Prismatic
        || axis.cross(&model.gravity).norm() <= SNAP * model.gravity.norm()
}

/// Derives torques, `A`, `B` and the reactions of `model` in closed form.
pub fn derive(model: &Model, options: &Options) -> Result<ClosedForm> {
    let n = model.nv();
    if n > MAX_DOF {
        return Err(Error::TooManyJoints {
            model: model.name.clone(),
            n,
            limit: MAX_DOF,
        });
    }
    if let Some(j) = model.joints.iter().find(|j| j.drive.armature != 0.0) {
        return Err(Error::Armature {
            model: model.name.clone(),
            joint: j.name.clone(),
            armature: j.drive.armature,
        });
    }
    let start = Instant::now();
    let mut symbols = Symbols::default();
    let ((tau, mass_matrix, rhs, reactions), arena) = with_arena(|| {
        let mut atom = |s: Symbol| Expr::atom(symbols.push(s));
        let x: Vec<Coordinate<Expr>> = model
            .joints
            .iter()
            .enumerate()
            .map(|(joint, j)| match j.kind {
                JointKind::Revolute => Coordinate {
                    value: Expr::constant(0.0),
                    cos: atom(Symbol::Cos { joint }),
                    sin: atom(Symbol::Sin { joint }),
                },
                JointKind::Prismatic => Coordinate {
                    value: atom(Symbol::Position { joint }),
                    cos: Expr::constant(1.0),
                    sin: Expr::constant(0.0),
                },
            })
            .collect();
        // The first coordinate set to zero where nothing can depend on it (see
        // `first_coordinate_free`): for A always, for the rest under its condition.
        let mut x_fixed = x.clone();
        x_fixed[0] = Coordinate {
            value: Expr::constant(0.0),
            cos: Expr::constant(1.0),
            sin: Expr::constant(0.0),
        };
        let x = if first_coordinate_free(model) {
            x_fixed.clone()
        } else {
            x
        };
        let qd: Vec<Expr> = (0..n)
            .map(|joint| atom(Symbol::Velocity { joint }))
            .collect();
        let qdd: Vec<Expr> = (0..n)
            .map(|joint| atom(Symbol::Acceleration { joint }))
            .collect();
        let drive: Vec<Expr> = (0..n).map(|joint| atom(Symbol::Drive { joint })).collect();
        let p = parameters(model, options, &mut symbols);
        let variables = paper::solve_graph(&p, &x, &qd, &qdd, None);
        let (tau, reactions) = paper::drive_and_reactions(&p, &variables);
        let a = paper::eq33_mass_matrix_of(&p, &x_fixed);
        let b = paper::eq35_right_hand_side_of(&p, &x, &qd, &drive, None);
        let id = |e: &Expr| e.id();
        (
            tau.iter().map(id).collect::<Vec<_>>(),
            // row-major; the reference forms a_ij and a_ji alike, the upper triangle is kept
            (0..n * n)
                .map(|k| {
                    let (i, j) = (k / n, k % n);
                    a[(i.min(j), i.max(j))].id()
                })
                .collect::<Vec<_>>(),
            b.iter().map(id).collect::<Vec<_>>(),
            reactions
                .iter()
                .map(|r| {
                    let f = r.force;
                    let m = r.moment;
                    [f.x, f.y, f.z, m.x, m.y, m.z].map(|e| e.id())
                })
                .collect::<Vec<_>>(),
        )
    });
    Ok(ClosedForm {
        model: model.name.clone(),
        kinds: model.joints.iter().map(|j| j.kind).collect(),
        symbols,
        arena,
        tau,
        mass_matrix,
        rhs,
        reactions,
        elapsed: start.elapsed(),
    })
}
