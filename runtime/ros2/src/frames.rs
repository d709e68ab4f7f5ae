//! The arm's frames as ROS 2 names them: the links of `/robot_description`, each of which `/tf`
//! and `/tf_static` place, and for a model that did not come from a URDF file (a DH table, a
//! JSON frame list, the built-in paper arm) the URDF that describes it.
//!
//! Every link is placed relative to the root link (a flat tree: each transform is root -> link),
//! which is all a TF listener needs to find any link in any other, and is computed from the
//! model's forward kinematics, one frame per link whatever the file's joint tree looked like.

use std::fmt::Write as _;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use tellegen_dynamics::model::{Frame, FrameKind, JointKind};
use tellegen_dynamics::{Data, Model, frame_placement};

use crate::msg::{Header, Quaternion, TfMessage, Time, Transform, TransformStamped, Vector3 as V3};

/// A link: its name and the model's frame that is it ([`Model::frames`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Link {
    /// Its name (the TF frame id).
    pub name: String,
    /// The index of its frame in [`Model::frames`].
    pub frame: usize,
    /// Whether it moves with a joint (else it is rigidly on the base).
    pub moving: bool,
}

/// The links of a model and the root they are placed in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Links {
    /// The root link (the TF parent of every other link).
    pub root: String,
    /// Every link but the root.
    pub links: Vec<Link>,
    /// Per joint, the link that is its joint frame (in a URDF its child link; the root where
    /// none is: a joint frame that no link of the file coincides with), the frame of its
    /// reaction wrench.
    pub joint_frames: Vec<String>,
}

/// The root link of a generated description.
pub const GENERATED_ROOT: &str = "base";

/// The link of joint frame `joint` in a generated description: `<joint name>_link`.
pub fn generated_link(model: &Model, joint: usize) -> String {
    format!("{}_link", model.joints[joint].name)
}

impl Links {
    /// A URDF model's links as its file names them (the file's root link is the root); any
    /// other model's as [`urdf`] generates them: `base`, `<joint>_link` per joint, `tool`.
    pub fn of(model: &Model) -> Links {
        let is_root = |f: &Frame| f.parent.is_none() && f.placement == Isometry3::identity();
        let link = |frame: usize, name: String| Link {
            name,
            frame,
            moving: model.frames[frame].parent.is_some(),
        };
        let bodies =
            || (0..model.frames.len()).filter(|&k| model.frames[k].kind == FrameKind::Body);
        match bodies().find(|&k| is_root(&model.frames[k])) {
            Some(root) => {
                let root = model.frames[root].name.clone();
                let joint_frames = (0..model.nv())
                    .map(|i| {
                        bodies()
                            .map(|k| &model.frames[k])
                            .find(|f| f.parent == Some(i) && f.placement == Isometry3::identity())
                            .map_or_else(|| root.clone(), |f| f.name.clone())
                    })
                    .collect();
                Links {
                    links: bodies()
                        .filter(|&k| model.frames[k].name != root)
                        .map(|k| link(k, model.frames[k].name.clone()))
                        .collect(),
                    root,
                    joint_frames,
                }
            }
            None => {
                let mut links: Vec<Link> = (0..model.frames.len())
                    .filter(|&k| model.frames[k].kind == FrameKind::Joint)
                    .filter_map(|k| {
                        let joint = model.frames[k].parent?;
                        Some(link(k, generated_link(model, joint)))
                    })
                    .collect();
                let tool = model.tool_frame();
                links.push(link(tool, model.frames[tool].name.clone()));
                Links {
                    root: GENERATED_ROOT.to_owned(),
                    links,
                    joint_frames: (0..model.nv()).map(|i| generated_link(model, i)).collect(),
                }
            }
        }
    }

    /// The transforms of the links fixed to the base (`/tf_static`).
    pub fn fixed(&self, model: &Model, stamp: Time) -> TfMessage {
        TfMessage {
            transforms: self
                .links
                .iter()
                .filter(|l| !l.moving)
                .map(|l| self.stamped(l, stamp, &model.frames[l.frame].placement))
                .collect(),
        }
    }

    /// Write the transforms of the links that move (`/tf`) for `data` after forward
    /// kinematics into `tf` (its strings and vectors reused: an update does not allocate once
    /// `tf` has its size).
    pub fn moving_into(&self, model: &Model, data: &Data, stamp: Time, tf: &mut TfMessage) {
        let moving = self.links.iter().filter(|l| l.moving);
        tf.transforms.truncate(moving.clone().count());
        for (k, link) in moving.enumerate() {
            let pose = frame_placement(model, data, link.frame)
                .expect("the links are frames of the model");
            match tf.transforms.get_mut(k) {
                Some(t) => {
                    t.header.stamp = stamp;
                    t.transform = transform(&pose);
                }
                None => tf.transforms.push(self.stamped(link, stamp, &pose)),
            }
        }
    }

    fn stamped(&self, link: &Link, stamp: Time, pose: &Isometry3<f64>) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp,
                frame_id: self.root.clone(),
            },
            child_frame_id: link.name.clone(),
            transform: transform(pose),
        }
    }
}

