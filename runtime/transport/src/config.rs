//! Connection settings shared by every process (the launcher's TOML and the CLI flags map here).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::local::ShmScope;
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
    /// Its name in a set file (`zenoh`, `iceoryx2`, `auto`).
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
    /// `transport`: how the control-loop topics travel between processes of one host.
    #[serde(default)]
    pub local: Local,
    /// `[zenoh]`: the session every process opens.
    #[serde(default)]
    pub zenoh: ZenohConfig,
    /// Where the control loop's shared memory lives (the set's scope in its runtime directory);
    /// `None`: iceoryx2's host-wide defaults. Not read from the set file: the process sets it.
    #[serde(skip)]
    pub shm: Option<ShmScope>,
}

impl TransportConfig {
    /// Zenoh only, a loopback peer (see [`ZenohConfig::peer`]).
    pub fn peer(listen: &str, connect: &[String]) -> Self {
        TransportConfig {
            local: Local::Zenoh,
            zenoh: ZenohConfig::peer(listen, connect),
            shm: None,
        }
    }

    /// The same, the control-loop topics carried by `local`.
    pub fn with_local(mut self, local: Local) -> Self {
        self.local = local;
        self
    }
}

/// Where a session listens and what it connects to, and how it proves who it is.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohConfig {
    /// Peer, client (of routers) or router.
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
    /// TLS links, each process presenting the certificate of its identity (`[zenoh.tls]`).
    #[serde(default)]
    pub tls: Option<TlsConfig>,
    /// A Zenoh access-control file: JSON5, one key `access_control` holding Zenoh's ACL object
    /// (rules, subjects, policies), enforced by every process of the set on what it receives and
    /// sends. With TLS its subjects can be certificate common names, i.e. identities.
    #[serde(default)]
    pub access_control: Option<PathBuf>,
    /// The identity this process presents: the certificate `<tls.dir>/<identity>.pem`. Not read
    /// from the set file: each process sets it (by default its role, see `Node::open`).
    #[serde(skip)]
    pub identity: Option<String>,
}

/// `[zenoh.tls]`: the cell's certificates (`tellegen certs` makes them).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// Directory of PEM files: `ca.pem`, the cell's certificate authority, and for each identity
    /// `<identity>.pem` (its certificate, common name = the identity) and `<identity>.key`.
    pub dir: PathBuf,
    /// Mutual TLS: a listener also checks the certificate of whoever connects (default true; the
    /// access control needs it to know who a connecting process is).
    #[serde(default = "yes")]
    pub mutual: bool,
    /// Check that a listener's certificate names the host it was reached at (default true; the
    /// certificates must then carry the hosts' names or addresses, `tellegen certs --host`).
    #[serde(default = "yes")]
    pub verify_name: bool,
}

fn yes() -> bool {
    true
}

impl TlsConfig {
    /// The files of `identity`: (certificate, private key).
    pub fn identity_files(&self, identity: &str) -> (PathBuf, PathBuf) {
        crate::pki::identity_files(&self.dir, identity)
    }

    /// The certificate authority's certificate.
    pub fn ca_file(&self) -> PathBuf {
        crate::pki::authority_files(&self.dir).0
    }
}

impl ZenohConfig {
    /// A peer listening on `listen` and connecting to `connect`, loopback only.
    pub fn peer(listen: &str, connect: &[String]) -> Self {
        ZenohConfig {
            mode: Mode::Peer,
            connect: connect.to_vec(),
            listen: vec![listen.to_owned()],
            ..ZenohConfig::default()
        }
    }

    /// The same, presenting `identity` (when the links are TLS).
    pub fn with_identity(mut self, identity: &str) -> Self {
        self.identity = Some(identity.to_owned());
        self
    }

    /// Relative paths (`tls.dir`, `access_control`) made relative to `dir`, the set file's.
    pub fn resolve_paths(&mut self, dir: &Path) {
        if let Some(t) = &mut self.tls {
            t.dir = dir.join(&t.dir);
        }
        if let Some(a) = &mut self.access_control {
            *a = dir.join(&*a);
        }
    }

    /// Check what can be checked without knowing the process: endpoints, the certificate
    /// authority and the access-control file (a set file is checked so when it is read).
    pub fn check(&self) -> Result<()> {
        self.build(false).map(drop)
    }

    /// The zenoh configuration of this process.
    pub fn to_zenoh(&self) -> Result<zenoh::Config> {
        self.build(true)
    }

    /// Whether every endpoint this session listens on and connects to is a Unix socket: its
    /// peers are on this host.
    fn meets_on_unix_sockets(&self) -> bool {
        let mut endpoints = self.connect.iter().chain(&self.listen).peekable();
        endpoints.peek().is_some() && endpoints.all(|e| e.starts_with("unixsock-stream/"))
    }

