//! Seeded random chains (feature `sample`): mixed revolute/prismatic joints with random axes,
//! placements, centres of mass and full, physically consistent inertia tensors. Used by the tests
//! that check algorithms against each other and by the benchmarks.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::model::{Drive, Inertia, Joint, JointKind, Limits, Model};

fn unit_vector(rng: &mut StdRng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if (0.1..=1.0).contains(&n) {
            return v / n;
        }
    }
}

fn rotation(rng: &mut StdRng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(
        &Unit::new_normalize(unit_vector(rng)),
        rng.random_range(-3.1..3.1),
    )
}

/// A random rigid body: principal moments from three positive second moments (so the triangle
/// inequality holds), rotated arbitrarily.
fn inertia(rng: &mut StdRng) -> Inertia {
    let mass = rng.random_range(0.2..5.0);
    let s: [f64; 3] = [0, 1, 2].map(|_| mass * rng.random_range(0.001..0.05));
    let d = Matrix3::from_diagonal(&Vector3::new(s[1] + s[2], s[0] + s[2], s[0] + s[1]));
    let r = Rotation3::from(rotation(rng)).into_inner();
    Inertia {
        mass,
        com: Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        ),
        inertia_com: r * d * r.transpose(),
    }
}

/// A random chain of `n` joints; `prismatic_share` in [0, 1] is the probability of a prismatic
/// joint. Gravity `[0, 0, -9.81]`.
pub fn random_chain(n: usize, prismatic_share: f64, seed: u64) -> Model {
    random_model(n, prismatic_share, seed, false)
}

/// A random tree of `n` joints: each hangs from a random joint on the path from the joint before
/// it back to the base, or (one in ten) from the base itself, so that the joints are numbered
/// depth-first (every subtree contiguous, as Pinocchio's algorithms assume; ours need only
/// parents before children); otherwise as [`random_chain`].
pub fn random_tree(n: usize, prismatic_share: f64, seed: u64) -> Model {
    random_model(n, prismatic_share, seed, true)
}

fn random_model(n: usize, prismatic_share: f64, seed: u64, tree: bool) -> Model {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut parents: Vec<Option<usize>> = Vec::with_capacity(n);
    for i in 0..n {
        let parent = match i {
            0 => None,
            _ if !tree => Some(i - 1),
            _ if rng.random_bool(0.1) => None,
            _ => {
                // the path from joint i-1 back to its root
                let mut path = vec![i - 1];
                while let Some(p) = parents[*path.last().unwrap()] {
                    path.push(p);
                }
                Some(path[rng.random_range(0..path.len())])
            }
        };
        parents.push(parent);
    }
    let joints = (0..n)
        .map(|i| Joint {
            name: format!("j{i}"),
            parent: parents[i],
            kind: if rng.random_bool(prismatic_share) {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            axis: Unit::new_normalize(unit_vector(&mut rng)),
            placement: Isometry3::from_parts(
                Translation3::new(
                    rng.random_range(-0.4..0.4),
                    rng.random_range(-0.4..0.4),
                    rng.random_range(-0.4..0.4),
                ),
                rotation(&mut rng),
            ),
            limits: Limits::NONE,
            body: inertia(&mut rng),
            drive: Drive::NONE,
        })
        .collect();
    Model::new(
        &format!("random{}{n}", if tree { "-tree" } else { "" }),
        joints,
        Vector3::new(0.0, 0.0, -9.81),
        Isometry3::identity(),
    )
}

/// A random state `(q, q', q'')` with entries in `[-2, 2]`, `[-2, 2]`, `[-5, 5]`.
pub fn random_state(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut v = |a: f64| {
        (0..n)
            .map(|_| rng.random_range(-a..a))
            .collect::<Vec<f64>>()
    };
    (v(2.0), v(2.0), v(5.0))
}
