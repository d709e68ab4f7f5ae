//! Connection settings shared by every process (the launcher's TOML and the CLI flags map here).

use serde::Deserialize;

use crate::{Error, Result};

/// Zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Peer to peer with explicit endpoints (default).
    #[default]
    Peer,
    /// Through a router.
    Client,
    /// A router (for `tellegen router` and in-process test routers).
    Router,
}

/// How the control-loop topics (joint state, setpoint, torque command) travel between processes
/// on one host. Every message is published on Zenoh as well, for remote monitors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Local {
    /// Zenoh only.
    Zenoh,
    /// Subscribers of control-loop topics read iceoryx2 shared memory only (every peer must be on
    /// this host).
    Iceoryx2,
    /// Subscribers read both and take whichever copy arrives first: shared memory from co-located
    /// peers, Zenoh from remote ones (default).
    #[default]
    Auto,
}

impl Local {
    pub fn as_str(&self) -> &'static str {
        match self {
            Local::Zenoh => "zenoh",
            Local::Iceoryx2 => "iceoryx2",
            Local::Auto => "auto",
        }
    }
}

impl std::str::FromStr for Local {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "zenoh" => Ok(Local::Zenoh),
            "iceoryx2" => Ok(Local::Iceoryx2),
            "auto" => Ok(Local::Auto),
            other => Err(format!(
                "unknown transport `{other}` (expected zenoh, iceoryx2 or auto)"
            )),
        }
    }
}

/// Everything a process needs to join the others.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransportConfig {
    #[serde(default)]
    pub local: Local,
    #[serde(default)]
    pub zenoh: ZenohConfig,
}

impl TransportConfig {
    /// Zenoh only, a loopback peer (see [`ZenohConfig::peer`]).
    pub fn peer(listen: &str, connect: &[String]) -> Self {
        TransportConfig {
            local: Local::Zenoh,
            zenoh: ZenohConfig::peer(listen, connect),
        }
    }

    pub fn with_local(mut self, local: Local) -> Self {
        self.local = local;
        self
    }
}

/// Where a session listens and what it connects to.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohConfig {
    #[serde(default)]
    pub mode: Mode,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:0` (never every interface by default).
    #[serde(default)]
    pub listen: Vec<String>,
    /// Multicast scouting (off unless asked: tests and servers stay on loopback).
    #[serde(default)]
    pub multicast_scouting: bool,
}

impl ZenohConfig {
    /// A peer listening on `listen` and connecting to `connect`, loopback only.
    pub fn peer(listen: &str, connect: &[String]) -> Self {
        ZenohConfig {
            mode: Mode::Peer,
            connect: connect.to_vec(),
            listen: vec![listen.to_owned()],
            multicast_scouting: false,
        }
    }

    /// The zenoh configuration.
    pub fn to_zenoh(&self) -> Result<zenoh::Config> {
        for e in self.connect.iter().chain(&self.listen) {
            check_endpoint(e)?;
        }
        let mut c = zenoh::Config::default();
        let mode = match self.mode {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        };
        let set = |c: &mut zenoh::Config, key: &str, value: serde_json::Value| {
            c.insert_json5(key, &value.to_string())
                .map_err(|e| Error::Config(format!("{key}: {e}")))
        };
        set(&mut c, "mode", serde_json::json!(mode))?;
        set(&mut c, "connect/endpoints", serde_json::json!(self.connect))?;
        set(&mut c, "listen/endpoints", serde_json::json!(self.listen))?;
        set(
            &mut c,
            "scouting/multicast/enabled",
            serde_json::json!(self.multicast_scouting),
        )?;
        Ok(c)
    }
}

/// Endpoints this build can use: `tcp/<host>:<port>` and `unixsock-stream/<path>`.
fn check_endpoint(e: &str) -> Result<()> {
    let bad = |why: &str| Err(Error::Config(format!("endpoint `{e}`: {why}")));
    e.parse::<zenoh::config::EndPoint>()
        .map_err(|err| Error::Config(format!("endpoint `{e}`: {err}")))?;
    let (proto, addr) = e.split_once('/').unwrap_or((e, ""));
    let addr = addr.split('#').next().unwrap_or_default();
    match proto {
        "tcp" => match addr.rsplit_once(':') {
            Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(()),
            _ => bad("expected tcp/<host>:<port>"),
        },
        "unixsock-stream" if !addr.is_empty() => Ok(()),
        "unixsock-stream" => bad("expected unixsock-stream/<path>"),
        other => bad(&format!(
            "protocol `{other}` is not built in (tcp, unixsock-stream)"
        )),
    }
}

/// `tcp/127.0.0.1:<port>` with a port that was free a moment ago (the launcher and the tests hand
/// such endpoints to the processes they start; Zenoh's own ephemeral ports cannot be read back
/// without its unstable API).
pub fn free_tcp_endpoint() -> std::io::Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}
