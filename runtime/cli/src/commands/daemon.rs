//! The daemon set's subcommands: `up` (the launcher), `bridge`, `torque`, `planner` (one process
//! each), `move` (a task from the command line) and `estop`. All read the same set file
//! (`--config`, default: the embedded simulated set; `main` parses it once) and share the
//! connection flags (`super::connection`).

use std::time::Duration;

use anyhow::{Context, Result, bail};
use tellegen_client::Client;
use tellegen_launch::{Launch, Role, SetConfig};
use tellegen_msgs::{RecoverReply, RecoverRequest, Source, Task, TaskRequest, TaskStatus, keys};
use tellegen_transport::{Node, RunDir, free_endpoint_like};

use super::connection::{Conn, serve};

#[derive(clap::Args, Debug)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
}

pub fn bridge(a: ProcessArgs, set: SetConfig) -> Result<()> {
    let launched = tellegen_launch::launcher::bind_to_launcher()?;
    let set = a.conn.remote.one(set)?;
    let dir = RunDir::of(&set.robot)?;
    let _claim = dir.claim("bridge")?;
    let mut config = set.bridge_config(a.conn.process_transport(&set, &dir, launched)?);
    config.run_dir = Some(dir);
    let stats = serve(|stop| async { Ok(tellegen_servo_bridge::run(config, stop).await?) })?;
    println!("bridge: {stats}");
    Ok(())
}

pub fn torque(a: ProcessArgs, set: SetConfig) -> Result<()> {
    let launched = tellegen_launch::launcher::bind_to_launcher()?;
    let set = a.conn.remote.one(set)?;
    let dir = RunDir::of(&set.robot)?;
    let _claim = dir.claim("torque")?;
    let mut config = set.torque_config(a.conn.process_transport(&set, &dir, launched)?);
    config.run_dir = Some(dir);
    let stats = serve(|stop| async { Ok(tellegen_torque::run(config, stop).await?) })?;
    println!("torque: {stats}");
    Ok(())
}

/// One planner per robot of `--robot`, in this one process, stopped together.
pub fn planner(a: ProcessArgs, set: SetConfig) -> Result<()> {
    let launched = tellegen_launch::launcher::bind_to_launcher()?;
    let mut configs = Vec::new();
    let mut claims = Vec::new();
    for (i, set) in a.conn.remote.sets(set).iter().enumerate() {
        let dir = RunDir::of(&set.robot)?;
        claims.push(dir.claim("planner")?);
        let mut transport = a.conn.process_transport(set, &dir, launched)?;
        // one session per robot, and an endpoint takes one listener: the first listens where
        // told, the others on free ports like it (peers find them by gossip)
        if i > 0 {
            transport.zenoh.listen = transport
                .zenoh
                .listen
                .iter()
                .map(|l| free_endpoint_like(l))
                .collect::<std::io::Result<_>>()
                .context("finding a free port to listen on")?;
        }
        let mut config = set.planner_config(transport);
        config.run_dir = Some(dir);
        configs.push(config);
    }
    serve(|stop| async move {
        let (stopping, stopped) = tokio::sync::watch::channel(false);
        let mut planners = tokio::task::JoinSet::new();
        for config in configs {
            let mut stopped = stopped.clone();
            planners.spawn(tellegen_planner::process::run(config, async move {
                let _ = stopped.wait_for(|s| *s).await;
            }));
        }
        tokio::pin!(stop);
        loop {
            tokio::select! {
                _ = &mut stop, if !*stopping.borrow() => {
                    let _ = stopping.send(true);
                }
                done = planners.join_next() => match done {
                    None => return Ok(()),
                    // one planner failing stops the others
                    Some(r) => {
                        if let Err(e) = r.context("a planner task panicked")? {
                            let _ = stopping.send(true);
                            while planners.join_next().await.is_some() {}
                            return Err(e.into());
                        }
                    }
                },
            }
        }
    })
}

#[derive(clap::Args, Debug)]
pub struct UpArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Use the embedded simulated set (the default when no --config is given).
    #[arg(long, conflicts_with = "config")]
    sim: bool,
    /// Stop the set once its task has ended; exit non-zero unless it completed.
    #[arg(long)]
    once: bool,
    /// Seconds each process may take to become live.
    #[arg(long, default_value_t = 30.0)]
    ready_timeout: f64,
    /// Start only these processes (comma-separated: bridge, torque, planner) and wait for the
    /// others to be live on other hosts: one launcher per host of a set spread over hosts.
    #[arg(long, value_delimiter = ',', value_parser = parse_role, value_name = "ROLES")]
    only: Vec<Role>,
}

fn parse_role(s: &str) -> Result<Role, String> {
    Role::from_name(s).ok_or_else(|| format!("unknown process `{s}` (bridge, torque or planner)"))
}

