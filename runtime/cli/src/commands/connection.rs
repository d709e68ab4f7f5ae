//! How every command reaches a set: the connection flags (`Remote`, `Conn`) a client and a
//! process of the set share, and `serve`, the runtime a command runs in until Ctrl-C or
//! SIGTERM.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use tellegen_launch::SetConfig;
use tellegen_transport::{Local, RobotId, RunDir, TransportConfig};

/// How a client finds a running set: its set file and the endpoints to connect to.
#[derive(clap::Args, Debug, Clone)]
pub struct Remote {
    /// Set file (TOML; see configs/sim.toml). Default: the embedded simulated set.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Zenoh endpoint to connect to (repeatable), added to the set file's.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// The identity presented on the set's TLS links, i.e. the certificate `<tls.dir>/NAME.pem`
    /// (default: the command's role: bridge, torque, planner, launcher, monitor, mirror, replay
    /// or cli).
    #[arg(long, value_name = "NAME")]
    pub identity: Option<String>,
    /// The robot, in place of the set file's `robot` (one set file for several arms); the
    /// planner takes it more than once and drives each of them.
    #[arg(long = "robot", value_name = "ID", value_parser = parse_robot)]
    pub robots: Vec<RobotId>,
}

fn parse_robot(s: &str) -> Result<RobotId, String> {
    RobotId::new(s).map_err(|e| e.to_string())
}

impl Remote {
    /// The set, for its one robot (`--robot` in place of the file's).
    pub(crate) fn one(&self, set: SetConfig) -> Result<SetConfig> {
        let mut sets = self.sets(set);
        match sets.pop() {
            Some(one) if sets.is_empty() => Ok(one),
            _ => bail!("--robot given more than once: only the planner drives several robots"),
        }
    }

    /// The set once per robot of `--robot` (the set file's own robot without it).
    pub(crate) fn sets(&self, set: SetConfig) -> Vec<SetConfig> {
        if self.robots.is_empty() {
            return vec![set];
        }
        self.robots
            .iter()
            .map(|r| SetConfig {
                robot: r.clone(),
                ..set.clone()
            })
            .collect()
    }

    /// For a command-line client of a running set in `role` (its default identity): the set
    /// and a Zenoh-only transport that connects to it.
    pub(crate) fn client(
        &self,
        set: SetConfig,
        role: &str,
    ) -> Result<(SetConfig, TransportConfig)> {
        self.client_listening(set, &[], role)
    }

    /// [`Remote::client`], also listening on `listen` (then `--connect` may be left out: others
    /// connect to it).
    fn client_listening(
        &self,
        set: SetConfig,
        listen: &[String],
        role: &str,
    ) -> Result<(SetConfig, TransportConfig)> {
        let set = self.one(set)?;
        let mut transport = set.transport.clone();
        transport.zenoh.identity = Some(self.identity.as_deref().unwrap_or(role).to_owned());
        // where the set file has the set listen, a client connects (unless told where)
        let set_listen = std::mem::replace(&mut transport.zenoh.listen, listen.to_vec());
        if self.connect.is_empty() {
            transport.zenoh.connect.extend(set_listen);
        } else {
            transport.zenoh.connect.extend(self.connect.iter().cloned());
        }
        transport.local = Local::Zenoh;
        if transport.zenoh.connect.is_empty() && transport.zenoh.listen.is_empty() {
            // the set of this robot running on this host, if one is
            let dir = RunDir::of(&set.robot)?;
            match dir.endpoint()? {
                Some(ep) => transport.zenoh.connect.push(ep),
                None => bail!(
                    "no set of robot `{}` is running on this host (no endpoint in {}): give \
                     --connect ENDPOINT (`tellegen up` prints it)",
                    set.robot,
                    dir.path().display()
                ),
            }
        }
        for ep in &transport.zenoh.connect {
            tellegen_client::reach(ep)?;
        }
        Ok((set, transport))
    }
}

/// Connection flags shared by every process (zenoh examples style).
#[derive(clap::Args, Debug, Clone)]
pub struct Conn {
    #[command(flatten)]
    pub remote: Remote,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Control-loop transport: zenoh, iceoryx2 or auto (overrides the set file).
    #[arg(long, value_name = "TRANSPORT")]
    pub transport: Option<Local>,
}

impl Conn {
    /// The set file given, if any (`main` reads it).
    pub(crate) fn config(&self) -> Option<&std::path::Path> {
        self.remote.config.as_deref()
    }

    /// A client of a running set in `role` ([`Remote::client`]) that also listens where
    /// `--listen` says.
    pub(crate) fn remote(
        &self,
        set: SetConfig,
        role: &str,
    ) -> Result<(SetConfig, TransportConfig)> {
        self.remote.client_listening(set, &self.listen, role)
    }

    /// The transport of a process of the set (a role) in the set's runtime directory `dir`: the
    /// set's shared-memory scope, whose dead processes' leftovers this process removes unless
    /// its launcher does (`launched`).
    pub(crate) fn process_transport(
        &self,
        set: &SetConfig,
        dir: &RunDir,
        launched: bool,
    ) -> Result<TransportConfig> {
        let mut t = self.transport(set)?;
        t.shm = Some(dir.shm_scope(!launched)?);
        Ok(t)
    }

    /// The set's transport with the flags applied.
    pub(crate) fn transport(&self, set: &SetConfig) -> Result<TransportConfig> {
        let mut t = set.transport.clone();
        if let Some(l) = self.transport {
            t.local = set.control_loop_override(l)?;
        }
        if !self.listen.is_empty() {
            t.zenoh.listen = self.listen.clone();
        }
        t.zenoh.connect.extend(self.remote.connect.iter().cloned());
        // else the process's role (`Node::open`)
        t.zenoh.identity = self.remote.identity.clone();
        Ok(t)
    }
}

/// A multi-threaded runtime (zenoh needs one) running `f` until Ctrl-C or SIGTERM.
pub(crate) fn serve<F, T>(
    f: impl FnOnce(std::pin::Pin<Box<dyn Future<Output = ()> + Send>>) -> F,
) -> Result<T>
where
    F: Future<Output = Result<T>>,
{
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    rt.block_on(async {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .context("installing the SIGTERM handler")?;
        let shutdown = Box::pin(async move {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        });
        f(shutdown).await
    })
}
