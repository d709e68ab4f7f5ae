//! # tellegen-dynamics
//!
//! Dynamics of open kinematic chains by the energy-graph method of Boiadjiev, Krastev, Chavdarov
//! and Miteva, "A Novel, Oriented to Graphs Model of Robot Arm Dynamics", Robotics 2021, 10, 128:
//! two graphs G_p (forces / positions) and G_r (torques / angular velocities) of one topology, whose
//! cut-set and circuit equations, terminal (Newton-Euler) and connection equations and the
//! orthogonality principle give `A(q) q'' = B(q, q', T)` and the joint reactions.
//!
//! * [`Model`] (immutable, [`load_model`] from DH TOML, URDF or joint-frame JSON) and [`Data`]
//!   (preallocated workspace);
//! * [`graph`]: the energy graph, its incidence table and the matrices `U_b, P, E, U_c, P*`;
//! * [`paper`]: the reference path, one function per equation of section 2;
//! * the fast path (module `algo`, re-exported here): [`inverse_dynamics`], [`mass_matrix`],
//!   [`bias`], [`forward_dynamics`], [`joint_reactions`], [`power_balance`],
//!   [`inverse_mass_matrix`], and on named frames [`frame_placement`], [`frame_velocity`],
//!   [`frame_jacobian`], [`center_of_mass`], [`center_of_mass_jacobian`];
//! * [`coupled`]: the same in the independent coordinates of a model whose mimic joints follow
//!   their sources (on request; by default every joint is independent).
//!
//! Units are SI. Frames are documented on [`model`] and [`Data`].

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
    PowerBalance, Reference, Twist, bias, center_of_mass, center_of_mass_jacobian,
    forward_dynamics, forward_kinematics, frame_jacobian, frame_placement, frame_velocity,
    gravity_torque, inverse_dynamics, inverse_mass_matrix, joint_reactions, kinetic_energy,
    mass_matrix, potential_energy, power_balance, tool_pose,
};
pub use data::{Data, ExternalWrench, Wrench};
pub use error::{Error, Result};
pub use graph::EnergyGraph;
pub use load::load_model;
pub use model::{
    Drive, Frame, FrameKind, Inertia, Joint, JointKind, JointValue, Limits, Mimic, Model,
    Validation,
};
