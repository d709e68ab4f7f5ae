//! `tellegen up`: start the daemon set (bridge, torque process, planner) as child processes of
//! one executable, wait until each is live (its liveliness token, never a sleep), stream their
//! logs with a `[role]` prefix, restart a crashed process per policy, submit the set's task, and
//! stop everything (planner first, bridge last) on shutdown.
//!
//! On a set spread over hosts each host's launcher starts its part ([`Launch::roles`]) and waits
//! for the others' processes to be live too; the launcher that runs the planner submits the task
//! and every launcher follows it.
//!
//! [`run`] sets the set up (role claims, shared memory, the launcher's session) and tears it
//! down, and spawns and stops the processes; between them the supervisor (`supervisor.rs`)
//! answers each event with a method (a process's exit, restarted per policy; the planner's task
//! status) and the monitor (`monitor.rs`) records the task's motion.

use std::future::Future;
use std::path::PathBuf;
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use tellegen_msgs::{EStop, Source, Task, TaskRequest, TaskStatus, keys};
use tellegen_transport::{
    Local, Mode, Node, PeerEvent, RunDir, TransportConfig, ZenohConfig, free_endpoint_like,
};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::sync::mpsc;

use crate::config::{SetConfig, TaskSection};
use crate::monitor::Monitor;
use crate::outcome::{Outcome, Tracking};
use crate::supervisor::{Flow, Supervisor};
use crate::{Error, Result};

/// A process of the set, in start order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The servo bridge, first: the others wait for its joint states.
    Bridge,
    /// The torque process.
    Torque,
    /// The planner, last.
    Planner,
    /// The arm on a ROS 2 domain (`[ros2]`), read-only: started beside the planner once the
    /// set is live, not waited for, not restarted (the set goes on without it; its death
    /// counts as one).
    Ros2,
}

impl Role {
    /// The control roles, in start order.
    pub const ALL: [Role; 3] = [Role::Bridge, Role::Torque, Role::Planner];

    /// The control role named `name` (`bridge`, `torque`, `planner`).
    pub fn from_name(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == name)
    }

    /// The subcommand that runs it, also its log prefix.
    pub fn name(&self) -> &'static str {
        match self {
            Role::Bridge => "bridge",
            Role::Torque => "torque",
            Role::Planner => "planner",
            Role::Ros2 => "ros2",
        }
    }
}

/// What to launch.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The set file, checked.
    pub set: SetConfig,
    /// Handed to the children as `--config`; `None`: they use the embedded default too.
    pub config_path: Option<PathBuf>,
    /// The `tellegen` executable the children run.
    pub exe: PathBuf,
    /// The processes this launcher starts (all of [`Role::ALL`] on one host); the others run on
    /// other hosts and are waited for.
    pub roles: Vec<Role>,
    /// Stop after the task's final status (the quick start and the tests).
    pub once: bool,
    /// How long each process may take to become live.
    pub ready_timeout: Duration,
    /// Handed to the children as `--transport` (a command-line override of the set file's).
    pub transport_override: Option<Local>,
    /// The set's runtime directory on this host: the launcher keeps the protective stop there as
    /// the e-stop messages say, and every process it starts reads it before it may command.
    pub run_dir: Option<RunDir>,
}

pub(crate) struct Running {
    role: Role,
    pid: Pid,
    started: Instant,
    /// The Unix socket it listens on, removed once it has exited.
    socket: Option<PathBuf>,
}

