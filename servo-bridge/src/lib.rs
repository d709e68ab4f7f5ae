#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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
    /// A setting of `[bridge]` out of its range.
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    /// The model's dynamics failed.
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    /// The drive model failed (a pose the simulated arm cannot take).
    #[error(transparent)]
    Drive(#[from] tellegen_drive::Error),
    /// The transport failed (the session, a claim of the role, the lease).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// A bus transaction failed after its retries.
    #[error(transparent)]
    Bus(#[from] tellegen_port::BusError),
    /// The simulated bus's configuration.
    #[error(transparent)]
    SimBus(#[from] tellegen_sim_bus::Error),
    /// A request that does not encode.
    #[error(transparent)]
    Encode(#[from] tellegen_herkulex::EncodeError),
    /// A bring-up pose with the wrong number of values.
    #[error("pose {pose:?}: {} values for the model's {joints} joints", pose.len())]
    PoseLength {
        /// The pose given.
        pose: Vec<f64>,
        /// The model's joints.
        joints: usize,
    },
    /// A bring-up pose outside a joint's limits.
    #[error("pose {pose:?}: joint {joint} at {value} is outside its limits {lower}..={upper}")]
    PoseOutside {
        /// The pose given.
        pose: Vec<f64>,
        /// The joint (0-based).
        joint: usize,
        /// Its value in the pose \[rad or m\].
        value: f64,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// Position actuation asked of the ideal bus.
    #[error("invalid configuration: position actuation needs servos (a sim:// or serial:// bus)")]
    NeedsServos,
    /// A joint in position mode with no setpoint to go to.
    #[error("invalid configuration: servo {id}: joint {joint} in position mode without a setpoint")]
    NoSetpoint {
        /// The servo.
        id: u8,
        /// Its joint (0-based).
        joint: usize,
    },
    /// `servos check-model`: poses where gravity loads no joint beyond the tolerance's floor.
    #[error(
        "invalid configuration: the model's gravity torques at these poses are at most \
         {loaded:.3}, within the tolerance's floor {floor}: nothing to compare (are the joint axes \
         along gravity?)"
    )]
    UnloadedPoses {
        /// The largest gravity torque at the poses \[N m\].
        loaded: f64,
        /// The tolerance's floor \[N m\].
        floor: f64,
    },
    /// `servos identify`: a joint the model does not have.
    #[error("invalid configuration: joint {joint}: the model has {joints} joints")]
    NoSuchJoint {
        /// The joint asked for (0-based).
        joint: usize,
        /// The model's joints.
        joints: usize,
    },
    /// `servos identify`: a joint gravity does not load at the pose.
    #[error(
        "invalid configuration: joint {joint}: gravity loads it with {gravity:.3} at the pose: \
         the stall torque cannot be told from the inertia there (choose a pose that loads it)"
    )]
    UnloadedJoint {
        /// The joint (0-based).
        joint: usize,
        /// Its gravity torque at the pose \[N m\].
        gravity: f64,
    },
    /// `servos calibrate`: a joint whose limits leave no step from 0 in its positive sense.
    #[error(
        "invalid configuration: joint {joint}: its limits {lower}..={upper} leave no room to \
         check it from 0 in its positive sense"
    )]
    NoRoomToCalibrate {
        /// The joint (0-based).
        joint: usize,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// A bring-up move ended on a servo's fault.
    #[error("{what} stopped: {fault}")]
    Stopped {
        /// The move (`identify`, `check-model`, `the calibration check`).
        what: &'static str,
        /// The fault.
        fault: actuators::Fault,
    },
    /// A servo at start-up that is no DRS-0101 or DRS-0201.
    #[error("servo {id}: model number {model:#04x} is not a DRS-0101/0201")]
    ServoModel {
        /// The servo.
        id: u8,
        /// Its model number (Model No1, Model No2).
        model: u16,
    },
    /// A servo whose ACK policy is not the one the bridge's client expects.
    #[error("servo {id}: ACK policy {policy}, the bridge is configured for {configured}")]
    AckPolicy {
        /// The servo.
        id: u8,
        /// Its ACK Policy register.
        policy: u16,
        /// The client's.
        configured: u8,
    },
    /// A servo with a standing status error at start-up, not to be cleared.
    #[error("servo {id}: status error {error} at start-up (set bridge.clear_errors to clear it)")]
    StandingError {
        /// The servo.
        id: u8,
        /// Its status error.
        error: tellegen_herkulex::StatusError,
    },
    /// The envelope a servo cannot keep for its joint ([`firmware::ServoEnvelope::new`]).
    #[error("servo {id}: joint {joint} {reason}")]
    ServoEnvelope {
        /// The servo.
        id: u8,
        /// Its joint (0-based).
        joint: usize,
        /// Why the envelope does not fit the servo.
        reason: String,
    },
    /// A register that does not read back what the bridge wrote.
    #[error("servo {id}: {register} reads {read} after the bridge wrote {wrote} {tries} times")]
    ReadBack {
        /// The servo.
        id: u8,
        /// The register.
        register: &'static str,
        /// What it reads.
        read: u16,
        /// What the bridge wrote.
        wrote: u16,
        /// Writes tried.
        tries: u32,
    },
    /// The watchdog's modem line could not be set.
    #[error("bridge.watchdog: {0}")]
    Watchdog(#[source] std::io::Error),
    /// More servos than one S_JOG carries.
    #[error("{servos} servos do not fit one S_JOG")]
    JogFull {
        /// The servos.
        servos: usize,
    },
    /// `servos identify`: too few samples in a row to fit.
    #[error("joint {joint}: {samples} samples in a row, too few to fit (the bus lost replies)")]
    FewSamples {
        /// The joint (0-based).
        joint: usize,
        /// Samples in a row.
        samples: usize,
    },
    /// `servos identify`: the sampling cycle stalled.
    #[error(
        "joint {joint}: the cycle stalled for {gap_ms:.1} ms (the samples average {mean_ms:.1} \
         ms): identify again on a quieter host or at a lower rate"
    )]
    CycleStalled {
        /// The joint (0-based).
        joint: usize,
        /// The longest gap \[ms\].
        gap_ms: f64,
        /// The mean sample period \[ms\].
        mean_ms: f64,
    },
    /// `servos identify`: the least-squares fit failed.
    #[error("joint {joint}: the fit failed: {reason}")]
    FitFailed {
        /// The joint (0-based).
        joint: usize,
        /// Why.
        reason: &'static str,
    },
    /// `servos identify`: the fit is no drive.
    #[error(
        "joint {joint}: the fit gives a stall torque of {stall_torque}: not a drive (is the \
         gravity torque's sense the model's?)"
    )]
    NotADrive {
        /// The joint (0-based).
        joint: usize,
        /// The stall torque fitted \[N m\].
        stall_torque: f64,
    },
    /// `servos calibrate`: a joint that did not reach its step.
    #[error("joint {joint} reached {reached:.3} rad, not {goal:.3}: its servo does not follow")]
    NotFollowing {
        /// The joint (0-based).
        joint: usize,
        /// Where it got \[rad\].
        reached: f64,
        /// Where it was sent \[rad\].
        goal: f64,
    },
    /// `servos calibrate`: a joint that moved in the wrong sense.
    #[error("joint {joint} did not move in its positive sense: calibrate again")]
    WrongSense {
        /// The joint (0-based).
        joint: usize,
    },
    /// A bus URL that does not parse (`ideal`, `sim://`, `serial://`).
    #[error(transparent)]
    BusUrl(#[from] bus::BusUrlError),
    /// The actuator loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

/// The bridge's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
