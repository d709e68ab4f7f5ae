#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

mod algo;
pub mod coupled;
pub mod data;
pub mod error;
pub mod graph;
pub mod load;
pub mod model;
pub mod paper;
pub mod paper3r;
#[cfg(feature = "sample")]
pub mod sample;
pub mod spatial;

pub use algo::{
    LANES, PowerBalance, Reference, Twist, bias, center_of_mass, center_of_mass_jacobian,
    forward_dynamics, forward_kinematics, frame_jacobian, frame_placement, frame_velocity,
    gravity_torque, inverse_dynamics, inverse_dynamics_batch, inverse_mass_matrix, joint_reactions,
    kinetic_energy, mass_matrix, potential_energy, power_balance, tool_pose,
};
pub use data::{Data, ExternalWrench, Wrench};
pub use error::{Error, Result};
pub use graph::EnergyGraph;
pub use load::load_model;
pub use model::{
    Drive, Frame, FrameKind, Inertia, Joint, JointKind, JointValue, Limits, Mimic, Model,
    Validation,
};