impl Running {
    /// The process has exited: its socket goes too (a killed process leaves it behind).
    fn forget(&self) {
        if let Some(p) = &self.socket {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The path of a `unixsock-stream/PATH` endpoint.
fn socket_path(endpoint: &str) -> Option<PathBuf> {
    endpoint
        .strip_prefix("unixsock-stream/")
        .map(|p| PathBuf::from(p.split('#').next().unwrap_or(p)))
}

pub(crate) type Exit = (Role, std::io::Result<ExitStatus>);

/// A process that ends by itself (an exit status, not a signal) within this of its start is
/// restarted after [`RESTART_PAUSE`]: a bus that vanished fails every bridge at once, and three
/// restarts within milliseconds would end the run before the planner has seen the joint states
/// stop (its `state_timeout_ms`, 100 ms) and aborted the task, which the run's outcome reports.
pub(crate) const CRASH_LOOP: Duration = Duration::from_secs(1);
/// See [`CRASH_LOOP`].
pub(crate) const RESTART_PAUSE: Duration = Duration::from_millis(250);

/// `role`'s process has exited: it leaves `running` (its socket removed); how long it ran.
pub(crate) fn ended(running: &mut Vec<Running>, role: Role) -> Option<Duration> {
    let k = running.iter().position(|r| r.role == role)?;
    let r = running.remove(k);
    r.forget();
    Some(r.started.elapsed())
}

/// Set by the launcher in its children's environment: its process id.
pub const LAUNCHER_PID_ENV: &str = "TELLEGEN_LAUNCHER_PID";

/// In a child of the launcher: ask the kernel for SIGTERM when the launcher dies (even by
/// SIGKILL), so that no process of the set outlives it; exit at once if it is already gone.
/// Does nothing outside a launched set. Returns whether this process is a launcher's child.
pub fn bind_to_launcher() -> Result<bool> {
    let Ok(pid) = std::env::var(LAUNCHER_PID_ENV) else {
        return Ok(false);
    };
    nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).map_err(Error::Bind)?;
    if nix::unistd::getppid().as_raw().to_string() != pid {
        return Err(Error::LauncherGone { pid });
    }
    Ok(true)
}

/// Start `role`; as a peer it listens like the `hub` (the launcher's session) and connects to it,
/// as a client (`hub` None) it reaches the set's routers only.
/// `realtime_refused`: the launcher said already that real-time scheduling is not permitted.
pub(crate) fn spawn(
    launch: &Launch,
    role: Role,
    hub: Option<&str>,
    exits: mpsc::Sender<Exit>,
    realtime_refused: bool,
) -> Result<Running> {
    let mut cmd = tokio::process::Command::new(&launch.exe);
    cmd.arg(role.name());
    if let Some(p) = &launch.config_path {
        cmd.arg("--config").arg(p);
    }
    // the set's robot, which `up --robot` may have set in place of the file's
    cmd.args(["--robot", launch.set.robot.as_str()]);
    if let Some(l) = launch.transport_override {
        cmd.args(["--transport", l.as_str()]);
    }
    let mut socket = None;
    if let Some(hub) = hub {
        // in the hub's protocol and at its address: a secured set's processes listen secured too
        let listen = free_endpoint_like(hub).map_err(|source| Error::NoEndpoint {
            like: hub.to_owned(),
            source,
        })?;
        cmd.args(["--listen", &listen, "--connect", hub]);
        socket = socket_path(&listen);
    }
    if realtime_refused {
        cmd.env(tellegen_transport::realtime::REALTIME_REFUSED_ENV, "1");
    }
    cmd.env(LAUNCHER_PID_ENV, std::process::id().to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true);
    let mut child = cmd.spawn().map_err(|source| Error::Start {
        command: format!("{} {}", launch.exe.display(), role.name()),
        source,
    })?;
    let pid = child
        .id()
        .map(|id| Pid::from_raw(id as i32))
        .ok_or(Error::ExitedAtOnce(role))?;
    for stream in [
        child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>),
        child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>),
    ]
    .into_iter()
    .flatten()
    {
        let name = role.name();
        tokio::spawn(async move {
            let mut lines = BufReader::new(stream).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                eprintln!("[{name}] {line}");
            }
        });
    }
    tokio::spawn(async move {
        let status = child.wait().await;
        let _ = exits.send((role, status)).await;
    });
    tracing::info!(role = role.name(), pid = pid.as_raw(), "started");
    Ok(Running {
        role,
        pid,
        started: Instant::now(),
        socket,
    })
}

