//! The immutable robot model: an open kinematic chain of `n` one-degree-of-freedom joints.
//!
//! # Frames
//! * **World frame** `O0 x0 y0 z0`: the base frame of the paper; gravity is given in it.
//! * **Joint frame i** (i = 0..n-1 in code, joint i+1 in the paper): attached to body i, origin `o_i`
//!   on the joint axis. At `q_i = 0` it sits at [`Joint::placement`] relative to joint frame i-1
//!   (joint frame -1 is the world frame). Kinematics:
//!   `T_world_i(q) = T_world_(i-1)(q) * placement_i * J_i(q_i)`, with `J_i` the rotation by `q_i`
//!   about `axis` (revolute) or the translation `q_i * axis` (prismatic).
//! * Body i (link i of the paper) is rigidly attached to joint frame i; its centre of mass `C_i`
//!   and inertia tensor are given in joint frame i.
//!
//! In the paper's energy graph the contact point `C_{i-1,i}` of joint i is the joint-frame origin
//! `o_i`: for a revolute joint it lies on the axis and is fixed in both adjacent links; for a
//! prismatic joint it is fixed in body i and slides along the axis relative to body i-1.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::spatial::{Force, RigidInertia};

/// Kind of a one-degree-of-freedom joint (the paper's "fifth class" joints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// Rotation about the axis; `q` in rad, torque in N m.
    Revolute,
    /// Translation along the axis; `q` in m, force in N.
    Prismatic,
}

/// Joint limits. Position limits are required; velocity, acceleration and effort limits are
/// optional (the planner enforces what is given).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Limits {
    /// Lowest position \[rad or m\].
    pub lower: f64,
    /// Highest position \[rad or m\].
    pub upper: f64,
    /// Largest speed \[rad/s or m/s\].
    pub velocity: Option<f64>,
    /// Largest acceleration \[rad/s^2 or m/s^2\].
    pub acceleration: Option<f64>,
    /// Largest drive torque or force \[N m or N\].
    pub effort: Option<f64>,
}

impl Limits {
    /// Unlimited motion (all limits infinite / absent).
    pub const NONE: Limits = Limits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: None,
        acceleration: None,
        effort: None,
    };
}

/// Mass properties of one body.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Inertia {
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass `C_i` in joint frame i \[m\].
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the axes of joint frame i [kg m^2].
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    /// A point mass at `com`.
    pub fn point(mass: f64, com: Vector3<f64>) -> Self {
        Inertia {
            mass,
            com,
            inertia_com: Matrix3::zeros(),
        }
    }

    /// The sum of two bodies expressed in the same frame (used to merge fixed joints).
    pub fn merged(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia {
                mass: 0.0,
                com: Vector3::zeros(),
                inertia_com: self.inertia_com + other.inertia_com,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift =
            |m: f64, d: Vector3<f64>| m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
        let inertia_com = self.inertia_com
            + shift(self.mass, self.com - com)
            + other.inertia_com
            + shift(other.mass, other.com - com);
        Inertia {
            mass,
            com,
            inertia_com,
        }
    }

    /// The same body seen from a frame in which the body's frame is at `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Inertia {
        let r = pose.rotation.to_rotation_matrix().into_inner();
        Inertia {
            mass: self.mass,
            com: pose.transform_point(&self.com.into()).coords,
            inertia_com: r * self.inertia_com * r.transpose(),
        }
    }
}

/// A mimic joint (URDF `<mimic>`): joint `joint` follows joint `source`,
/// `q_joint = multiplier q_source + offset` (indices into [`Model::joints`]; the source is no
/// mimic itself).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Mimic {
    /// The joint that follows.
    pub joint: usize,
    /// The joint it follows.
    pub source: usize,
    /// `multiplier` of `q_joint = multiplier q_source + offset`.
    pub multiplier: f64,
    /// `offset` of the same \[rad or m\].
    pub offset: f64,
}

/// The drive of a joint, beside the rigid bodies (Pinocchio's `model.armature`, `model.damping`,
/// `model.friction`).
///
/// * `armature` enters the dynamics as Pinocchio has it: `armature_i q''_i` is added to the
///   inverse dynamics, `armature_i` to the diagonal of the mass matrix (so to the forward
///   dynamics) and `armature_i q'_i^2 / 2` to the kinetic energy. It is the rotor's inertia
///   reflected through the gear, `J_rotor N^2` (kg m^2, or kg for a prismatic joint).
/// * `damping` (viscous, N m s/rad) and `friction` (Coulomb, N m) are the URDF's `<dynamics>`:
///   carried in the model and reported, but, as in Pinocchio's RNEA and ABA, not applied by the
///   rigid-body algorithms (they are a drive model's, with their sign conventions at `q' = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Drive {
    /// Rotor inertia reflected through the gear \[kg m^2 or kg\].
    pub armature: f64,
    /// Viscous friction \[N m s/rad or N s/m\] (carried, not applied).
    pub damping: f64,
    /// Coulomb friction \[N m or N\] (carried, not applied).
    pub friction: f64,
}

