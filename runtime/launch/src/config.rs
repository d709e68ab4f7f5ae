//! The set file: one TOML document describing the robot, its model, the transports, each
//! process's settings, an optional task and the restart policy. `configs/sim.toml` is the
//! embedded default (`tellegen up --sim`) and documents every key.
//!
//! Each process crate owns its section: its types, its defaults and its checks
//! ([`TorqueSettings`], [`PlannerSettings`], [`BridgeSettings`]). This module only deserialises
//! the file, resolves the model, runs each section's `validate`, checks what only makes sense
//! across sections, and composes the processes' configurations. Unknown keys, wrong types and
//! out-of-range values are refused with the file, the key and the value ([`ConfigError`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use tellegen_drive::JointServo;
use tellegen_dynamics::{JointValue, Model, Validation, load_model};
use tellegen_msgs::RobotId;
use tellegen_planner::PlannerSettings;
use tellegen_planner::ik::{Planar3R, resolve_point_to_point};
use tellegen_planner::process::PlannerConfig;
use tellegen_planner::profile::JointLimits;
use tellegen_ros2::wire::Distro;
use tellegen_servo_bridge::{BridgeConfig, BridgeSettings, Bus, Mode};
use tellegen_torque::{TorqueConfig, TorqueSettings};
use tellegen_transport::setting::{Invalid, in_range};
use tellegen_transport::{Local, Mode as ZenohMode, TlsConfig, TransportConfig, ZenohConfig};

/// The embedded default set: the paper's arm on the simulated bus running the case study.
pub const SIM_TOML: &str = include_str!("../../../configs/sim.toml");
/// Where the embedded default says it comes from, in messages.
pub const SIM_NAME: &str = "configs/sim.toml (built in)";

/// A set file that cannot be used: which file, which key, what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{file}: `{key}`: {message}")]
pub struct ConfigError {
    /// The set file (a path, or [`SIM_NAME`]).
    pub file: String,
    /// The key, as the file writes it (`bridge.rate_hz`).
    pub key: String,
    /// What is wrong with its value.
    pub message: String,
}

/// Move the gripper from `start` (the bridge's initial pose) to `to` in `time_s`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// \[mm\]
    pub start: Option<[f64; 2]>,
    /// \[mm\]
    pub to: [f64; 2],
    /// The motion's duration \[s\].
    pub time_s: f64,
    /// What `up --once` accepts as success besides the task's completion.
    #[serde(default)]
    pub tolerance: Tolerance,
}

/// `[task] tolerance`: the bounds of a successful run.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tolerance {
    /// Largest `|q_d - q|` against the newest setpoint during the task \[rad\]. The case study
    /// on an idle host tracks within 0.005 rad; a host that stalls the loops for milliseconds
    /// costs a few hundredths.
    pub tracking_rad: f64,
    /// Largest distance of the gripper from the goal at the end \[mm\]. `Completed` already means
    /// every joint within `planner.settle_tolerance` of its goal; the case study ends 0.2-0.3 mm
    /// from B on the simulated bus.
    pub goal_mm: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            tracking_rad: 0.1,
            goal_mm: 5.0,
        }
    }
}

/// `[restart] policy`: which ended processes of the set the launcher starts again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// None: an ended process ends the set.
    Never,
    /// Those that failed (a non-zero status, a signal).
    #[default]
    OnFailure,
    /// Every one, whatever its status.
    Always,
}

/// What the launcher does with the set's task when the planner was restarted in its middle (the
/// new planner knows no task; the torque process holds the pose meanwhile).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TaskAfterRestart {
    /// Send the task again: the planner plans from the measured pose to the same goal.
    #[default]
    Continue,
    /// Report the task aborted (`up --once` then fails).
    Abort,
}

/// `[restart]`: what the launcher does when a process of the set ends.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestartSection {
    /// Which ended processes are started again.
    pub policy: RestartPolicy,
    /// Restarts per process before the set gives up.
    pub max_restarts: u32,
    /// The task of a restarted planner.
    pub task: TaskAfterRestart,
}

