//! The set's control loop in one thread on the simulated HerkuleX bus, in lockstep: the planner's
//! trapezoid, computed torque, the bridge's servo cycle and the simulated bus in its own time (no
//! transport, no wall clock). Each bridge cycle applies the torque computed from the previous
//! cycle's reading, as the running set does. For the simulation-speed benchmark, the physics
//! tests and offline studies of the control loop on the servos.

use tellegen_dynamics::Model;
use tellegen_planner::ik::{Planar3R, resolve_point_to_point};
use tellegen_planner::profile::{JointLimits, Trapezoid};
use tellegen_port::{Client, ClientConfig, Port};
use tellegen_servo_bridge::actuators::{
    Actuation, Actuators, Reading, ServoReading, ServoSettings, Servos,
};
use tellegen_servo_bridge::{Bus, BusArm, OpenBus, open_bus};
use tellegen_sim_bus::{Pacing, SimBusStats, SimPort};
use tellegen_torque::{ControlLaw, Controller, Gains};

use crate::{Error, Result, SetConfig};

/// Why a lockstep run could not be set up or run ([`Error::Lockstep`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LockstepFault {
    /// A bus that is not the simulated one.
    #[error("needs a simulated bus, not {0}")]
    NotSimulated(String),
    /// A set file without `[task]`.
    #[error("no [task]")]
    NoTask,
    /// A task without a start point.
    #[error("the task has no start point")]
    NoStart,
    /// The task cannot be planned on the model (not the planar arm, out of reach, too short).
    #[error(transparent)]
    Plan(#[from] tellegen_planner::PlanError),
    /// The bus or the servos failed.
    #[error(transparent)]
    Bridge(#[from] tellegen_servo_bridge::Error),
    /// The controller failed.
    #[error(transparent)]
    Torque(#[from] tellegen_torque::Error),
    /// The simulated bus's clock failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A servo stopped following (its torque released, its readings lost).
    #[error("{0}")]
    Servo(tellegen_servo_bridge::actuators::Fault),
}

/// One lockstep run.
#[derive(Debug, Clone)]
pub struct LockstepConfig {
    /// The arm's model.
    pub model: Model,
    /// The motion; the arm starts at rest at `plan.start`.
    pub plan: Trapezoid,
    /// Time simulated after the plan ends \[s\].
    pub settle: f64,
    /// A simulated bus (`sim://`).
    pub bus: Bus,
    /// Integration rate of the simulated arm \[Hz\].
    pub physics_hz: f64,
    /// The bridge's servos (ids, gears, modes).
    pub servos: ServoSettings,
    /// Bridge cycle rate \[Hz\].
    pub rate_hz: f64,
    /// Closed-loop natural frequency of the computed-torque law \[rad/s\].
    pub omega: f64,
    /// The torque process's control law.
    pub law: ControlLaw,
}

impl LockstepConfig {
    /// The set's task (`[task]`, the planar arm's point-to-point motion) on the set's simulated
    /// bus with the set's settings: servo mapping, bridge and physics rates, the torque process's
    /// gain, computed torque; `settle` seconds simulated after the motion.
    pub fn of_set(set: &SetConfig, settle: f64) -> Result<LockstepConfig> {
        let fail = |why: LockstepFault| Error::Lockstep {
            of: Some(set.source.clone()),
            why: Box::new(why),
        };
        if !matches!(set.bridge.bus, Bus::Sim(_)) {
            return Err(fail(LockstepFault::NotSimulated(
                set.bridge.bus.to_string(),
            )));
        }
        let task = set
            .task
            .as_ref()
            .ok_or_else(|| fail(LockstepFault::NoTask))?;
        let start = task.start.ok_or_else(|| fail(LockstepFault::NoStart))?;
        let model = set.model.clone();
        let arm = Planar3R::from_model(&model).map_err(|e| fail(e.into()))?;
        let limits = JointLimits::of_model(&model).map_err(|e| fail(e.into()))?;
        let mm = |p: [f64; 2]| [p[0] * 1e-3, p[1] * 1e-3];
        let r = resolve_point_to_point(
            &arm,
            mm(start),
            mm(task.to),
            &[limits[0], limits[1], limits[2]],
        )
        .map_err(|e| fail(e.into()))?;
        let plan =
            Trapezoid::plan(&r.start, &r.goal, task.time_s, &limits).map_err(|e| fail(e.into()))?;
        Ok(LockstepConfig {
            servos: ServoSettings::new(&set.bridge, model.nv()),
            model,
            plan,
            settle,
            bus: set.bridge.bus.clone(),
            physics_hz: set.bridge.physics_hz,
            rate_hz: set.bridge.rate_hz,
            omega: set.torque.omega,
            law: ControlLaw::ComputedTorque,
        })
    }
}

/// One bridge cycle of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Bus time \[s\] from the start of the motion.
    pub t: f64,
    /// Planned joint positions \[rad\].
    pub q_d: Vec<f64>,
    /// Joint positions as the bridge measured them (quantised, tracked) \[rad\].
    pub q: Vec<f64>,
    /// The arm's true joint positions \[rad\].
    pub q_true: Vec<f64>,
    /// Joint velocities as the bridge estimated them \[rad/s\].
    pub qd: Vec<f64>,
    /// The arm's true joint velocities \[rad/s\].
    pub qd_true: Vec<f64>,
    /// Commanded joint torques \[N m\].
    pub tau: Vec<f64>,
    /// Joint torques the servos' drives applied over the last physics step \[N m\].
    pub tau_applied: Vec<f64>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct LockstepRun {
    /// Every bridge cycle.
    pub samples: Vec<Sample>,
    /// What the bus saw.
    pub bus: SimBusStats,
    /// Largest `|q_d - q_true|` over joints and cycles \[rad\].
    pub max_error: f64,
    /// The servos as last read.
    pub servos: Vec<ServoReading>,
}

/// Run the motion.
pub fn run(config: &LockstepConfig) -> Result<LockstepRun> {
    let fail = |why: LockstepFault| Error::Lockstep {
        of: None,
        why: Box::new(why),
    };
    let n = config.model.nv();
    let arm = BusArm {
        model: &config.model,
        joints: &config.servos.joints,
        q0: &config.plan.start,
        physics_hz: config.physics_hz,
        brake_damping: 0.0,
    };
    let OpenBus::Sim(bus) = open_bus(&config.bus, &arm).map_err(|e| fail(e.into()))? else {
        return Err(fail(LockstepFault::NotSimulated(config.bus.to_string())));
    };
    let client_config = ClientConfig::at_baud(bus.config().baud);
    let client = Client::new(SimPort::new(*bus, Pacing::Lockstep), client_config);
    let mut servos = Servos::start(client, config.servos.clone(), config.model.clone())
        .map_err(|e| fail(e.into()))?;
    let mut controller = Controller::new(
        config.model.clone(),
        Gains::critically_damped(n, config.omega),
        config.law,
    )
    .map_err(|e| fail(e.into()))?;
    let period = 1.0 / config.rate_hz;
    let t0 = servos.client().port().now();
    let end = config.plan.duration + config.settle;
    let mut tau = vec![0.0; n];
    // the setpoint the torques track: the goal of a joint in position mode
    let start = config.plan.sample(0.0);
    let (mut q_d, mut qd_d) = (start.q.clone(), start.qd.clone());
    let mut samples = Vec::with_capacity((end / period) as usize + 2);
    let mut max_error = 0.0f64;
    let mut last_servos = Vec::new();
    let mut k = 0u64;
    let mut reading = Reading::default();
    loop {
        let t = k as f64 * period;
        if t > end {
            break;
        }
        servos
            .client_mut()
            .port_mut()
            .idle_until(t0 + t)
            .map_err(|e| fail(e.into()))?;
        servos
            .cycle(
                Actuation::Torque {
                    tau: &tau,
                    q: &q_d,
                    qd: &qd_d,
                },
                period,
                &mut reading,
            )
            .map_err(|e| fail(e.into()))?;
        if let Some(f) = &reading.fault {
            return Err(fail(LockstepFault::Servo(*f)));
        }
        last_servos = reading.servos.clone();
        let sp = config.plan.sample(t);
        tau = controller
            .command(&reading.q, &reading.qd, &sp.q, &sp.qd, &sp.qdd)
            .map_err(|e| fail(e.into()))?
            .to_vec();
        q_d.clone_from(&sp.q);
        qd_d.clone_from(&sp.qd);
        let bus = servos.client().port().bus();
        let q_true = bus.arm().q().to_vec();
        for (a, b) in sp.q.iter().zip(&q_true) {
            max_error = max_error.max((a - b).abs());
        }
        samples.push(Sample {
            t,
            q_d: sp.q,
            q: reading.q.clone(),
            q_true,
            qd: reading.qd.clone(),
            qd_true: bus.arm().qd().to_vec(),
            tau: tau.clone(),
            tau_applied: bus.joint_torques().to_vec(),
        });
        k += 1;
    }
    Ok(LockstepRun {
        bus: servos.client().port().bus().stats(),
        samples,
        max_error,
        servos: last_servos,
    })
}
