//! URDF (parsed with `urdf-rs`): a tree of moving joints with frames beside it.
//!
//! The links and joints form a tree rooted at the one link that is no joint's child. Its moving
//! joints (`revolute`, `continuous` = revolute without limits, `prismatic`) are the model's
//! joints, numbered depth-first with each link's child joints in the order of their names (as
//! urdfdom keeps them and Pinocchio numbers them, so that `q` means the same to both); each
//! hangs from the body of the nearest moving joint above it ([`crate::Joint::parent`]; a chain
//! when that is always the one before). Joint frame i is the URDF child-link frame of moving
//! joint i. Everything fixed is merged, wherever it hangs (beside the chain, at the base, at the
//! tool): a link rigidly attached to body i adds its inertia to body i (links fixed to the root
//! are the base and move nothing), and every link and every joint gives a named [`Frame`] on the
//! body that carries it, as Pinocchio's parser makes them (`BODY`, `FIXED_JOINT`, `JOINT`). The
//! tool frame ([`Model::tool`]) is the one leaf link fixed to the last body, if there is exactly
//! one; otherwise the last joint frame (name a frame instead).
//!
//! Bodies as files have them: a link without `<inertial>` is massless. `<dynamics damping
//! friction>` is read into [`Drive`]; URDF has no element for a rotor's inertia (the DH and JSON
//! formats have `armature`, a set file `[joints] armature`). A `<mimic>` joint loads as an
//! independent joint (Pinocchio's default) and is recorded in [`Model::mimics`], so that
//! [`crate::coupled::Coupled`] can make it follow its source on request; its source must be a
//! moving joint that mimics nothing itself. One that cannot be coupled (a source that does not
//! exist, as in example-robot-data's `alex_psyonic_hands.urdf`) still loads, independent, with a
//! warning, and the coupling refuses the model ([`Model::unusable_mimics`]). `floating`, `planar` and `spherical` joints are
//! refused.

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Matrix3, Vector3};
use urdf_rs::JointType;

use super::{isometry, rpy};
use crate::error::{Error, Result};
use crate::model::{
    Drive, FieldPaths, Frame, FrameKind, Inertia, JointKind, JointSpec, Limits, Mimic, Model,
    Validation,
};

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    isometry(&rpy(p.rpy.0), Vector3::from(p.xyz.0))
}

fn link_inertia(l: &urdf_rs::Link) -> Inertia {
    let i = &l.inertial.inertia;
    let local = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    Inertia {
        mass: l.inertial.mass.value,
        com: Vector3::zeros(),
        inertia_com: local,
    }
    .transformed(&pose(&l.inertial.origin))
}

fn fields(joint: &str, link: &str) -> FieldPaths {
    FieldPaths {
        joint: format!("joint '{joint}'"),
        kind: format!("joint '{joint}' type"),
        axis: format!("joint '{joint}' <axis xyz>"),
        placement: format!("joint '{joint}' <origin>"),
        limits: format!("joint '{joint}' <limit>"),
        mass: format!("link '{link}' <inertial><mass>"),
        com: format!("link '{link}' <inertial><origin>"),
        inertia: format!("link '{link}' <inertial><inertia>"),
        drive: format!("joint '{joint}' <dynamics>"),
    }
}

/// Where the depth-first walk stands: a link, the joint it was reached through, the body
/// carrying that joint's parent link (`None`: the base) and the link frame's pose in that body's
/// joint frame (or the world).
struct Visit<'a> {
    link: &'a str,
    via: Option<&'a urdf_rs::Joint>,
    body: Option<usize>,
    pose: Isometry3<f64>,
}

