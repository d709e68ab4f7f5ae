//! URDF serial chains (parsed with `urdf-rs`).
//!
//! The chain runs from the root link (the one link that is no joint's child) along the child
//! joints; every link may have at most one child joint. `revolute`, `continuous` (revolute without
//! limits) and `prismatic` joints become model joints; `fixed` joints are merged: a fixed child
//! link's inertia is added to the body it hangs from (links fixed to the root are part of the
//! base), and the fixed transform is folded into the next joint's placement, or into the tool
//! frame after the last moving joint. Joint frame i of the model is the URDF child-link frame of
//! moving joint i. `floating`, `planar` and `spherical` joints are refused.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Vector3};
use urdf_rs::JointType;

use super::{isometry, rpy};
use crate::error::{Error, Result};
use crate::model::{FieldPaths, Inertia, JointKind, JointSpec, Limits, Model, Validation};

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
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let is_child: std::collections::HashSet<&str> =
        robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !is_child.contains(n))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        _ => {
            return Err(Error::invalid(
                source,
                "<robot>",
                format!("roots {roots:?}"),
                "a serial chain needs exactly one root link",
            ));
        }
    };
    let mut specs: Vec<JointSpec> = Vec::new();
    // transform from the current body's frame to the current link's frame (fixed joints)
    let mut fixed = Isometry3::identity();
    let mut link = root;
    let mut visited = 0usize;
    loop {
        visited += 1;
        if visited > robot.links.len() {
            return Err(Error::invalid(
                source,
                "<robot>",
                robot.name.clone(),
                "the joint graph has a cycle",
            ));
        }
        let next = match children.get(link).map(Vec::as_slice) {
            None | Some([]) => break,
            Some([j]) => *j,
            Some(many) => {
                let names: Vec<&str> = many.iter().map(|j| j.name.as_str()).collect();
                return Err(Error::invalid(
                    source,
                    format!("link '{link}'"),
                    format!("child joints {names:?}"),
                    "not a serial chain (a link has more than one child joint)",
                ));
            }
        };
        let origin = fixed * pose(&next.origin);
        let child = links[next.child.link.as_str()];
        let kind = match next.joint_type {
            JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
            JointType::Prismatic => Some(JointKind::Prismatic),
            JointType::Fixed => None,
            ref other => {
                return Err(Error::invalid(
                    source,
                    format!("joint '{}' type", next.name),
                    format!("{other:?}").to_lowercase(),
                    "unsupported joint type (revolute, continuous, prismatic, fixed)",
                ));
            }
        };
        match kind {
            Some(kind) => {
                let limits = if next.joint_type == JointType::Continuous {
                    Limits::NONE
                } else {
                    let l = &next.limit;
                    let positive = |x: f64| (x.is_finite() && x > 0.0).then_some(x);
                    Limits {
                        lower: l.lower,
                        upper: l.upper,
                        velocity: positive(l.velocity),
                        acceleration: positive(l.acceleration),
                        effort: positive(l.effort),
                    }
                };
                let lname = &child.name;
                specs.push(JointSpec {
                    name: next.name.clone(),
                    kind,
                    axis: Vector3::from(next.axis.xyz.0),
                    placement_rotation: origin.rotation.to_rotation_matrix().into_inner(),
                    placement_translation: origin.translation.vector,
                    limits,
                    body: link_inertia(child),
                    fields: FieldPaths {
                        joint: format!("joint '{}'", next.name),
                        kind: format!("joint '{}' type", next.name),
                        axis: format!("joint '{}' <axis xyz>", next.name),
                        placement: format!("joint '{}' <origin>", next.name),
                        limits: format!("joint '{}' <limit>", next.name),
                        mass: format!("link '{lname}' <inertial><mass>"),
                        com: format!("link '{lname}' <inertial><origin>"),
                        inertia: format!("link '{lname}' <inertial><inertia>"),
                    },
                });
                fixed = Isometry3::identity();
            }
            None => {
                if let Some(body) = specs.last_mut() {
                    body.body = body.body.merged(&link_inertia(child).transformed(&origin));
                }
                fixed = origin;
            }
        }
        link = child.name.as_str();
    }
    if specs.is_empty() {
        return Err(Error::invalid(
            source,
            "<robot>",
            robot.name.clone(),
            "the chain has no moving joints (n = 0)",
        ));
    }
    Model::from_specs(
        source,
        &robot.name,
        specs,
        Vector3::new(0.0, 0.0, -9.81),
        fixed,
        validation,
    )
}