/// Run the set until `shutdown` (or, with `once`, until the task ends).
pub async fn run(launch: Launch, shutdown: impl Future<Output = ()>) -> Result<Outcome> {
    let set = &launch.set;
    // real-time scheduling refused: said once here, not once per loop of each child
    let wants_realtime = (launch.roles.contains(&Role::Torque) && set.torque.realtime)
        || (launch.roles.contains(&Role::Bridge) && set.bridge.realtime);
    let realtime_refused = wants_realtime
        && match tellegen_transport::realtime::realtime_permitted() {
            Ok(()) => false,
            Err(notice) => {
                tracing::warn!("{notice}");
                true
            }
        };
    let mut shm = None;
    if let Some(dir) = &launch.run_dir {
        // one process per role and robot on a host: refused here, naming the running one,
        // rather than by each child as it starts
        for role in &launch.roles {
            dir.claim(role.name())?;
        }
        // the set's shared memory: a new scope when no process of the robot runs here, else the
        // running ones' (`up --only` beside processes started alone, or one that started at the
        // same moment and holds it already); the launcher is its cleaner
        let mut alone = true;
        for role in Role::ALL {
            alone &= dir.claimed(role.name())?.is_none();
        }
        let (scope, renewed) = if alone {
            dir.renew_shm_scope()?
        } else {
            (dir.shm_scope(true)?, false)
        };
        if !renewed {
            tellegen_transport::remove_stale_resources(Some(&scope))?;
        }
        shm = Some(scope);
    }
    // peers: the children connect to the launcher's session, the set's `zenoh.listen` if given,
    // else a free loopback port (quic when the set's links are secured); clients: to the set's routers
    let zenoh = &set.transport.zenoh;
    let hub = match (zenoh.mode, zenoh.listen.first()) {
        (Mode::Client, _) => None,
        (_, Some(ep)) => Some(ep.clone()),
        (_, None) => {
            // secured: QUIC, not Zenoh's TLS link (see `check_endpoint`); else private to this
            // user: a Unix socket in the set's runtime directory (mode 0700), no network listener
            let like = match (&zenoh.tls, &launch.run_dir) {
                (Some(_), _) => "quic/".to_owned(),
                (None, Some(dir)) => format!("unixsock-stream/{}/up", dir.path().display()),
                (None, None) => "tcp/".to_owned(),
            };
            Some(free_endpoint_like(&like).map_err(|source| Error::NoEndpoint { like, source })?)
        }
    };
    let hub_socket = hub.as_deref().and_then(socket_path);
    if let (Some(dir), Some(hub)) = (&launch.run_dir, &hub) {
        // for clients on this host: `move`, `estop`, `top` find the set without --connect
        dir.set_endpoint(Some(hub))?;
    }
    match &hub {
        Some(hub) => eprintln!("[up] joining the set: --connect {hub}"),
        None => eprintln!(
            "[up] joining the set through the routers {:?}",
            zenoh.connect
        ),
    }
    let node = Node::open(
        &TransportConfig {
            local: Local::Zenoh,
            zenoh: ZenohConfig {
                listen: hub.iter().cloned().collect(),
                mode: if hub.is_some() {
                    Mode::Peer
                } else {
                    Mode::Client
                },
                ..zenoh.clone()
            },
            shm: None,
        },
        set.robot.clone(),
        Source::Launcher,
        0,
    )
    .await?;
    let watchdog = node.watchdog().await?;
    let statuses = node
        .subscriber::<TaskStatus>(&keys::task_status(&set.robot))
        .await?;
    let estops = node.subscriber::<EStop>(&keys::estop(&set.robot)).await?;
    let mut stopped = RunDir::engaged_stop(launch.run_dir.as_ref())?;
    if let Some(reason) = &stopped {
        eprintln!(
            "[up] the protective stop is engaged ({reason}): every process starts stopped until \
             `tellegen estop --release`"
        );
    }
    let (exit_tx, mut exits) = mpsc::channel::<Exit>(8);
    let mut sup = Supervisor {
        launch: &launch,
        hub: hub.as_deref(),
        exit_tx,
        realtime_refused,
        shm: shm.as_ref(),
        node: &node,
        watchdog: &watchdog,
        submits: launch.roles.contains(&Role::Planner),
        running: Vec::new(),
        outcome: Outcome {
            task: None,
            restarts: [0; 3],
            deaths: Vec::new(),
            tracking: Tracking::default(),
        },
        monitor: None,
        task_id: None,
    };
    tokio::pin!(shutdown);
    let result = async {
        if sup.start(&mut exits, &mut shutdown).await? == Flow::Done {
            return Ok(());
        }
        loop {
            let flow = tokio::select! {
                _ = &mut shutdown => Flow::Done,
                Some((role, status)) = exits.recv() => sup.on_exit(role, status).await?,
                e = estops.recv() => {
                    keep_stop(launch.run_dir.as_ref(), &mut stopped, e?)?;
                    Flow::Continue
                }
                ev = watchdog.next() => {
                    if let PeerEvent::Lost(k) = ev? {
                        eprintln!("[up] lost {k}");
                    }
                    Flow::Continue
                }
                r = Monitor::next(&mut sup.monitor) => {
                    r?;
                    Flow::Continue
                }
                st = statuses.recv() => sup.on_status(st?),
            };
            if flow == Flow::Done {
                return Ok(());
            }
        }
    }
    .await;
    let Supervisor {
        running,
        mut outcome,
        mut monitor,
        ..
    } = sup;
    if let Some(m) = monitor.take() {
        outcome.tracking = m.tracking; // stopped mid-task
    }
    // planner first (no new setpoints), bridge last (it brakes once commands stop); a process
    // that ends while another is being stopped keeps its own exit status
    let mut ended = Vec::new();
    for role in std::iter::once(&Role::Ros2).chain(Role::ALL.iter().rev()) {
        if let Some(r) = running.iter().find(|r| r.role == *role) {
            if let Some(status) = stop(r, &mut exits, &mut ended).await {
                eprintln!("[up] {} did not stop cleanly: {status}", role.name());
                outcome.deaths.push((*role, status));
            }
            r.forget();
        }
    }
    // a stopped process leaves its node behind when a reader thread outlives its main: the
    // launcher, the scope's cleaner, removes what the set's processes left
    if let Some(scope) = &shm
        && let Err(e) = tellegen_transport::remove_stale_resources(Some(scope))
    {
        tracing::warn!("the set's shared memory was not cleaned up: {e}");
    }
    node.close().await?;
    if let Some(dir) = &launch.run_dir
        && hub.is_some()
        && dir.endpoint().ok().flatten() == hub
    {
        dir.set_endpoint(None)?;
    }
    if let Some(p) = hub_socket {
        let _ = std::fs::remove_file(p);
    }
    result.map(|()| outcome)
}