impl Default for RestartSection {
    fn default() -> Self {
        RestartSection {
            policy: RestartPolicy::OnFailure,
            max_restarts: 3,
            task: TaskAfterRestart::Continue,
        }
    }
}

/// `[ros2]`: the arm on a ROS 2 domain (docs/ros2.md), a process of the set; the flags of
/// `tellegen ros2` override each key.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Section {
    /// Where the domain's router listens (`rmw_zenohd`'s default).
    pub connect: Vec<String>,
    /// Where the node listens for the domain's other nodes.
    pub listen: Vec<String>,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// Whose rmw_zenoh the wire follows: `jazzy` (and later) or `humble` (no type hashes).
    pub distro: Distro,
    /// The node's namespace.
    pub namespace: String,
    /// The node's name (default `tellegen_<robot>`).
    pub node: Option<String>,
    /// Joint states, transforms and reactions at most this often \[Hz\] (default: each one).
    pub rate_hz: Option<f64>,
    /// Take joint trajectories from the domain (default false): only on a domain secured with
    /// mutual TLS (`[ros2.tls]`) and access control (`access_control`), as rmw_zenoh's security
    /// configuration secures one; a plain TCP domain is open to every local user.
    pub commands: bool,
    /// The domain's certificates (`ca.pem`, `<identity>.pem`, `<identity>.key`; relative to
    /// the set file).
    pub tls: Option<TlsConfig>,
    /// The domain's Zenoh access-control file (JSON5, as the set's; relative to the set file).
    pub access_control: Option<PathBuf>,
    /// The identity the node presents on the domain's TLS links (default `ros2`).
    pub identity: Option<String>,
}

impl Default for Ros2Section {
    fn default() -> Self {
        Ros2Section {
            connect: vec!["tcp/localhost:7447".into()],
            listen: vec!["tcp/127.0.0.1:0".into()],
            domain_id: 0,
            distro: Distro::Jazzy,
            namespace: "/".into(),
            node: None,
            rate_hz: None,
            commands: false,
            tls: None,
            access_control: None,
            identity: None,
        }
    }
}

impl Ros2Section {
    /// What can be checked without a network: the namespace, the rate, the domain id (0 to
    /// 232, as ROS 2 allows on Linux), a router to connect to.
    pub fn validate(&self) -> Result<(), Invalid> {
        if !self.namespace.starts_with('/') {
            return Err(Invalid::new(
                "ros2.namespace",
                format!("{:?}: a ROS namespace starts with `/`", self.namespace),
            ));
        }
        if let Some(hz) = self.rate_hz.filter(|hz| !(hz.is_finite() && *hz > 0.0)) {
            return Err(Invalid::new(
                "ros2.rate_hz",
                format!("{hz}: must be a positive rate"),
            ));
        }
        if self.domain_id > 232 {
            return Err(Invalid::new(
                "ros2.domain_id",
                format!("{}: ROS 2 domain ids go from 0 to 232", self.domain_id),
            ));
        }
        if self.connect.is_empty() {
            return Err(Invalid::new(
                "ros2.connect",
                "empty: the node needs the domain's router",
            ));
        }
        let secured = matches!(&self.tls, Some(t) if t.mutual) && self.access_control.is_some();
        if self.commands && !secured {
            return Err(Invalid::new(
                "ros2.commands",
                "commands from ROS 2 need a secured domain: `[ros2.tls]` with mutual TLS and \
                 `access_control` in `[ros2]`, on tls/ or quic/ endpoints (a plain TCP domain is \
                 open to every user of the host)",
            ));
        }
        if self.tls.is_some() && self.access_control.is_none() {
            return Err(Invalid::new(
                "ros2.access_control",
                "a domain secured with `[ros2.tls]` needs its access control too",
            ));
        }
        self.domain()
            .check()
            .map_err(|e| Invalid::new("ros2", e.to_string()))
    }