impl Drive {
    /// No rotor, no losses.
    pub const NONE: Drive = Drive {
        armature: 0.0,
        damping: 0.0,
        friction: 0.0,
    };
}

/// One joint and the body that follows it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Joint {
    /// Its name in the file.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The joint whose body this joint's body hangs from (`None`: the base), always before it
    /// (`parent < i`): `i - 1` in a chain; a tree (two fingers on a hand) has joints with the same
    /// parent.
    pub parent: Option<usize>,
    /// Unit joint axis in joint frame i (`e_3^(i)` of the paper when it is the z axis).
    pub axis: Unit<Vector3<f64>>,
    /// Pose of joint frame i relative to joint frame `parent` (or the world) at `q_i = 0`.
    pub placement: Isometry3<f64>,
    /// Its position, speed, acceleration and effort limits.
    pub limits: Limits,
    /// Body i, rigidly attached to joint frame i.
    pub body: Inertia,
    /// Rotor inertia and losses of the joint's drive.
    pub drive: Drive,
}

/// A per-joint value [`Model::with_joint_values`] sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointValue {
    /// [`Drive::armature`] [kg m^2 or kg].
    Armature,
    /// [`Limits::acceleration`] [rad/s^2 or m/s^2].
    Acceleration,
}

impl JointValue {
    /// The key as a set file writes it.
    pub fn name(self) -> &'static str {
        match self {
            JointValue::Armature => "armature",
            JointValue::Acceleration => "acceleration",
        }
    }
}

/// What a [`Frame`] stands for in the file it came from (Pinocchio's frame types).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameKind {
    /// A moving joint's own frame (joint frame i).
    Joint,
    /// A link's frame (URDF `<link>`).
    Body,
    /// A fixed joint's frame (URDF `type="fixed"`): its child link's frame.
    FixedJoint,
    /// The tool frame ([`Model::tool_frame`]; every model has one).
    Tool,
}

/// A named frame rigidly attached to a body (or to the base).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Frame {
    /// Its name in the file (a link's, a joint's, `tool`).
    pub name: String,
    /// What it stands for.
    pub kind: FrameKind,
    /// The joint whose body carries the frame; `None`: the base (world frame).
    pub parent: Option<usize>,
    /// Pose of the frame in joint frame `parent` (or the world).
    pub placement: Isometry3<f64>,
}

/// Where each part of a joint came from in its file, for error messages
/// (e.g. `joints[2].body.mass`, `links[1].mass`, `link 'forearm' <inertial><mass>`).
#[derive(Debug, Clone, Default)]
pub struct FieldPaths {
    /// The joint itself.
    pub joint: String,
    /// Its type.
    pub kind: String,
    /// Its axis.
    pub axis: String,
    /// Its placement.
    pub placement: String,
    /// Its limits.
    pub limits: String,
    /// Its body's mass.
    pub mass: String,
    /// Its body's centre of mass.
    pub com: String,
    /// Its body's inertia.
    pub inertia: String,
    /// Its drive (armature, damping, friction).
    pub drive: String,
}

impl FieldPaths {
    /// Paths `{prefix}.{name}` for every part, with the body fields under `{prefix}.{body}`.
    pub fn under(prefix: &str, body: Option<&str>) -> Self {
        let b = match body {
            Some(b) => format!("{prefix}.{b}"),
            None => prefix.to_owned(),
        };
        FieldPaths {
            joint: prefix.to_owned(),
            kind: format!("{prefix}.type"),
            axis: format!("{prefix}.axis"),
            placement: format!("{prefix}.placement"),
            limits: format!("{prefix}.limits"),
            mass: format!("{b}.mass"),
            com: format!("{b}.com"),
            inertia: format!("{b}.inertia"),
            drive: prefix.to_owned(),
        }
    }
}