fn transform(pose: &Isometry3<f64>) -> Transform {
    let (t, q) = (pose.translation.vector, pose.rotation);
    Transform {
        translation: V3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// A URDF for `model`, whose links are [`Links::of`]'s generated ones: per joint its kind,
/// placement (`origin`), axis, limits and the body's inertia about its centre of mass; a
/// `tool` link on a fixed joint; and for RViz a thin cylinder along each link to the next
/// joint and a sphere at each joint, so that the arm can be seen.
pub fn urdf(model: &Model) -> String {
    let name = |i: Option<usize>| match i {
        Some(i) => generated_link(model, i),
        None => GENERATED_ROOT.to_owned(),
    };
    let mut out = String::new();
    let _ = writeln!(out, r#"<?xml version="1.0"?>"#);
    let _ = writeln!(
        out,
        r#"<!-- generated by tellegen from the model `{}` -->"#,
        xml(&model.name)
    );
    let _ = writeln!(out, r#"<robot name="{}">"#, xml(&model.name));
    let _ = writeln!(out, r#"  <link name="{GENERATED_ROOT}"/>"#);
    for (i, joint) in model.joints.iter().enumerate() {
        let b = &joint.body;
        let c = b.inertia_com;
        let _ = writeln!(out, r#"  <link name="{}">"#, xml(&name(Some(i))));
        let _ = writeln!(
            out,
            r#"    <inertial><origin xyz="{}" rpy="0 0 0"/><mass value="{}"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial>"#,
            xyz(&b.com),
            b.mass,
            c[(0, 0)],
            c[(0, 1)],
            c[(0, 2)],
            c[(1, 1)],
            c[(1, 2)],
            c[(2, 2)]
        );
        let _ = writeln!(
            out,
            r#"    <visual><geometry><sphere radius="0.012"/></geometry></visual>"#
        );
        // a segment to each joint that hangs from this one, and to the tool on the last body
        let mut ends: Vec<Vector3<f64>> = model
            .joints
            .iter()
            .filter(|j| j.parent == Some(i))
            .map(|j| j.placement.translation.vector)
            .collect();
        let tool = &model.frames[model.tool_frame()];
        if tool.parent == Some(i) {
            ends.push(tool.placement.translation.vector);
        }
        for end in ends.iter().filter(|e| e.norm() > 1e-6) {
            let _ = writeln!(out, "    {}", segment(end));
        }
        let _ = writeln!(out, "  </link>");
        let kind = match joint.kind {
            JointKind::Prismatic => "prismatic",
            JointKind::Revolute if joint.limits.lower.is_finite() => "revolute",
            JointKind::Revolute => "continuous",
        };
        let _ = writeln!(
            out,
            r#"  <joint name="{}" type="{kind}">"#,
            xml(&joint.name)
        );
        let _ = writeln!(out, r#"    <parent link="{}"/>"#, xml(&name(joint.parent)));
        let _ = writeln!(out, r#"    <child link="{}"/>"#, xml(&name(Some(i))));
        let _ = writeln!(out, "    {}", origin(&joint.placement));
        let _ = writeln!(
            out,
            r#"    <axis xyz="{}"/>"#,
            xyz(&joint.axis.into_inner())
        );
        let l = &joint.limits;
        let (lower, upper) = match l.lower.is_finite() {
            true => (l.lower, l.upper),
            false => (0.0, 0.0),
        };
        // URDF's limit needs effort and velocity: 0 where the model gives none
        let _ = writeln!(
            out,
            r#"    <limit lower="{lower}" upper="{upper}" effort="{}" velocity="{}"/>"#,
            l.effort.unwrap_or(0.0),
            l.velocity.unwrap_or(0.0)
        );
        let _ = writeln!(out, "  </joint>");
    }
    let tool = &model.frames[model.tool_frame()];
    let _ = writeln!(out, r#"  <link name="{}"/>"#, xml(&tool.name));
    let _ = writeln!(
        out,
        r#"  <joint name="{}_joint" type="fixed">"#,
        xml(&tool.name)
    );
    let _ = writeln!(out, r#"    <parent link="{}"/>"#, xml(&name(tool.parent)));
    let _ = writeln!(out, r#"    <child link="{}"/>"#, xml(&tool.name));
    let _ = writeln!(out, "    {}", origin(&tool.placement));
    let _ = writeln!(out, "  </joint>");
    let _ = writeln!(out, "</robot>");
    out
}

/// A cylinder from the link's origin to `end`.
fn segment(end: &Vector3<f64>) -> String {
    let along = UnitQuaternion::rotation_between(&Vector3::z(), end).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let pose = Isometry3::from_parts((end / 2.0).into(), along);
    format!(
        r#"<visual>{}<geometry><cylinder radius="0.006" length="{}"/></geometry></visual>"#,
        origin(&pose),
        end.norm()
    )
}

fn origin(pose: &Isometry3<f64>) -> String {
    let (roll, pitch, yaw) = pose.rotation.euler_angles();
    format!(
        r#"<origin xyz="{}" rpy="{roll} {pitch} {yaw}"/>"#,
        xyz(&pose.translation.vector)
    )
}

fn xyz(v: &Vector3<f64>) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// `s` with XML's special characters escaped (names come from model files).
fn xml(s: &str) -> std::borrow::Cow<'_, str> {
    quick_xml::escape::escape(s)
}