pub fn up(a: UpArgs, set: SetConfig) -> Result<()> {
    let mut set = a.conn.remote.one(set)?;
    if a.once && set.task.is_none() {
        bail!(
            "--once runs the set's task and stops, but {} has no [task] (add one, or run without \
             --once and send `tellegen move`)",
            a.conn
                .remote
                .config
                .as_ref()
                .map_or("the set".into(), |p| p.display().to_string())
        );
    }
    set.transport = a.conn.transport(&set)?;
    let exe = std::env::current_exe().context("locating the tellegen executable")?;
    // the children read the same file; the flags that changed the set are passed on
    let config_path = a.conn.remote.config.clone();
    let judged = set.clone();
    let launch = Launch {
        set,
        config_path,
        exe,
        roles: if a.only.is_empty() {
            Role::ALL.to_vec()
        } else {
            a.only
        },
        once: a.once,
        ready_timeout: Duration::from_secs_f64(a.ready_timeout),
        transport_override: a.conn.transport,
        run_dir: Some(RunDir::of(&judged.robot)?),
    };
    let outcome = serve(|stop| async { Ok(tellegen_launch::launcher::run(launch, stop).await?) })?;
    print!("{}", outcome.report(&judged));
    if !a.once {
        return Ok(());
    }
    let verdict = outcome.verdict(&judged);
    print!("{verdict}");
    let failed: Vec<&str> = verdict.failed().map(|c| c.name).collect();
    if !failed.is_empty() {
        bail!("the run failed: {}", failed.join(", "));
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct MoveArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Gripper goal `x,y` in mm (plane of motion).
    #[arg(long, value_parser = super::parse_list::<2>, allow_hyphen_values = true, conflicts_with = "joints")]
    to: Option<[f64; 2]>,
    /// Tool-point goal `x,y,z` in mm (world frame), any chain (damped least squares).
    #[arg(long, value_parser = super::parse_list::<3>, allow_hyphen_values = true, conflicts_with_all = ["to", "joints"])]
    point: Option<[f64; 3]>,
    /// With `--point`: the named frame of the model whose origin goes there (default: the tool
    /// frame); `tellegen frames --model FILE` lists them.
    #[arg(long, requires = "point", value_name = "NAME")]
    frame: Option<String>,
    /// Joint goal, comma-separated [rad or m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    joints: Option<Vec<f64>>,
    /// Task time, e.g. `2s`, `1500ms` or `2` (seconds).
    #[arg(long = "in", value_parser = parse_duration, default_value = "2s")]
    time: f64,
    /// Task id (default: milliseconds since the epoch).
    #[arg(long)]
    id: Option<u64>,
    /// Wait for the task's final status.
    #[arg(long)]
    wait: bool,
}

fn parse_duration(s: &str) -> Result<f64, String> {
    let (num, scale) = if let Some(v) = s.strip_suffix("ms") {
        (v, 1e-3)
    } else if let Some(v) = s.strip_suffix('s') {
        (v, 1.0)
    } else {
        (s, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|e| format!("`{s}` is not a duration: {e}"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("`{s}`: the task time must be positive"));
    }
    Ok(v * scale)
}

pub fn move_(a: MoveArgs, set: SetConfig) -> Result<()> {
    let (set, transport) = a.conn.remote(set, "cli")?;
    let task = match (a.to, a.point, a.joints) {
        (Some([x, y]), None, None) => Task::MoveTo {
            x: x * 1e-3,
            y: y * 1e-3,
            duration_s: a.time,
        },
        (None, Some(p), None) => Task::Reach {
            position: p.map(|v| v * 1e-3),
            duration_s: a.time,
            frame: a.frame,
        },
        (None, None, Some(q)) => Task::Joints {
            q,
            duration_s: a.time,
        },
        _ => bail!("give one of --to X,Y, --point X,Y,Z or --joints Q1,Q2,..."),
    };
    let id = a.id.unwrap_or_else(task_id_now);
    let robot = set.robot.clone();
    serve(|stop| async move {
        let client = Client::connect(&transport, robot).await?;
        let outcome = async {
            // a rejection's reason names the minimum feasible time where there is one
            let sent = client.send(id, task).await?;
            println!("task {id}: {:?}", sent.answer());
            if a.wait {
                println!("task {id}: {:?}", sent.outcome(stop).await?);
            }
            Ok::<_, tellegen_client::Error>(())
        }
        .await;
        client.close().await?;
        Ok(outcome?)
    })
}

#[derive(clap::Args, Debug)]
pub struct EStopArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
    /// Release the e-stop instead of engaging it.
    #[arg(long)]
    release: bool,
    /// Why (logged by the bridge).
    #[arg(long, default_value = "operator")]
    reason: String,
}

/// A task id no earlier command used: the Unix time in ms.
fn task_id_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_millis() as u64)
}

#[derive(clap::Args, Debug)]
pub struct RecoverArgs {
    #[command(flatten)]
    pub(crate) conn: Conn,
}

/// How long `recover` waits for the bridge's answer (it rewrites every servo's registers).
const RECOVER_WAIT: Duration = Duration::from_secs(10);
/// How long it gives the torque process to take up the planner's stop before the torque comes
/// back on: a few torque periods.
const RECOVER_SETTLE: Duration = Duration::from_millis(100);