    /// Make the certificate and access-control paths relative to `dir`, as the set's are.
    pub fn resolve_paths(&mut self, dir: &Path) {
        let mut paths = ZenohConfig {
            tls: self.tls.take(),
            access_control: self.access_control.take(),
            ..ZenohConfig::default()
        };
        paths.resolve_paths(dir);
        (self.tls, self.access_control) = (paths.tls, paths.access_control);
    }

    /// The node's session on the domain: a peer (rmw_zenoh's default) that connects to the
    /// router, on the domain's TLS and access control where the section has them.
    pub fn domain(&self) -> ZenohConfig {
        ZenohConfig {
            mode: ZenohMode::Peer,
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            tls: self.tls.clone(),
            access_control: self.access_control.clone(),
            identity: Some(self.identity.clone().unwrap_or_else(|| "ros2".to_owned())),
            ..ZenohConfig::default()
        }
    }
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    robot: String,
    #[serde(default = "builtin")]
    model: String,
    /// Unset: `auto`, or `zenoh` in a secured set (see [`control_loop_transport`]).
    transport: Option<Local>,
    #[serde(default)]
    shared_memory_trusts_same_user: bool,
    #[serde(default)]
    joints: JointsSection,
    #[serde(default)]
    zenoh: ZenohConfig,
    #[serde(default)]
    torque: TorqueSettings,
    #[serde(default)]
    planner: PlannerSettings,
    #[serde(default)]
    bridge: BridgeSettings,
    task: Option<TaskSection>,
    #[serde(default)]
    restart: RestartSection,
    ros2: Option<Ros2Section>,
}

fn builtin() -> String {
    "builtin:paper-arm".into()
}

/// `[joints]`: per-joint values in place of the model file's, one per joint in the order of `q`
/// (URDF has no element for either).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointsSection {
    /// Rotor inertias through the gears [kg m^2].
    armature: Option<Vec<f64>>,
    /// Acceleration limits [rad/s^2 or m/s^2] (the planner's trapezoids need them).
    acceleration: Option<Vec<f64>>,
}

/// A checked set file.
#[derive(Debug, Clone)]
pub struct SetConfig {
    /// Where it came from (a path, or [`SIM_NAME`]).
    pub source: String,
    /// `robot`: the robot id, its keys' prefix.
    pub robot: RobotId,
    /// The arm's model (`model` or the built-in paper arm), validated.
    pub model: Model,
    /// The file the model came from (`None`: a built-in model).
    pub model_file: Option<PathBuf>,
    /// `transport` and `[zenoh]`: how the processes meet.
    pub transport: TransportConfig,
    /// `shared_memory_trusts_same_user`: a secured set may run its control loop over shared
    /// memory, which every process of this user can read and write.
    pub shared_memory_trusts_same_user: bool,
    /// `[torque]`.
    pub torque: TorqueSettings,
    /// `[planner]`.
    pub planner: PlannerSettings,
    /// `[bridge]`.
    pub bridge: BridgeSettings,
    /// The bridge's initial pose: `bridge.q0`, or resolved from `task.start`, or zeros.
    pub q0: Vec<f64>,
    /// `[task]`: what `up` asks the planner for once the set is live.
    pub task: Option<TaskSection>,
    /// `[restart]`.
    pub restart: RestartSection,
    /// `[ros2]`: the launcher starts the ros2 role beside the planner.
    pub ros2: Option<Ros2Section>,
}

impl SetConfig {
    /// The embedded default.
    pub fn sim() -> Result<Self, ConfigError> {
        Self::parse(SIM_TOML, SIM_NAME, None)
    }