    fn build(&self, for_process: bool) -> Result<zenoh::Config> {
        for e in self.connect.iter().chain(&self.listen) {
            check_endpoint(e, self.tls.is_some())?;
        }
        if self.mode == Mode::Client {
            if !self.listen.is_empty() {
                return Err(Error::ClientListens {
                    listen: self.listen.clone(),
                });
            }
            if self.connect.is_empty() {
                return Err(Error::ClientAlone);
            }
        }
        let mut c = zenoh::Config::default();
        let mode = match self.mode {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        };
        set(&mut c, "mode", serde_json::json!(mode))?;
        set(&mut c, "connect/endpoints", serde_json::json!(self.connect))?;
        set(&mut c, "listen/endpoints", serde_json::json!(self.listen))?;
        set(
            &mut c,
            "scouting/multicast/enabled",
            serde_json::json!(self.multicast_scouting),
        )?;
        if self.mode == Mode::Peer && self.meets_on_unix_sockets() {
            // A peer of a set on this host connects to its hub once, in `open` itself, and
            // `open` fails if it cannot (the hub is live before any process of the set starts;
            // a client checks the socket first).
            // Zenoh 1.10.2 connects a configured endpoint in the background otherwise, and its
            // start conditions then race: the hub's declarations, handled before the connector
            // has recorded the hub's id, leave the connector's entry unmet, and `open` waits its
            // whole scouting delay (500 ms) and warns "Scouting delay elapsed before start
            // conditions are met" (README: "A good run of the first command").
            set(
                &mut c,
                "connect/timeout_ms",
                serde_json::json!({ "peer": 0 }),
            )?;
            set(
                &mut c,
                "connect/exit_on_failure",
                serde_json::json!({ "peer": true }),
            )?;
        }
        if let Some(file) = &self.access_control {
            set(&mut c, "access_control", read_access_control(file)?)?;
        }
        if let Some(tls) = &self.tls {
            let readable = |what: &str, f: &Path| {
                std::fs::File::open(f)
                    .map(drop)
                    .map_err(|error| Error::TlsFile {
                        what: what.to_owned(),
                        file: f.to_owned(),
                        dir: tls.dir.clone(),
                        error,
                    })
            };
            let ca = tls.ca_file();
            readable("the certificate authority", &ca)?;
            let identity = match (&self.identity, for_process) {
                (Some(i), _) => {
                    crate::pki::check_identity(i)?;
                    i.as_str()
                }
                (None, false) => return Ok(c),
                (None, true) => {
                    return Err(Error::NoIdentity);
                }
            };
            let (cert, key) = tls.identity_files(identity);
            readable(&format!("the certificate of identity `{identity}`"), &cert)?;
            readable(&format!("the private key of identity `{identity}`"), &key)?;
            let path = |f: &Path| serde_json::json!(f.to_string_lossy());
            let base = "transport/link/tls";
            set(&mut c, &format!("{base}/root_ca_certificate"), path(&ca))?;
            for side in ["listen", "connect"] {
                set(&mut c, &format!("{base}/{side}_certificate"), path(&cert))?;
                set(&mut c, &format!("{base}/{side}_private_key"), path(&key))?;
            }
            set(
                &mut c,
                &format!("{base}/enable_mtls"),
                serde_json::json!(tls.mutual),
            )?;
            set(
                &mut c,
                &format!("{base}/verify_name_on_connect"),
                serde_json::json!(tls.verify_name),
            )?;
        }
        Ok(c)
    }
}

fn set(c: &mut zenoh::Config, key: &str, value: serde_json::Value) -> Result<()> {
    c.insert_json5(key, &value.to_string())
        .map_err(|error| Error::ZenohKey {
            key: key.to_owned(),
            error,
        })
}

/// The `access_control` object of an access-control file.
fn read_access_control(file: &Path) -> Result<serde_json::Value> {
    let bad = |why: String| Error::AccessControl {
        file: file.to_owned(),
        why,
    };
    let text = std::fs::read_to_string(file).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value = json5::from_str(&text).map_err(|e| bad(e.to_string()))?;
    match value {
        serde_json::Value::Object(mut top) => {
            let acl = top
                .remove("access_control")
                .ok_or_else(|| bad("no `access_control` object".into()))?;
            if let Some(other) = top.keys().next() {
                return Err(bad(format!(
                    "`{other}`: only `access_control` is read from this file"
                )));
            }
            Ok(acl)
        }
        _ => Err(bad(
            "expected an object with the key `access_control`".into()
        )),
    }
}