/// A joint as read from a file, before validation.
#[derive(Debug, Clone)]
pub struct JointSpec {
    /// See [`Joint::name`].
    pub name: String,
    /// See [`Joint::kind`].
    pub kind: JointKind,
    /// See [`Joint::parent`]; must be before this joint.
    pub parent: Option<usize>,
    /// Joint axis in joint frame i, not yet normalised (validation refuses a zero axis).
    pub axis: Vector3<f64>,
    /// Rotation of [`Joint::placement`], not yet checked to be orthonormal.
    pub placement_rotation: Matrix3<f64>,
    /// Translation of [`Joint::placement`] \[m\].
    pub placement_translation: Vector3<f64>,
    /// See [`Joint::limits`].
    pub limits: Limits,
    /// See [`Joint::body`].
    pub body: Inertia,
    /// See [`Joint::drive`].
    pub drive: Drive,
    /// Where each part came from, for the validation's errors.
    pub fields: FieldPaths,
}

/// How strictly bodies are checked.
///
/// Always refused: a negative or non-finite mass, a non-finite centre of mass or inertia, an
/// inertia that is not symmetric or not positive semi-definite. Always accepted: massless links
/// (a link without `<inertial>`), point masses and rods (semi-definite inertias). A body whose
/// principal moments break the triangle inequality (the largest exceeds the sum of the others)
/// is no rigid body on its own, but textbook models have them (Corke's PUMA 560 link 1: mass 0,
/// inertia about one axis only) and Pinocchio loads them: it loads with a warning
/// ([`Model::warnings`]), and is refused when `strict`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Validation {
    /// Refuse bodies that break the triangle inequality instead of warning.
    pub strict: bool,
}

/// `R(q) = a + sin(q) b + (1 - cos q) c`: placement rotation times the Rodrigues rotation about the
/// axis, expanded once at load time so that the kinematics costs 18 multiply-adds per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointCache {
    pub(crate) rot_a: Matrix3<f64>,
    pub(crate) rot_b: Matrix3<f64>,
    pub(crate) rot_c: Matrix3<f64>,
    /// Placement translation (joint frame i-1).
    pub(crate) trans: Vector3<f64>,
    /// Placement rotation times the axis (the axis in joint frame i-1 axes, prismatic joints).
    pub(crate) axis_parent: Vector3<f64>,
    pub(crate) axis: Vector3<f64>,
    pub(crate) motion: JointMotion,
    /// Centre of mass of the body (joint frame), kept beside the kinematics for locality.
    pub(crate) com: Vector3<f64>,
    /// [`Drive::armature`].
    pub(crate) armature: f64,
    /// [`Joint::parent`], [`NO_PARENT`] for the base (kept beside the kinematics for locality).
    pub(crate) parent: usize,
}

/// [`JointCache::parent`] of a joint on the base.
pub(crate) const NO_PARENT: usize = usize::MAX;

/// A joint in its *axis frame*: joint frame i turned by a constant `Q_i` that takes `z` onto the
/// joint axis (`Q_{-1}` = identity), so that every joint turns about or slides along its own `z`
/// and a general axis costs what a DH joint costs. The mass-matrix kernels run on this chain
/// (the mass matrix does not depend on the frames the bodies are described in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AxisJoint {
    /// `Q_{i-1}^T R_pl Q_i`: axis frame i at `q = 0` in axis frame i-1.
    pub(crate) rot: Matrix3<f64>,
    /// `Q_{i-1}^T p`: origin of axis frame i at `q = 0` in axis frame i-1.
    pub(crate) trans: Vector3<f64>,
    /// Prismatic joints: the sliding direction in axis frame i-1 (`Q_{i-1}^T R_pl a`).
    pub(crate) slide: Vector3<f64>,
    pub(crate) prismatic: bool,
    pub(crate) mass: f64,
    /// Centre of mass, axis frame i.
    pub(crate) com: Vector3<f64>,
    /// Inertia about the centre of mass, axis-frame axes.
    pub(crate) inertia_com: Matrix3<f64>,
    /// Inertia about the axis-frame origin, axis-frame axes.
    pub(crate) body: RigidInertia,
    /// `Some(k)` when the joint's axis is axis `k` of its parent's axis frame (`rot`'s column 2
    /// is `+-e_k`, so row `k` of the joint's transform is `+-e_z` at every `q` and its other rows
    /// have no `z` entry): the URDFs' quarter-turn placements. Those entries are then exact, and
    /// the mass matrix moves wrenches across the joint with 5 multiplications a vector instead
    /// of 9.
    pub(crate) aligned_row: Option<usize>,
}

/// Entries of an axis-frame rotation this close to 0 or +-1 are rounding (a quarter turn made
/// exact where it loads, then held as a quaternion), and are made exact.
const ALIGNED_EPS: f64 = 1e-12;