    /// Read and check a set file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: name.clone(),
            key: "(file)".into(),
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &name, path.parent())
    }

    /// `--config FILE`, or the embedded default without one.
    pub fn load_or_sim(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::sim(),
        }
    }

    /// Parse `text`; model and certificate paths are relative to `dir`.
    pub fn parse(text: &str, source: &str, dir: Option<&Path>) -> Result<Self, ConfigError> {
        let err = |key: &str, message: String| ConfigError {
            file: source.to_owned(),
            key: key.to_owned(),
            message,
        };
        let de = toml::Deserializer::parse(text).map_err(|e| err("(syntax)", e.to_string()))?;
        let mut f: File = serde_path_to_error::deserialize(de)
            .map_err(|e| err(&e.path().to_string(), e.inner().message().to_owned()))?;
        let robot = RobotId::new(&f.robot).map_err(|e| err("robot", e.to_string()))?;
        let (model, model_file) = match f.model.strip_prefix("builtin:") {
            Some(name) => (
                tellegen_dynamics::load::builtin(name, Validation::default()),
                None,
            ),
            None => {
                let p = dir.map_or_else(|| PathBuf::from(&f.model), |d| d.join(&f.model));
                (load_model(&p, Validation::default()), Some(p))
            }
        };
        let model = model.map_err(|e| err("model", e.to_string()))?;
        let mut model = model;
        for (key, values) in [
            (JointValue::Armature, &f.joints.armature),
            (JointValue::Acceleration, &f.joints.acceleration),
        ] {
            if let Some(v) = values {
                model = model
                    .with_joint_values(source, key, v)
                    .map_err(|e| err(&format!("joints.{}", key.name()), e.to_string()))?;
            }
        }
        for w in &model.warnings {
            tracing::warn!("{w}");
        }
        let mut zenoh = f.zenoh;
        if let Some(d) = dir {
            zenoh.resolve_paths(d);
        }
        zenoh.check().map_err(|e| err("zenoh", e.to_string()))?;
        if zenoh.tls.is_some() && zenoh.access_control.is_none() {
            // TLS says who a peer is; without the access control every member may do anything
            return Err(err(
                "zenoh.access_control",
                "a set secured with `[zenoh.tls]` needs its access control too (who may command, \
                 who may only watch): e.g. access_control = \"access-control.json5\" from configs/"
                    .into(),
            ));
        }
        let invalid = |e: Invalid| err(&e.key, e.message);
        let secured = zenoh.tls.is_some();
        let trusts = f.shared_memory_trusts_same_user;
        let local = control_loop_transport(f.transport, secured, trusts).map_err(invalid)?;
        f.torque.validate(&model).map_err(invalid)?;
        f.planner.validate(&model).map_err(invalid)?;
        f.bridge.order_by_joint(&model).map_err(invalid)?;
        f.bridge.validate(&model).map_err(invalid)?;
        if let Some(t) = &f.task {
            in_range("task.time_s", t.time_s, 1e-3, 3600.0).map_err(invalid)?;
            let tol = t.tolerance;
            in_range("task.tolerance.tracking_rad", tol.tracking_rad, 1e-9, 10.0)
                .map_err(invalid)?;
            in_range("task.tolerance.goal_mm", tol.goal_mm, 1e-6, 1e4).map_err(invalid)?;
        }
        if let Some(r) = &mut f.ros2 {
            if let Some(d) = dir {
                r.resolve_paths(d);
            }
            r.validate().map_err(invalid)?;
        }
        check_together(&f.torque, &f.planner, &f.bridge, &model).map_err(invalid)?;
        let q0 = initial_pose(&f.bridge, f.task.as_ref(), &model).map_err(invalid)?;
        Ok(SetConfig {
            source: source.to_owned(),
            robot,
            model,
            model_file,
            transport: TransportConfig {
                local,
                zenoh,
                shm: None,
            },
            shared_memory_trusts_same_user: trusts,
            torque: f.torque,
            planner: f.planner,
            bridge: f.bridge,
            q0,
            task: f.task,
            restart: f.restart,
            ros2: f.ros2,
        })
    }

    /// The control loop's transport when `local` replaces the file's `transport` (a
    /// command-line override), refused where the file would refuse it.
    pub fn control_loop_override(&self, local: Local) -> Result<Local, ConfigError> {
        let secured = self.transport.zenoh.tls.is_some();
        control_loop_transport(Some(local), secured, self.shared_memory_trusts_same_user).map_err(
            |e| ConfigError {
                file: self.source.clone(),
                key: "--transport".into(),
                message: e.message,
            },
        )
    }

    /// Joint i is driven by `joints()[i]`.
    pub fn joints(&self) -> Vec<JointServo> {
        self.bridge.joints(self.model.nv())
    }

    /// The arm its bus drives, by the servos `joints` ([`SetConfig::joints`]).
    pub fn bus_arm<'a>(&'a self, joints: &'a [JointServo]) -> tellegen_servo_bridge::BusArm<'a> {
        tellegen_servo_bridge::BusArm {
            model: &self.model,
            joints,
            q0: &self.q0,
            physics_hz: self.bridge.physics_hz,
            brake_damping: self.bridge.brake_damping,
        }
    }

    /// The ids of the bridge's servos (none on the ideal bus).
    pub fn servo_ids(&self) -> Vec<u8> {
        match self.bridge.bus {
            Bus::Ideal => Vec::new(),
            _ => self.joints().iter().map(|j| j.id).collect(),
        }
    }

    /// The torque process's configuration on `transport`.
    pub fn torque_config(&self, transport: TransportConfig) -> TorqueConfig {
        TorqueConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            settings: self.torque.clone(),
            transport,
            run_dir: None,
            grants_setpoint_lease: self.bridge.mode == Mode::Torque,
        }
    }

    /// The planner's configuration on `transport`.
    pub fn planner_config(&self, transport: TransportConfig) -> PlannerConfig {
        PlannerConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            settings: self.planner.clone(),
            transport,
            run_dir: None,
        }
    }

    /// The bridge's configuration on `transport`.
    pub fn bridge_config(&self, transport: TransportConfig) -> BridgeConfig {
        BridgeConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            settings: self.bridge.clone(),
            q0: self.q0.clone(),
            transport,
            run_dir: None,
        }
    }
}

