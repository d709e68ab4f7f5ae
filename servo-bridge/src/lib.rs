#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod actuators;
pub mod bringup;
pub mod bus;
pub mod calibrate;
pub mod envelope;
pub mod firmware;
pub mod identify;
pub mod model_check;
pub mod moves;
mod process;
mod settings;

pub use bus::{Bus, BusArm, OpenBus, OpenClient, TakenOver, open_bus, open_client, take_over};
pub use process::{BridgeConfig, BridgeStats, run};
pub use settings::{BridgeSettings, Mode, MotorTable, ServoTable, StaleHold};

/// Errors of the bridge.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    #[error(transparent)]
    Drive(#[from] tellegen_drive::Error),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error(transparent)]
    Bus(#[from] tellegen_port::BusError),
    #[error(transparent)]
    SimBus(#[from] tellegen_sim_bus::Error),
    #[error(transparent)]
    Encode(#[from] tellegen_herkulex::EncodeError),
    /// A bring-up pose with the wrong number of values.
    #[error("pose {pose:?}: {} values for the model's {joints} joints", pose.len())]
    PoseLength { pose: Vec<f64>, joints: usize },
    /// A bring-up pose outside a joint's limits.
    #[error("pose {pose:?}: joint {joint} at {value} is outside its limits {lower}..={upper}")]
    PoseOutside {
        pose: Vec<f64>,
        joint: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    /// Position actuation asked of the ideal bus.
    #[error("invalid configuration: position actuation needs servos (a sim:// or serial:// bus)")]
    NeedsServos,
    /// A joint in position mode with no setpoint to go to.
    #[error("invalid configuration: servo {id}: joint {joint} in position mode without a setpoint")]
    NoSetpoint { id: u8, joint: usize },
    /// `servos check-model`: poses where gravity loads no joint beyond the tolerance's floor.
    #[error(
        "invalid configuration: the model's gravity torques at these poses are at most \
         {loaded:.3}, within the tolerance's floor {floor}: nothing to compare (are the joint axes \
         along gravity?)"
    )]
    UnloadedPoses { loaded: f64, floor: f64 },
    /// `servos identify`: a joint the model does not have.
    #[error("invalid configuration: joint {joint}: the model has {joints} joints")]
    NoSuchJoint { joint: usize, joints: usize },
    /// `servos identify`: a joint gravity does not load at the pose.
    #[error(
        "invalid configuration: joint {joint}: gravity loads it with {gravity:.3} at the pose: \
         the stall torque cannot be told from the inertia there (choose a pose that loads it)"
    )]
    UnloadedJoint { joint: usize, gravity: f64 },
    /// `servos calibrate`: a joint whose limits leave no step from 0 in its positive sense.
    #[error(
        "invalid configuration: joint {joint}: its limits {lower}..={upper} leave no room to \
         check it from 0 in its positive sense"
    )]
    NoRoomToCalibrate {
        joint: usize,
        lower: f64,
        upper: f64,
    },
    /// A bring-up move ended on a servo's fault.
    #[error("{what} stopped: {fault}")]
    Stopped {
        what: &'static str,
        fault: actuators::Fault,
    },
    /// A servo at start-up that is no DRS-0101 or DRS-0201.
    #[error("servo {id}: model number {model:#04x} is not a DRS-0101/0201")]
    ServoModel { id: u8, model: u16 },
    /// A servo whose ACK policy is not the one the bridge's client expects.
    #[error("servo {id}: ACK policy {policy}, the bridge is configured for {configured}")]
    AckPolicy { id: u8, policy: u16, configured: u8 },
    /// A servo with a standing status error at start-up, not to be cleared.
    #[error("servo {id}: status error {error} at start-up (set bridge.clear_errors to clear it)")]
    StandingError {
        id: u8,
        error: tellegen_herkulex::StatusError,
    },
    /// The envelope a servo cannot keep for its joint ([`firmware::ServoEnvelope::new`]).
    #[error("servo {id}: joint {joint} {reason}")]
    ServoEnvelope {
        id: u8,
        joint: usize,
        reason: String,
    },
    /// A register that does not read back what the bridge wrote.
    #[error("servo {id}: {register} reads {read} after the bridge wrote {wrote} {tries} times")]
    ReadBack {
        id: u8,
        register: &'static str,
        read: u16,
        wrote: u16,
        tries: u32,
    },
    /// The watchdog's modem line could not be set.
    #[error("bridge.watchdog: {0}")]
    Watchdog(#[source] std::io::Error),
    /// More servos than one S_JOG carries.
    #[error("{servos} servos do not fit one S_JOG")]
    JogFull { servos: usize },
    /// `servos identify`: too few samples in a row to fit.
    #[error("joint {joint}: {samples} samples in a row, too few to fit (the bus lost replies)")]
    FewSamples { joint: usize, samples: usize },
    /// `servos identify`: the sampling cycle stalled.
    #[error(
        "joint {joint}: the cycle stalled for {gap_ms:.1} ms (the samples average {mean_ms:.1} \
         ms): identify again on a quieter host or at a lower rate"
    )]
    CycleStalled {
        joint: usize,
        gap_ms: f64,
        mean_ms: f64,
    },
    /// `servos identify`: the least-squares fit failed.
    #[error("joint {joint}: the fit failed: {reason}")]
    FitFailed { joint: usize, reason: &'static str },
    /// `servos identify`: the fit is no drive.
    #[error(
        "joint {joint}: the fit gives a stall torque of {stall_torque}: not a drive (is the \
         gravity torque's sense the model's?)"
    )]
    NotADrive { joint: usize, stall_torque: f64 },
    /// `servos calibrate`: a joint that did not reach its step.
    #[error("joint {joint} reached {reached:.3} rad, not {goal:.3}: its servo does not follow")]
    NotFollowing {
        joint: usize,
        reached: f64,
        goal: f64,
    },
    /// `servos calibrate`: a joint that moved in the wrong sense.
    #[error("joint {joint} did not move in its positive sense: calibrate again")]
    WrongSense { joint: usize },
    #[error(transparent)]
    BusUrl(#[from] bus::BusUrlError),
    /// The actuator loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