/// Endpoints this build can use: `tcp/<host>:<port>`, `unixsock-stream/<path>` and, with
/// `[zenoh.tls]`, `quic/<host>:<port>` or `tls/<host>:<port>` only (a secured set has no plain
/// links). QUIC is the secured link to use: Zenoh 1.10's TLS link reads and writes one rustls
/// stream from two threads at once (zenoh #2557) and was seen to abort a process under load.
fn check_endpoint(e: &str, tls: bool) -> Result<()> {
    let bad = |why: &str| {
        Err(Error::Endpoint {
            endpoint: e.to_owned(),
            why: why.to_owned(),
        })
    };
    if let Err(err) = e.parse::<zenoh::config::EndPoint>() {
        return bad(&err.to_string());
    }
    let (proto, addr) = e.split_once('/').unwrap_or((e, ""));
    let addr = addr.split('#').next().unwrap_or_default();
    match proto {
        "tcp" | "unixsock-stream" if tls => bad(
            "the set's links are secured (`[zenoh.tls]`): expected quic/<host>:<port> or tls/<host>:<port>",
        ),
        "tls" | "quic" if !tls => bad(&format!(
            "a {proto}/ endpoint needs `[zenoh.tls]` (the cell's certificates)"
        )),
        "tcp" | "tls" | "quic" => match addr.rsplit_once(':') {
            Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(()),
            _ => bad(&format!("expected {proto}/<host>:<port>")),
        },
        "unixsock-stream" if !addr.is_empty() => Ok(()),
        "unixsock-stream" => bad("expected unixsock-stream/<path>"),
        other => bad(&format!(
            "protocol `{other}` is not built in (tcp, quic, tls, unixsock-stream)"
        )),
    }
}

/// A socket path beside `path` that no file holds, `<pid>-<n>.sock`.
fn free_socket_like(path: &str) -> std::io::Result<String> {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let dir = std::path::Path::new(path.split('#').next().unwrap_or_default())
        .parent()
        .filter(|d| d.is_dir())
        .ok_or_else(|| std::io::Error::other(format!("`{path}` is not in a directory")))?;
    loop {
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let p = dir.join(format!("{}-{n}.sock", std::process::id()));
        if !p.exists() {
            return Ok(format!("unixsock-stream/{}", p.display()));
        }
    }
}

/// `tcp/127.0.0.1:<port>` with a port that was free a moment ago (the launcher and the tests hand
/// such endpoints to the processes they start; Zenoh's own ephemeral ports cannot be read back
/// without its unstable API).
pub fn free_tcp_endpoint() -> std::io::Result<String> {
    free_endpoint_like("tcp/")
}

/// The same in the protocol of `like` (`quic/...` and `tls/...` give their own, anything else
/// tcp; a quic port is a free UDP port) and on its host (loopback if it names none): a
/// launcher's processes listen like its hub, secured in a secured set and at the host's address
/// where the hub is reachable from other hosts. A `unixsock-stream/DIR/NAME` gives a socket path
/// in `DIR` that no file holds, unique to this process (`<pid>-<n>.sock`).
pub fn free_endpoint_like(like: &str) -> std::io::Result<String> {
    let (proto, addr) = like.split_once('/').unwrap_or((like, ""));
    if proto == "unixsock-stream" {
        return free_socket_like(addr);
    }
    let host = addr
        .split('#')
        .next()
        .and_then(|a| a.rsplit_once(':'))
        .map(|(h, _)| h)
        .filter(|h| !h.is_empty())
        .unwrap_or("127.0.0.1");
    let at = format!("{host}:0");
    let (proto, port) = match proto {
        "quic" => ("quic", std::net::UdpSocket::bind(at)?.local_addr()?.port()),
        "tls" => ("tls", std::net::TcpListener::bind(at)?.local_addr()?.port()),
        _ => ("tcp", std::net::TcpListener::bind(at)?.local_addr()?.port()),
    };
    Ok(format!("{proto}/{host}:{port}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bad setting is an error a caller can match, carrying what was wrong, and its message
    /// names it as the set file has it.
    #[test]
    fn a_bad_setting_is_a_variant_naming_what_was_wrong() {
        let listen = vec!["tcp/127.0.0.1:7447".to_owned()];
        let client = ZenohConfig {
            mode: Mode::Client,
            connect: vec!["tcp/127.0.0.1:7448".to_owned()],
            listen: listen.clone(),
            ..ZenohConfig::default()
        };
        match client.check() {
            Err(Error::ClientListens { listen: l }) => assert_eq!(l, listen),
            other => panic!("{other:?}"),
        }
        let secured_only = ZenohConfig::peer("quic/127.0.0.1:7447", &[]);
        let e = secured_only.check().unwrap_err();
        assert!(
            e.to_string()
                .starts_with("zenoh configuration: endpoint `quic/127.0.0.1:7447`: "),
            "{e}"
        );
        match e {
            Error::Endpoint { endpoint, why } => {
                assert_eq!(endpoint, "quic/127.0.0.1:7447");
                assert!(why.contains("[zenoh.tls]"), "{why}");
            }
            other => panic!("{other:?}"),
        }
        match crate::pki::check_identity("Torque Process") {
            Err(Error::Identity(i)) => assert_eq!(i, "Torque Process"),
            other => panic!("{other:?}"),
        }
    }
}