/// The control loop's transport, `chosen` in the file (or on the command line). Shared memory is
/// outside Zenoh's access control and open to every process of this user: a secured set (one
/// with `[zenoh.tls]`) runs its loop over Zenoh unless the file accepts that trust in so many
/// words (`shared_memory_trusts_same_user = true`).
fn control_loop_transport(
    chosen: Option<Local>,
    secured: bool,
    trusts_same_user: bool,
) -> Result<Local, Invalid> {
    match (chosen, secured) {
        (None, false) => Ok(Local::Auto),
        (None, true) => Ok(Local::Zenoh),
        (Some(Local::Zenoh), _) => Ok(Local::Zenoh),
        (Some(l), true) if !trusts_same_user => Err(Invalid::new(
            "transport",
            format!(
                "\"{}\" in a secured set: the control loop would bypass the access control over \
                 shared memory, which every process of this user may read and write. Leave it \
                 out (the loop then runs over Zenoh), or accept that with \
                 shared_memory_trusts_same_user = true",
                l.as_str()
            ),
        )),
        (Some(l), _) => Ok(l),
    }
}

/// What only makes sense across sections: the bridge's command timeout against the stream it
/// times out (one torque period, or one planner period in position mode) and against its own bus
/// cycle, and the torque process's staleness limit against the bridge's cycle.
///
/// - A healthy stream leaves at most one period between two commands: a timeout that is not
///   longer brakes it.
/// - While a bus cycle is on the wire the bridge cannot look at its commands: a timeout shorter
///   than the cycle cannot be kept (the brake comes a cycle late at worst), so it is refused
///   rather than promised.
/// - Joint states come once per bridge cycle: a torque process that calls a state stale sooner
///   stops commanding between two of them.
fn check_together(
    torque: &TorqueSettings,
    planner: &PlannerSettings,
    bridge: &BridgeSettings,
    model: &Model,
) -> Result<(), Invalid> {
    let timeout = bridge.command_timeout();
    let (stream, period) = match bridge.mode {
        Mode::Torque => ("one torque period (torque.rate_hz)", torque.period()),
        Mode::Position => ("one planner period (planner.rate_hz)", planner.period()),
    };
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    if timeout <= period {
        return Err(Invalid::new(
            "bridge.command_timeout_ms",
            format!(
                "{} ms is not longer than {stream}, {:.2} ms: every command would go stale before the next",
                bridge.command_timeout_ms,
                ms(period)
            ),
        ));
    }
    let n = model.nv();
    if let Some(cycle) = bridge.bus_cycle(n)
        && timeout < cycle
    {
        return Err(Invalid::new(
            "bridge.command_timeout_ms",
            format!(
                "{} ms is shorter than one bus cycle ({:.2} ms for {n} servos at {}), \
                 during which the bridge cannot look at its commands",
                bridge.command_timeout_ms,
                ms(cycle),
                bridge.bus
            ),
        ));
    }
    let state_every = bridge.period().max(bridge.bus_cycle(n).unwrap_or_default());
    if planner.state_timeout() <= state_every {
        return Err(Invalid::new(
            "planner.state_timeout_ms",
            format!(
                "{} ms is not longer than one bridge cycle ({:.2} ms): the planner would abort \
                 its tasks between two joint states",
                planner.state_timeout_ms,
                ms(state_every)
            ),
        ));
    }
    if torque.stale_after() <= state_every {
        return Err(Invalid::new(
            "torque.stale_after_ms",
            format!(
                "{} ms is not longer than one bridge cycle ({:.2} ms): the torque process would \
                 stop commanding between two joint states",
                torque.stale_after_ms,
                ms(state_every)
            ),
        ));
    }
    // the torque loop closes through the joint states: it must see its own closed-loop motion
    // (time constant 1 / omega) over several of them
    let omega_t = torque.omega * state_every.as_secs_f64();
    if bridge.mode == Mode::Torque && omega_t > MAX_OMEGA_T {
        return Err(Invalid::new(
            "torque.omega",
            format!(
                "{} rad/s with a joint state every {:.2} ms (bridge.rate_hz, the bus cycle) is \
                 omega T = {omega_t:.2}, beyond {MAX_OMEGA_T}: the loop would run away. Lower \
                 torque.omega to {:.1} rad/s or raise the bridge's rate",
                torque.omega,
                ms(state_every),
                MAX_OMEGA_T / state_every.as_secs_f64()
            ),
        ));
    }
    Ok(())
}