/// Parse a URDF document. Gravity is `[0, 0, -9.81]` (URDF has no gravity element).
pub fn from_str(text: &str, source: &str, validation: Validation) -> Result<Model> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Parse {
        source_name: source.to_owned(),
        format: "URDF",
        message: e.to_string(),
    })?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    // the joint each link hangs from
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        for (role, name) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(name.as_str()) {
                return Err(Error::invalid(
                    source,
                    format!("joint '{}' <{role} link>", j.name),
                    name,
                    "no such link",
                ));
            }
        }
        if let Some(other) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(Error::invalid(
                source,
                format!("link '{}'", j.child.link),
                format!("child of joints '{}' and '{}'", other.name, j.name),
                "a link can hang from one joint only (the joints form a closed loop)",
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    // urdfdom keeps a link's child joints in the order of their names, and Pinocchio numbers the
    // joints depth-first in that order: so do we, so that `q` means the same to both
    for list in children.values_mut() {
        list.sort_by(|a, b| a.name.cmp(&b.name));
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_joint.contains_key(n))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        _ => {
            return Err(Error::invalid(
                source,
                "<robot>",
                format!("roots {roots:?}"),
                "a robot needs exactly one root link (one link that is no joint's child)",
            ));
        }
    };
    let mut specs: Vec<JointSpec> = Vec::new();
    // the URDF joint of each spec, for the mimics
    let mut moving: Vec<&urdf_rs::Joint> = Vec::new();
    let mut frames: Vec<Frame> = Vec::new();
    let mut stack = vec![Visit {
        link: root,
        via: None,
        body: None,
        pose: Isometry3::identity(),
    }];
    let mut seen: HashSet<&str> = HashSet::new();
    while let Some(Visit {
        link,
        via,
        mut body,
        pose: mut at,
    }) = stack.pop()
    {
        if !seen.insert(link) {
            return Err(Error::invalid(
                source,
                format!("link '{link}'"),
                link,
                "the joint graph has a cycle",
            ));
        }
        let l = links[link];
        match via.map(|j| (j, moving_kind(source, j))) {
            Some((j, Some(kind))) => {
                specs.push(moving_spec(j, kind?, body, l, &at));
                moving.push(j);
                let index = specs.len() - 1;
                frames.push(Frame {
                    name: j.name.clone(),
                    kind: FrameKind::Joint,
                    parent: Some(index),
                    placement: Isometry3::identity(),
                });
                (body, at) = (Some(index), Isometry3::identity());
            }
            fixed => {
                if let Some((j, _)) = fixed {
                    frames.push(Frame {
                        name: j.name.clone(),
                        kind: FrameKind::FixedJoint,
                        parent: body,
                        placement: at,
                    });
                }
                // fixed to a body: part of it; fixed to the root: part of the base
                if let Some(b) = body {
                    specs[b].body = specs[b].body.merged(&link_inertia(l).transformed(&at));
                }
            }
        }
        frames.push(Frame {
            name: link.to_owned(),
            kind: FrameKind::Body,
            parent: body,
            placement: at,
        });
        // pushed in reverse, popped in name order: depth-first, as Pinocchio numbers
        for j in children.get(link).into_iter().flatten().rev() {
            stack.push(Visit {
                link: &j.child.link,
                via: Some(j),
                body,
                pose: at * pose(&j.origin),
            });
        }
    }
    if specs.is_empty() {
        return Err(Error::invalid(
            source,
            "<robot>",
            robot.name.clone(),
            "the robot has no moving joints (n = 0)",
        ));
    }
    let (mimics, unusable) = mimics(source, &moving);
    let last = specs.len() - 1;
    let tool = tool_frame(&frames, &children, last);
    let model = Model::from_specs(
        source,
        &robot.name,
        specs,
        Vector3::new(0.0, 0.0, -9.81),
        tool,
        validation,
    )?;
    let mut model = model.with_frames(frames).with_mimics(source, mimics)?;
    model.warnings.extend(unusable.iter().cloned());
    model.unusable_mimics = unusable;
    Ok(model)
}