/// The row `k` along which `rot`'s column 2 lies, with that column and row made exact.
fn align(rot: &mut Matrix3<f64>) -> Option<usize> {
    let k = (0..3).find(|&k| (rot[(k, 2)].abs() - 1.0).abs() < ALIGNED_EPS)?;
    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
    let zeros = [(a, 2), (b, 2), (k, 0), (k, 1)];
    if zeros.iter().any(|&e| rot[e].abs() >= ALIGNED_EPS) {
        return None;
    }
    for e in zeros {
        rot[e] = 0.0;
    }
    rot[(k, 2)] = rot[(k, 2)].signum();
    Some(k)
}

impl AxisJoint {
    /// The joints in axis frames (each relative to its parent's axis frame).
    fn chain(joints: &[Joint]) -> Vec<AxisJoint> {
        let turns: Vec<Matrix3<f64>> = joints
            .iter()
            .map(|j| z_onto(&j.axis.into_inner()))
            .collect();
        joints
            .iter()
            .zip(&turns)
            .map(|(j, &q)| {
                let a = j.axis.into_inner();
                let q_parent = j.parent.map_or_else(Matrix3::identity, |p| turns[p]);
                let r_pl = j.placement.rotation.to_rotation_matrix().into_inner();
                let com = q.transpose() * j.body.com;
                let inertia_com = q.transpose() * j.body.inertia_com * q;
                let mut rot = q_parent.transpose() * r_pl * q;
                let aligned_row = align(&mut rot);
                AxisJoint {
                    rot,
                    trans: q_parent.transpose() * j.placement.translation.vector,
                    slide: q_parent.transpose() * r_pl * a,
                    prismatic: j.kind == JointKind::Prismatic,
                    mass: j.body.mass,
                    com,
                    inertia_com,
                    body: RigidInertia::new(j.body.mass, &com, &inertia_com),
                    aligned_row,
                }
            })
            .collect()
    }

    /// Pose of axis frame i in axis frame i-1 at joint value `q`: `(R, p)`.
    #[inline(always)]
    pub(crate) fn transform(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        if self.prismatic {
            (self.rot, self.trans + self.slide * q)
        } else {
            (crate::spatial::then_rz(&self.rot, q), self.trans)
        }
    }

    /// `S_i . f` for `f` in axis frame i: one component, `S_i` is `z`.
    #[inline(always)]
    pub(crate) fn project(&self, f: &Force) -> f64 {
        if self.prismatic { f.lin.z } else { f.ang.z }
    }

    /// `S_i . (X^* f)` for a wrench `f` in axis frame i+1, whose pose in frame i is `(r, p)`:
    /// the one component of `f.to_parent(r, p)` that [`Self::project`] reads (11 instead of 24
    /// multiplications).
    #[inline(always)]
    pub(crate) fn project_from_child(&self, f: &Force, r: &Matrix3<f64>, p: &Vector3<f64>) -> f64 {
        let row3 = |v: &Vector3<f64>| r.m31 * v.x + r.m32 * v.y + r.m33 * v.z;
        if self.prismatic {
            row3(&f.lin)
        } else {
            let lin_x = r.m11 * f.lin.x + r.m12 * f.lin.y + r.m13 * f.lin.z;
            let lin_y = r.m21 * f.lin.x + r.m22 * f.lin.y + r.m23 * f.lin.z;
            row3(&f.ang) + p.x * lin_y - p.y * lin_x
        }
    }

    /// `S_i . (X^* I) S_i` for an inertia `i` in axis frame i+1, whose pose in frame i is
    /// `(r, p)`: the one entry of `i.to_parent(r, p)` that `project(column(..))` reads.
    /// Revolute: `(R I_O R^T)_33 + 2 (u_x p_x + u_y p_y)` with `u = R h + m p / 2`.
    #[inline(always)]
    pub(crate) fn diagonal_from_child(
        &self,
        i: &RigidInertia,
        r: &Matrix3<f64>,
        p: &Vector3<f64>,
    ) -> f64 {
        if self.prismatic {
            i.m
        } else {
            let r3 = Vector3::new(r.m31, r.m32, r.m33);
            let zz = r3.dot(&crate::spatial::mulv(&i.i_o, &r3));
            let u_x = r.m11 * i.h.x + r.m12 * i.h.y + r.m13 * i.h.z + 0.5 * i.m * p.x;
            let u_y = r.m21 * i.h.x + r.m22 * i.h.y + r.m23 * i.h.z + 0.5 * i.m * p.y;
            zz + 2.0 * (u_x * p.x + u_y * p.y)
        }
    }