/// Keep the protective stop in the runtime directory as the e-stop message `e` says, when it
/// changes it (the tool repeats its message until the bridge confirms it).
fn keep_stop(dir: Option<&RunDir>, stop: &mut Option<String>, e: EStop) -> Result<()> {
    let now = e.engaged.then_some(e.reason);
    if now == *stop {
        return Ok(());
    }
    match &now {
        Some(reason) => eprintln!("[up] protective stop engaged ({reason}): kept across restarts"),
        None => eprintln!("[up] protective stop released"),
    }
    if let Some(dir) = dir {
        dir.set_stop(now.as_deref())?;
    }
    *stop = now;
    Ok(())
}

/// Sends the set's task to the planner under `id`; its first status.
pub(crate) async fn submit(
    node: &Node,
    set: &SetConfig,
    t: &TaskSection,
    id: u64,
    timeout: Duration,
) -> Result<TaskStatus> {
    let req = TaskRequest {
        header: node.header(0),
        id,
        task: Task::MoveTo {
            x: t.to[0] * 1e-3,
            y: t.to[1] * 1e-3,
            duration_s: t.time_s,
        },
    };
    Ok(node.request(&keys::task(&set.robot), &req, timeout).await?)
}

/// How a process ended, as `ExitStatus` says it (`exit status: 1`, `signal: 9 (SIGKILL)`).
pub(crate) fn exit_status(status: &std::io::Result<ExitStatus>) -> String {
    match status {
        Ok(s) => s.to_string(),
        Err(e) => format!("its status is unknown: {e}"),
    }
}

/// SIGTERM to `r`, then its exit (SIGKILL after 5 s): `None` if it exited cleanly, else how it
/// ended (an error exit, a crash before the signal, the SIGKILL). The exits of other processes
/// that come meanwhile go to `ended`, where their own stop finds them.
async fn stop(
    r: &Running,
    exits: &mut mpsc::Receiver<Exit>,
    ended: &mut Vec<Exit>,
) -> Option<String> {
    let stopped = |status: &std::io::Result<std::process::ExitStatus>| {
        tracing::info!(
            role = r.role.name(),
            ?status,
            up_s = r.started.elapsed().as_secs_f64(),
            "stopped"
        );
        (!matches!(status, Ok(s) if s.success())).then(|| exit_status(status))
    };
    if let Some(i) = ended.iter().position(|(role, _)| *role == r.role) {
        let (_, status) = ended.swap_remove(i);
        return stopped(&status);
    }
    let _ = kill(r.pid, Signal::SIGTERM);
    let deadline = tokio::time::sleep(Duration::from_secs(5));
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            Some((role, status)) = exits.recv() => {
                if role == r.role {
                    return stopped(&status);
                }
                ended.push((role, status));
            }
            _ = &mut deadline => {
                eprintln!("[up] {} ignored SIGTERM for 5 s: killing it", r.role.name());
                let _ = kill(r.pid, Signal::SIGKILL);
                return Some("ignored SIGTERM for 5 s, killed".into());
            }
        }
    }
}