/// The largest closed-loop natural frequency times joint-state period the torque loop is let
/// run at. On the paper arm (the case study, 115 200 baud): omega T = 0.5 (15 rad/s, states at
/// 30 Hz) ran away into the envelope; 0.375 (40 Hz) tracked within 0.018 rad, 0.3 (50 Hz) within
/// 0.012 (2026-12-22).
pub const MAX_OMEGA_T: f64 = 0.4;

/// The bridge's initial pose: `bridge.q0`, else the joints at `task.start` (resolved with the
/// task's goal for minimum time, on the planar 3R arm), else zeros.
fn initial_pose(
    bridge: &BridgeSettings,
    task: Option<&TaskSection>,
    model: &Model,
) -> Result<Vec<f64>, Invalid> {
    if let Some(q0) = &bridge.q0 {
        return Ok(q0.clone());
    }
    let Some((start, to)) = task.and_then(|t| t.start.map(|s| (s, t.to))) else {
        return Ok(vec![0.0; model.nv()]);
    };
    let fail = |m: String| Invalid::new("task.start", m);
    let arm =
        Planar3R::from_model(model).map_err(|e| fail(format!("needs the planar 3R arm: {e}")))?;
    let limits = JointLimits::of_model(model).map_err(|e| fail(e.to_string()))?;
    let mm = |p: [f64; 2]| [p[0] * 1e-3, p[1] * 1e-3];
    let r = resolve_point_to_point(&arm, mm(start), mm(to), &[limits[0], limits[1], limits[2]])
        .map_err(|e| fail(e.to_string()))?;
    Ok(r.start.to_vec())
}