    /// `I S_i` for an inertia `i` in axis frame i.
    #[inline(always)]
    pub(crate) fn column(&self, i: &RigidInertia) -> Force {
        if self.prismatic {
            // S = (0, z): ang = h x z, lin = m z
            Force {
                ang: Vector3::new(i.h.y, -i.h.x, 0.0),
                lin: Vector3::new(0.0, 0.0, i.m),
            }
        } else {
            // S = (z, 0): ang = I_O z, lin = -h x z
            Force {
                ang: Vector3::new(i.i_o.m13, i.i_o.m23, i.i_o.m33),
                lin: Vector3::new(-i.h.y, i.h.x, 0.0),
            }
        }
    }
}

/// Trees whose subtrees hold at least this many joints on average take the mass matrix's block
/// kernel (BENCHMARKS.md, paired runs: the Panda, mean subtree 4.9, 0.92x the other kernel's
/// time; Baxter, 4.7, 0.88-0.94x; TIAGo dual, 9.2, 0.75-0.90x; the Allegro hand, 2.5, 1.15-1.27x).
const BLOCK_MEAN_SUBTREE: usize = 4;

/// [`preorder_subtrees`] of a tree deep enough for the block kernel.
fn block_subtrees(joints: &[Joint]) -> Option<Vec<usize>> {
    let n = joints.len();
    let end = preorder_subtrees(joints)?;
    let total: usize = end.iter().enumerate().map(|(i, e)| e - i).sum();
    (first_branch(joints).is_some() && total >= BLOCK_MEAN_SUBTREE * n).then_some(end)
}

/// Each joint's subtree end if the joints are numbered depth-first (preorder: every subtree is
/// the contiguous range `i..end[i]`), else `None`. Preorder holds when each joint's parent is on
/// the path from the joint before it back to the base.
pub(crate) fn preorder_subtrees(joints: &[Joint]) -> Option<Vec<usize>> {
    for (j, joint) in joints.iter().enumerate().skip(1) {
        if let Some(p) = joint.parent {
            let mut k = Some(j - 1);
            while k.is_some_and(|k| k != p) {
                k = k.and_then(|k| joints[k].parent);
            }
            k?;
        }
    }
    let mut end: Vec<usize> = (1..=joints.len()).collect();
    for j in (0..joints.len()).rev() {
        if let Some(p) = joints[j].parent {
            end[p] = end[p].max(end[j]);
        }
    }
    Some(end)
}

/// The first joint that does not hang from the one before it (`None`: a chain).
fn first_branch(joints: &[Joint]) -> Option<usize> {
    (0..joints.len()).find(|&i| joints[i].parent != i.checked_sub(1))
}

/// A rotation that takes `z` onto the unit vector `a`.
fn z_onto(a: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::rotation_between(&Vector3::z(), a)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
        .into_inner()
}

/// The joint kind as the kinematics kernels see it: revolute joints about the joint frame's own z
/// axis (every DH joint) take a cheaper rotation than arbitrary axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointMotion {
    RevoluteZ,
    Revolute,
    Prismatic,
}

/// The immutable model of an open chain. Build it with a loader ([`crate::load`]) or
/// [`Model::from_specs`]; every algorithm takes `&Model` and a [`crate::Data`] workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Its name (the file's, or the robot's in a URDF).
    pub name: String,
    /// The joints, parents before children.
    pub joints: Vec<Joint>,
    /// Gravitational acceleration in the world frame [m/s^2] (e.g. `[0, 0, -9.81]`).
    pub gravity: Vector3<f64>,
    /// Tool (gripper) frame relative to the last joint frame; identity if the file gives none.
    pub tool: Isometry3<f64>,
    /// Named frames: every joint's (named as the joint), the file's links and fixed joints
    /// (URDF), and the tool frame ([`Model::tool_frame`]).
    pub frames: Vec<Frame>,
    /// What loaded but deserves a look (bodies accepted that are no rigid bodies on their own),
    /// each naming file, field and value.
    pub warnings: Vec<String>,
    /// The file's mimic joints (URDF `<mimic>`). The algorithms take every joint as independent
    /// (Pinocchio's default); [`crate::coupled::Coupled`] makes them follow their sources.
    pub mimics: Vec<Mimic>,
    /// The file's `<mimic>` elements that cannot be coupled, each naming file, field and value
    /// (also among the warnings): their joints load as independent, and
    /// [`crate::coupled::Coupled::new`] refuses the model.
    pub unusable_mimics: Vec<String>,
    pub(crate) cache: Vec<JointCache>,
    pub(crate) axis_chain: Vec<AxisJoint>,
    /// [`Model::has_armature`], taken once.
    armature: bool,
    /// [`Model::is_chain`], taken once.
    chain: bool,
    /// For a deep tree numbered depth-first (every subtree the contiguous range `i..end[i]`, as
    /// URDF trees load), each subtree's end, for the mass matrix's block kernel; `None` for
    /// chains, shallow trees and trees numbered otherwise (see [`block_subtrees`]).
    pub(crate) subtree_end: Option<Vec<usize>>,
}