/// The `<mimic>` elements of the moving joints, by joint index, and those that cannot be
/// coupled (each an error naming file, field and value: the joint stays independent).
fn mimics(source: &str, moving: &[&urdf_rs::Joint]) -> (Vec<Mimic>, Vec<String>) {
    let index: HashMap<&str, usize> = moving
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();
    let (mut out, mut unusable) = (Vec::new(), Vec::new());
    for (i, j) in moving.iter().enumerate() {
        let Some(m) = &j.mimic else { continue };
        let (multiplier, offset) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
        let refuse = |field: String, value: &dyn std::fmt::Display, reason: &str| {
            Error::invalid(source, field, value, reason).to_string()
        };
        let from = index.get(m.joint.as_str()).copied();
        let problem = match from {
            None => Some(refuse(
                format!("joint '{}' <mimic joint>", j.name),
                &m.joint,
                "no moving joint of that name (a mimic follows a revolute, continuous or prismatic joint)",
            )),
            Some(f) if f == i || moving[f].mimic.is_some() => Some(refuse(
                format!("joint '{}' <mimic joint>", j.name),
                &m.joint,
                "a mimic must follow a joint that mimics nothing itself",
            )),
            _ => [("multiplier", multiplier), ("offset", offset)]
                .into_iter()
                .find(|(_, x)| !x.is_finite())
                .map(|(what, x)| {
                    refuse(
                        format!("joint '{}' <mimic {what}>", j.name),
                        &x,
                        "not a finite number",
                    )
                }),
        };
        match (problem, from) {
            (Some(p), _) => unusable.push(format!(
                "{p}; the joint loads as independent and the mimics cannot be coupled"
            )),
            (None, Some(source)) => out.push(Mimic {
                joint: i,
                source,
                multiplier,
                offset,
            }),
            (None, None) => unreachable!("a mimic without a source is a problem above"),
        }
    }
    (out, unusable)
}

/// `Some(kind)` for a moving joint, `None` for a fixed one; other types are refused.
fn moving_kind(source: &str, j: &urdf_rs::Joint) -> Option<Result<JointKind>> {
    match j.joint_type {
        JointType::Revolute | JointType::Continuous => Some(Ok(JointKind::Revolute)),
        JointType::Prismatic => Some(Ok(JointKind::Prismatic)),
        JointType::Fixed => None,
        ref other => Some(Err(Error::invalid(
            source,
            format!("joint '{}' type", j.name),
            format!("{other:?}").to_lowercase(),
            "unsupported joint type (revolute, continuous, prismatic, fixed)",
        ))),
    }
}

/// Moving joint `j` with its child link `child`, placed at `placement` in its parent body
/// `parent` (`None`: the base).
fn moving_spec(
    j: &urdf_rs::Joint,
    kind: JointKind,
    parent: Option<usize>,
    child: &urdf_rs::Link,
    placement: &Isometry3<f64>,
) -> JointSpec {
    let limits = if j.joint_type == JointType::Continuous {
        Limits::NONE
    } else {
        let l = &j.limit;
        let positive = |x: f64| (x.is_finite() && x > 0.0).then_some(x);
        Limits {
            lower: l.lower,
            upper: l.upper,
            velocity: positive(l.velocity),
            acceleration: positive(l.acceleration),
            effort: positive(l.effort),
        }
    };
    JointSpec {
        name: j.name.clone(),
        kind,
        parent,
        axis: Vector3::from(j.axis.xyz.0),
        placement_rotation: placement.rotation.to_rotation_matrix().into_inner(),
        placement_translation: placement.translation.vector,
        limits,
        body: link_inertia(child),
        drive: j.dynamics.as_ref().map_or(Drive::NONE, |d| Drive {
            armature: 0.0,
            damping: d.damping,
            friction: d.friction,
        }),
        fields: fields(&j.name, &child.name),
    }
}

/// The one leaf link fixed to the last body, if there is exactly one; else the joint frame.
fn tool_frame(
    frames: &[Frame],
    children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
    last: usize,
) -> Isometry3<f64> {
    let leaves: Vec<&Frame> = frames
        .iter()
        .filter(|f| {
            f.kind == FrameKind::Body
                && f.parent == Some(last)
                && children.get(f.name.as_str()).is_none_or(Vec::is_empty)
        })
        .collect();
    match leaves.as_slice() {
        [leaf] => leaf.placement,
        _ => Isometry3::identity(),
    }
}