/// Ask the bridge to recover without a restart; prints what it did. Fails when the bridge
/// refuses (the protective stop is engaged) or does not answer.
pub fn recover(a: RecoverArgs, set: SetConfig) -> Result<()> {
    let (set, transport) = a.conn.remote(set, "cli")?;
    let robot = set.robot.clone();
    serve(|_stop| async move {
        let node = Node::open(&transport, robot.clone(), Source::Cli, 0).await?;
        // the arm is to hold where it is, not chase a task's last setpoint once its torque is
        // back on: the planner stops first (its setpoint becomes the measured pose)
        let stop = TaskRequest {
            header: node.header(0),
            id: task_id_now(),
            task: Task::Stop,
        };
        match node
            .request::<TaskRequest, TaskStatus>(&keys::task(&robot), &stop, Duration::from_secs(2))
            .await
        {
            Ok(s) => println!("planner: stop: {:?}", s.state),
            Err(e) => println!(
                "planner: no answer to the stop ({e}): the torque process holds the pose it measured when setpoints stopped"
            ),
        }
        tokio::time::sleep(RECOVER_SETTLE).await;
        let req = RecoverRequest {
            header: node.header(0),
        };
        let reply = node
            .request::<RecoverRequest, RecoverReply>(&keys::recover(&robot), &req, RECOVER_WAIT)
            .await;
        node.close().await?;
        let reply = reply.map_err(|e| {
            anyhow::anyhow!(
                "no bridge of `{robot}` answered the recovery within {RECOVER_WAIT:?}: {e}"
            )
        })?;
        match reply.refused {
            Some(why) => bail!("the bridge refused to recover: {why}"),
            None => {
                println!("recovered: {}", reply.report);
                Ok(())
            }
        }
    })
}

/// How long `estop` waits for each servo's status after the bridge confirmed the stop: its
/// round robin reads one servo every 50 cycles (0.3 s per servo with three at 500 Hz, 1.5 s at
/// the serial cell's 100 Hz).
const STOP_READ_BACK: Duration = Duration::from_secs(3);

/// The servos of `set`, once each one's status published after the bridge confirmed the stop
/// shows its torque off, as read back from its Torque Control register (none on the ideal
/// bus); an error naming a servo that reads its torque on, or that sent no status.
async fn read_back_stop(node: &Node, set: &SetConfig) -> Result<Vec<u8>> {
    if set.bridge.bus == tellegen_servo_bridge::Bus::Ideal {
        return Ok(Vec::new());
    }
    let ids: Vec<u8> = set
        .bridge
        .joints(set.model.nv())
        .iter()
        .map(|j| j.id)
        .collect();
    let mut statuses = Vec::with_capacity(ids.len());
    for id in &ids {
        statuses.push(
            node.subscriber(&keys::servo_status(&set.robot, *id))
                .await?,
        );
    }
    let deadline = tokio::time::Instant::now() + STOP_READ_BACK;
    for (id, status) in ids.iter().zip(&statuses) {
        let s = tokio::time::timeout_at(deadline, status.recv())
            .await
            .map_err(|_| {
                anyhow::anyhow!(
                    "the bridge reports the stop, but servo {id} sent no status within \
                     {STOP_READ_BACK:?}: its Torque Control was not read back"
                )
            })??;
        if s.torque_on {
            bail!(
                "the bridge reports the stop, but servo {id} reads its torque on (Torque \
                 Control read back): the stop is not in effect there"
            );
        }
    }
    Ok(ids)
}

/// Engage (or release) the e-stop: the bridge brakes until it is released. Succeeds only once
/// the bridge's actuator state shows it and, engaging, every servo's status reads its torque off
/// ([`read_back_stop`]), so an e-stop that was refused (the access control), lost, or not kept by
/// a servo is an error, not a silent success.
pub fn estop(a: EStopArgs, set: SetConfig) -> Result<()> {
    let (set, transport) = a.conn.remote(set, "cli")?;
    let robot = set.robot.clone();
    let what = if a.release { "released" } else { "engaged" };
    serve(|_stop| async move {
        let client = Client::connect(&transport, robot.clone()).await?;
        let confirmed = client.estop(!a.release, &a.reason).await;
        // a stop is what the servos do: read back from their Torque Control registers
        let read_back = match (&confirmed, a.release) {
            (Ok(_), false) => Some(read_back_stop(client.node(), &set).await),
            _ => None,
        };
        client.close().await?;
        match confirmed {
            Ok(s) => {
                // kept on this host as well as by the launchers, so that a process restarted
                // from now on starts as the bridge now is
                RunDir::of(&robot)?.set_stop((!a.release).then_some(a.reason.as_str()))?;
                let doing = s.safe.as_deref().unwrap_or("following commands");
                println!("e-stop {what} ({}): the bridge reports {doing}", a.reason);
                match read_back {
                    Some(Ok(ids)) if ids.is_empty() => {
                        println!("the ideal bus has no servos to read the stop back from")
                    }
                    Some(Ok(ids)) => println!(
                        "servo(s) {} read back torque off (Torque Control)",
                        ids.iter().map(u8::to_string).collect::<Vec<_>>().join(", ")
                    ),
                    Some(Err(e)) => return Err(e),
                    None => {}
                }
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    })
}