const ROTATION_TOL: f64 = 1e-9;
const INERTIA_TOL: f64 = 1e-9;

fn finite_vec(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn fmt_vec(v: &Vector3<f64>) -> String {
    format!("[{}, {}, {}]", v.x, v.y, v.z)
}

fn fmt_mat(m: &Matrix3<f64>) -> String {
    let row = |i: usize| format!("[{}, {}, {}]", m[(i, 0)], m[(i, 1)], m[(i, 2)]);
    format!("[{}, {}, {}]", row(0), row(1), row(2))
}

impl Model {
    /// Validate joint specifications and build the model. `source` names the file in errors.
    pub fn from_specs(
        source: &str,
        name: &str,
        specs: Vec<JointSpec>,
        gravity: Vector3<f64>,
        tool: Isometry3<f64>,
        validation: Validation,
    ) -> Result<Model> {
        if specs.is_empty() {
            return Err(Error::invalid(
                source,
                "joints",
                "[]",
                "the chain has no joints (n = 0)",
            ));
        }
        if !finite_vec(&gravity) {
            return Err(Error::invalid(
                source,
                "gravity",
                fmt_vec(&gravity),
                "not finite",
            ));
        }
        let mut joints = Vec::with_capacity(specs.len());
        let mut warnings = Vec::new();
        for (i, spec) in specs.into_iter().enumerate() {
            if let Some(p) = spec.parent
                && p >= i
            {
                return Err(Error::invalid(
                    source,
                    format!("{}.parent", spec.fields.joint),
                    p,
                    format!("a joint comes after its parent: joint {i}'s parent must be below {i}"),
                ));
            }
            joints.push(validate_joint(source, spec, validation, &mut warnings)?);
        }
        let mut model = Model::new(name, joints, gravity, tool);
        model.warnings = warnings;
        Ok(model)
    }

    /// Build from already validated joints (used by generators of random test chains).
    pub fn new(
        name: &str,
        joints: Vec<Joint>,
        gravity: Vector3<f64>,
        tool: Isometry3<f64>,
    ) -> Model {
        let cache = joints.iter().map(JointCache::new).collect();
        let axis_chain = AxisJoint::chain(&joints);
        let mut frames: Vec<Frame> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| Frame {
                name: j.name.clone(),
                kind: FrameKind::Joint,
                parent: Some(i),
                placement: Isometry3::identity(),
            })
            .collect();
        frames.push(Frame {
            name: "tool".into(),
            kind: FrameKind::Tool,
            parent: joints.len().checked_sub(1),
            placement: tool,
        });
        Model {
            name: name.to_owned(),
            armature: joints.iter().any(|j| j.drive.armature != 0.0),
            chain: first_branch(&joints).is_none(),
            subtree_end: block_subtrees(&joints),
            joints,
            gravity,
            tool,
            frames,
            warnings: Vec::new(),
            mimics: Vec::new(),
            unusable_mimics: Vec::new(),
            cache,
            axis_chain,
        }
    }

    /// The same model with per-joint values its file format lacks (URDF has no rotor inertia and
    /// no acceleration limit), e.g. from a set file. `values` has one entry per joint, in the
    /// order of `q`; `source` names where they came from in errors (`{source}: field
    /// `{key}\[i\]``).
    pub fn with_joint_values(self, source: &str, key: JointValue, values: &[f64]) -> Result<Model> {
        if values.len() != self.nv() {
            return Err(Error::invalid(
                source,
                key.name(),
                format!("{values:?}"),
                format!("one value per joint: the model has {}", self.nv()),
            ));
        }
        let mut joints = self.joints;
        for (i, (j, &x)) in joints.iter_mut().zip(values).enumerate() {
            let field = format!("{}[{i}]", key.name());
            match key {
                JointValue::Armature => {
                    check_drive(source, field, x)?;
                    j.drive.armature = x;
                }
                JointValue::Acceleration => {
                    check_limit(source, field, x)?;
                    j.limits.acceleration = Some(x);
                }
            }
        }
        let rebuilt = Model::new(&self.name, joints, self.gravity, self.tool);
        Ok(Model {
            frames: self.frames,
            warnings: self.warnings,
            mimics: self.mimics,
            unusable_mimics: self.unusable_mimics,
            ..rebuilt
        })
    }

    /// The same model with the frames of its file (URDF links and fixed joints) in place of the
    /// joints' own; the tool frame stays, last.
    /// The same model with these mimic joints ([`Model::mimics`]), checked: joint and source
    /// are joints of the model, a source mimics nothing, a joint mimics one source at most, the
    /// multiplier and offset are finite. `source` names the input in errors.
    pub fn with_mimics(mut self, source: &str, mimics: Vec<Mimic>) -> Result<Model> {
        let n = self.nv();
        for (k, m) in mimics.iter().enumerate() {
            let field = format!("mimics[{k}]");
            let reason = if m.joint >= n || m.source >= n {
                Some(format!("the model has joints 0..{n}"))
            } else if mimics.iter().any(|o| o.joint == m.source) {
                Some("its source is a mimic itself".into())
            } else if mimics[..k].iter().any(|o| o.joint == m.joint) {
                Some("the joint mimics another source already".into())
            } else if !(m.multiplier.is_finite() && m.offset.is_finite()) {
                Some("the multiplier and the offset must be finite".into())
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(Error::invalid(source, field, format!("{m:?}"), reason));
            }
        }
        self.mimics = mimics;
        Ok(self)
    }

    pub(crate) fn with_frames(mut self, mut frames: Vec<Frame>) -> Model {
        let tool = self.frames.swap_remove(self.tool_frame());
        frames.push(tool);
        self.frames = frames;
        self
    }

    /// The index of the tool frame ([`FrameKind::Tool`], at [`Model::tool`] on the last body):
    /// every model has one, named `tool` (a file's own frame of that name is found first by
    /// [`Model::frame`]).
    pub fn tool_frame(&self) -> usize {
        self.frames
            .iter()
            .rposition(|f| f.kind == FrameKind::Tool)
            .expect("Model::new adds the tool frame")
    }

    /// The index of the frame `name` in [`Model::frames`] (the first of that name).
    pub fn frame(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// The joint names in the order of `q` (the file's depth-first order, Pinocchio's).
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    /// Whether the joints form one chain (each hangs from the one before), the paper's case;
    /// otherwise a tree (the fast path takes chains by a faster kernel).
    pub fn is_chain(&self) -> bool {
        self.chain
    }

    /// Whether any joint has a rotor inertia ([`Drive::armature`]).
    pub fn has_armature(&self) -> bool {
        self.armature
    }

    /// Number of degrees of freedom `n`.
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The same model with another gravity vector.
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Model {
        self.gravity = gravity;
        self
    }
}

impl JointCache {
    fn new(j: &Joint) -> Self {
        let r0 = j.placement.rotation.to_rotation_matrix().into_inner();
        let k = j.axis.into_inner().cross_matrix();
        let revolute = j.kind == JointKind::Revolute;
        let (rot_b, rot_c) = if revolute {
            (r0 * k, r0 * k * k)
        } else {
            (Matrix3::zeros(), Matrix3::zeros())
        };
        JointCache {
            rot_a: r0,
            rot_b,
            rot_c,
            trans: j.placement.translation.vector,
            axis_parent: r0 * j.axis.into_inner(),
            axis: j.axis.into_inner(),
            motion: match j.kind {
                JointKind::Prismatic => JointMotion::Prismatic,
                JointKind::Revolute if j.axis.into_inner() == Vector3::z() => {
                    JointMotion::RevoluteZ
                }
                JointKind::Revolute => JointMotion::Revolute,
            },
            com: j.body.com,
            armature: j.drive.armature,
            parent: j.parent.unwrap_or(NO_PARENT),
        }
    }
}

fn validate_joint(
    source: &str,
    s: JointSpec,
    v: Validation,
    warnings: &mut Vec<String>,
) -> Result<Joint> {
    let f = &s.fields;
    if !finite_vec(&s.axis) {
        return Err(Error::invalid(
            source,
            &f.axis,
            fmt_vec(&s.axis),
            "not finite",
        ));
    }
    let norm = s.axis.norm();
    if norm < 1e-12 {
        return Err(Error::invalid(
            source,
            &f.axis,
            fmt_vec(&s.axis),
            "the joint axis is the zero vector",
        ));
    }
    let r = s.placement_rotation;
    if !r.iter().all(|x| x.is_finite()) || !finite_vec(&s.placement_translation) {
        return Err(Error::invalid(
            source,
            &f.placement,
            format!(
                "rotation {} translation {}",
                fmt_mat(&r),
                fmt_vec(&s.placement_translation)
            ),
            "not finite",
        ));
    }
    let orth = (r.transpose() * r - Matrix3::identity()).abs().max();
    if orth > ROTATION_TOL || r.determinant() < 0.0 {
        return Err(Error::invalid(
            source,
            format!("{}.rotation", f.placement),
            fmt_mat(&r),
            format!(
                "not a rotation matrix (|R^T R - 1| = {orth:.3e}, det = {:.6})",
                r.determinant()
            ),
        ));
    }
    let lim = s.limits;
    if lim.lower.is_nan() || lim.upper.is_nan() || lim.lower > lim.upper {
        return Err(Error::invalid(
            source,
            &f.limits,
            format!("[{}, {}]", lim.lower, lim.upper),
            "lower limit must not exceed upper limit",
        ));
    }
    for (what, val) in [
        ("velocity", lim.velocity),
        ("acceleration", lim.acceleration),
        ("effort", lim.effort),
    ] {
        if let Some(x) = val {
            check_limit(source, format!("{}.{what}", f.limits), x)?;
        }
    }
    for (what, val) in [
        ("armature", s.drive.armature),
        ("damping", s.drive.damping),
        ("friction", s.drive.friction),
    ] {
        check_drive(source, format!("{}.{what}", f.drive), val)?;
    }
    if let Some(w) = validate_body(source, f, &s.body, v)? {
        warnings.push(w);
    }
    let rotation = UnitQuaternion::from_matrix_eps(&r, 1e-15, 100, UnitQuaternion::identity());
    Ok(Joint {
        name: s.name,
        kind: s.kind,
        parent: s.parent,
        axis: Unit::new_normalize(s.axis),
        placement: Isometry3::from_parts(Translation3::from(s.placement_translation), rotation),
        limits: lim,
        body: s.body,
        drive: s.drive,
    })
}

/// A velocity, acceleration or effort limit: positive and finite.
fn check_limit(source: &str, field: String, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            source,
            field,
            x,
            "a limit must be a positive finite number",
        ))
    }
}

