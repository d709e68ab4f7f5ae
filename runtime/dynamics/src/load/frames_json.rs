//! The explicit joint-frame JSON (the `joints` list of the `dynamics-oracle-vectors/1` schema,
//! `../shared/reference/README.md`). Top-level keys other than `joints`, `gravity`, `robot`/`name`
//! and `tool` are ignored, so a reference-vector file is itself a model file; the joint objects
//! are strict.

use nalgebra::Vector3;
use serde::Deserialize;

use super::{deserialize_json, isometry, mat3};
use crate::error::{Error, Result};
use crate::model::{Drive, FieldPaths, Inertia, JointKind, JointSpec, Limits, Model, Validation};

#[derive(Deserialize)]
struct File {
    #[serde(alias = "name")]
    robot: Option<String>,
    gravity: Option<[f64; 3]>,
    tool: Option<Placement>,
    joints: Vec<JsonJoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonJoint {
    index: Option<usize>,
    name: String,
    #[serde(rename = "type")]
    kind: JointKind,
    axis: [f64; 3],
    parent: i64,
    placement: Placement,
    limits: JsonLimits,
    body: JsonBody,
    /// Rotor inertia through the gear [kg m^2] (an extension of the schema; default 0).
    #[serde(default)]
    armature: f64,
    #[serde(default)]
    damping: f64,
    #[serde(default)]
    friction: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Placement {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonLimits {
    lower: f64,
    upper: f64,
    velocity: Option<f64>,
    acceleration: Option<f64>,
    effort: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonBody {
    mass: f64,
    com: [f64; 3],
    inertia_com: [[f64; 3]; 3],
}

/// Parse the joint-frame JSON. Gravity defaults to `[0, 0, -9.81]` when absent.
pub fn from_str(text: &str, source: &str, validation: Validation) -> Result<Model> {
    let file: File = deserialize_json(text, source)?;
    let mut specs = Vec::with_capacity(file.joints.len());
    for (i, j) in file.joints.into_iter().enumerate() {
        let prefix = format!("joints[{i}]");
        if let Some(index) = j.index
            && index != i
        {
            return Err(Error::invalid(
                source,
                format!("{prefix}.index"),
                index,
                format!("joints must be listed in order; expected {i}"),
            ));
        }
        // -1: the base; otherwise an earlier joint (checked with the other joints)
        let parent = match j.parent {
            -1 => None,
            p if p >= 0 => Some(p as usize),
            p => {
                return Err(Error::invalid(
                    source,
                    format!("{prefix}.parent"),
                    p,
                    "the parent is -1 (the base) or the index of an earlier joint",
                ));
            }
        };
        let mut fields = FieldPaths::under(&prefix, Some("body"));
        fields.inertia = format!("{prefix}.body.inertia_com");
        specs.push(JointSpec {
            name: j.name,
            kind: j.kind,
            parent,
            axis: Vector3::from(j.axis),
            placement_rotation: mat3(j.placement.rotation),
            placement_translation: Vector3::from(j.placement.translation),
            limits: Limits {
                lower: j.limits.lower,
                upper: j.limits.upper,
                velocity: j.limits.velocity,
                acceleration: j.limits.acceleration,
                effort: j.limits.effort,
            },
            body: Inertia {
                mass: j.body.mass,
                com: Vector3::from(j.body.com),
                inertia_com: mat3(j.body.inertia_com),
            },
            drive: Drive {
                armature: j.armature,
                damping: j.damping,
                friction: j.friction,
            },
            fields,
        });
    }
    let tool = match file.tool {
        Some(t) => {
            let r = mat3(t.rotation);
            if (r.transpose() * r - nalgebra::Matrix3::identity())
                .abs()
                .max()
                > 1e-9
                || r.determinant() < 0.0
            {
                return Err(Error::invalid(
                    source,
                    "tool.rotation",
                    format!("{r:?}"),
                    "not a rotation matrix",
                ));
            }
            isometry(&r, Vector3::from(t.translation))
        }
        None => nalgebra::Isometry3::identity(),
    };
    let gravity = Vector3::from(file.gravity.unwrap_or([0.0, 0.0, -9.81]));
    let name = file.robot.unwrap_or_else(|| "robot".into());
    Model::from_specs(source, &name, specs, gravity, tool, validation)
}