/// A drive's armature, damping or friction: finite and not negative.
fn check_drive(source: &str, field: String, x: f64) -> Result<()> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            source,
            field,
            x,
            "must be a finite number >= 0",
        ))
    }
}

/// `Ok(Some(warning))`: accepted, but no rigid body on its own.
fn validate_body(
    source: &str,
    f: &FieldPaths,
    b: &Inertia,
    v: Validation,
) -> Result<Option<String>> {
    if !b.mass.is_finite() || b.mass < 0.0 {
        return Err(Error::invalid(
            source,
            &f.mass,
            b.mass,
            "mass must be a finite number >= 0",
        ));
    }
    if !finite_vec(&b.com) {
        return Err(Error::invalid(
            source,
            &f.com,
            fmt_vec(&b.com),
            "not finite",
        ));
    }
    let i = b.inertia_com;
    if !i.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid(
            source,
            &f.inertia,
            fmt_mat(&i),
            "not finite",
        ));
    }
    let scale = i.abs().max().max(f64::MIN_POSITIVE);
    let asym = (i - i.transpose()).abs().max();
    if asym > INERTIA_TOL * scale {
        return Err(Error::invalid(
            source,
            &f.inertia,
            fmt_mat(&i),
            format!("not symmetric (|I - I^T| = {asym:.3e})"),
        ));
    }
    let eig = i.symmetric_eigenvalues();
    let e_max = eig.max();
    let tol = INERTIA_TOL * scale;
    if eig.min() < -tol {
        return Err(Error::invalid(
            source,
            &f.inertia,
            fmt_mat(&i),
            format!(
                "not positive semi-definite (smallest principal moment {:.6e})",
                eig.min()
            ),
        ));
    }
    if 2.0 * e_max > eig.sum() + tol {
        let what = format!(
            "principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle inequality (largest exceeds the sum of the others): no rigid body on its own",
            eig[0], eig[1], eig[2]
        );
        if v.strict {
            return Err(Error::invalid(
                source,
                &f.inertia,
                fmt_mat(&i),
                format!("{what} (refused under --strict)"),
            ));
        }
        let warning = Error::invalid(
            source,
            &f.inertia,
            fmt_mat(&i),
            format!("{what}; loaded as given"),
        );
        return Ok(Some(warning.to_string()));
    }
    Ok(None)
}
