#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

pub mod hosts;
pub mod impair;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Whether `python3` can import `module`, a Python package a test uses as an independent
/// client or reader (not a Rust dependency: the README's bare machine may lack it). When it
/// cannot, this prints `SKIPPED: ...` with the package to install and returns false, and the
/// test leaves that check out; with `TELLEGEN_REQUIRE_PYTHON` set (CI, which installs the
/// packages) it fails instead.
pub fn python_has(module: &str, package: &str) -> bool {
    let found = Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|out| out.status.success());
    if !found {
        let why = format!("python3 cannot import `{module}` (pip install {package})");
        assert!(
            std::env::var_os("TELLEGEN_REQUIRE_PYTHON").is_none(),
            "TELLEGEN_REQUIRE_PYTHON is set but {why}"
        );
        eprintln!("SKIPPED: {why}; the check that needs it did not run");
    }
    found
}

/// Runs the Python script `script` (a path from the repository's root) with `args`, as an
/// independent client or reader, and reads the one JSON value it prints; a failing script
/// fails the test with its standard error.
pub fn python_json(script: &str, args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(root().join(script))
        .args(args)
        .output()
        .expect("python3 starts");
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{script} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// A binary under test.
#[derive(Debug, Clone)]
pub struct Binary {
    path: PathBuf,
}

impl Binary {
    /// The binary at `path` (a test's `env!("CARGO_BIN_EXE_tellegen")`).
    pub fn new(path: &str) -> Self {
        Binary {
            path: PathBuf::from(path),
        }
    }

    /// Its path, as given.
    pub fn path(&self) -> &str {
        self.path.to_str().expect("a UTF-8 path")
    }

    /// Run with `args` from the repository root (any exit status).
    pub fn run(&self, args: &[&str]) -> Output {
        Command::new(&self.path)
            .args(args)
            .current_dir(root())
            .output()
            .unwrap_or_else(|e| panic!("spawning {}: {e}", self.path.display()))
    }

    /// Run and require success; panics with every log line otherwise.
    pub fn run_ok(&self, args: &[&str]) -> Output {
        let out = self.run(args);
        assert!(out.status.success(), "{}", describe(args, &out));
        out
    }
}

/// The command, its status, stdout and stderr, for failure messages.
pub fn describe(args: &[&str], out: &Output) -> String {
    format!(
        "{}\nstatus: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A running binary whose stdout and stderr lines are collected as they come; killed when
/// dropped. [`Running::fail`] panics with everything it wrote.
#[derive(Debug)]
pub struct Running {
    what: String,
    child: std::process::Child,
    /// Its stdin, when started to be talked to ([`Binary::spawn_talking`]).
    stdin: Option<std::process::ChildStdin>,
    lines: std::sync::mpsc::Receiver<String>,
    log: Vec<String>,
}

impl Binary {
    /// Start with `args` from the repository root.
    pub fn spawn(&self, args: &[&str]) -> Running {
        let mut c = Command::new(&self.path);
        c.args(args);
        Running::start(c, &args.join(" "))
    }

    /// [`Binary::spawn`] with its stdin to write to ([`Running::say`]).
    pub fn spawn_talking(&self, args: &[&str]) -> Running {
        let mut c = Command::new(&self.path);
        c.args(args).stdin(std::process::Stdio::piped());
        Running::started(c, &args.join(" "))
    }
}

impl Running {
    /// Start `cmd` from the repository root, collecting its lines; `what` names it in failures.
    pub fn start(mut cmd: Command, what: &str) -> Running {
        cmd.stdin(std::process::Stdio::null());
        Running::started(cmd, what)
    }

    /// [`Running::start`] with `cmd`'s stdin as set.
    fn started(mut cmd: Command, what: &str) -> Running {
        use std::io::BufRead;
        let mut child = cmd
            .current_dir(root())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {what}: {e}"));
        let (tx, lines) = std::sync::mpsc::channel();
        let out: Vec<Box<dyn std::io::Read + Send>> = vec![
            Box::new(child.stdout.take().expect("piped stdout")),
            Box::new(child.stderr.take().expect("piped stderr")),
        ];
        for stream in out {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in std::io::BufReader::new(stream)
                    .lines()
                    .map_while(Result::ok)
                {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Running {
            what: what.to_owned(),
            stdin: child.stdin.take(),
            child,
            lines,
            log: Vec::new(),
        }
    }
}

/// The process id in a launcher's `started role="ROLE" pid=N` line, if `line` is one for `role`.
pub fn started_pid(line: &str, role: &str) -> Option<u32> {
    if !(line.contains(" started ") && line.contains(&format!("role=\"{role}\""))) {
        return None;
    }
    line.rsplit("pid=").next()?.trim().parse().ok()
}

impl Running {
    /// Wait up to 30 s for the launcher to start `role`; the process id it started.
    pub fn wait_started(&mut self, role: &str) -> u32 {
        let line = self.wait_for(std::time::Duration::from_secs(30), |l| {
            started_pid(l, role).is_some()
        });
        started_pid(&line, role).expect("the line matched")
    }

    /// Panic with the command and every line it wrote.
    pub fn fail(&mut self, why: &str) -> ! {
        let _ = self.child.kill();
        while let Ok(l) = self
            .lines
            .recv_timeout(std::time::Duration::from_millis(200))
        {
            self.log.push(l);
        }
        panic!(
            "{why}\ncommand: {}\n--- output ---\n{}",
            self.what,
            self.log.join("\n")
        );
    }

    /// Every line written so far (for failure messages that name several processes).
    pub fn log_so_far(&mut self) -> String {
        while let Ok(l) = self.lines.try_recv() {
            self.log.push(l);
        }
        format!("command: {}\n{}", self.what, self.log.join("\n"))
    }

    /// The process id (to signal it).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Write `line` and a newline to its stdin (started with [`Binary::spawn_talking`]).
    pub fn say(&mut self, line: &str) {
        use std::io::Write;
        let Some(stdin) = self.stdin.as_mut() else {
            self.fail("said something to a process started without a stdin to write to")
        };
        if let Err(e) = writeln!(stdin, "{line}").and_then(|_| stdin.flush()) {
            self.fail(&format!("writing `{line}` to its stdin: {e}"));
        }
    }

    /// Wait up to `timeout` for a line satisfying `pred`; returns it.
    pub fn wait_for(
        &mut self,
        timeout: std::time::Duration,
        pred: impl Fn(&str) -> bool,
    ) -> String {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.log.push(l.clone());
                    if pred(&l) {
                        return l;
                    }
                }
                Err(_) => self.fail(&format!("no expected line within {timeout:?}")),
            }
        }
    }

    /// Wait up to `timeout` for the exit; returns the status and every line.
    pub fn finish(&mut self, timeout: std::time::Duration) -> (std::process::ExitStatus, String) {
        self.try_finish(timeout)
            .unwrap_or_else(|| self.fail(&format!("did not exit within {timeout:?}")))
    }

    /// [`Running::finish`], or `None` if it has not exited within `timeout` (it runs on; the
    /// caller can show other processes' logs before failing).
    pub fn try_finish(
        &mut self,
        timeout: std::time::Duration,
    ) -> Option<(std::process::ExitStatus, String)> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            while let Ok(l) = self.lines.try_recv() {
                self.log.push(l);
            }
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    while let Ok(l) = self
                        .lines
                        .recv_timeout(std::time::Duration::from_millis(200))
                    {
                        self.log.push(l);
                    }
                    return Some((status, self.log.join("\n")));
                }
                Ok(None) if std::time::Instant::now() < deadline => {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                _ => return None,
            }
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Sends `sig` (`-INT`, `-TERM`, `-KILL` or `-9`, `-STOP`, `-CONT`) to `pid`, by the system call itself (no
/// `kill` process to wait for: a test times what follows from this instant).
pub fn signal(pid: u32, sig: &str) {
    use nix::sys::signal::Signal;
    let signal = match sig {
        "-INT" => Signal::SIGINT,
        "-TERM" => Signal::SIGTERM,
        "-KILL" | "-9" => Signal::SIGKILL,
        "-STOP" => Signal::SIGSTOP,
        "-CONT" => Signal::SIGCONT,
        other => panic!("signal {other}: use -INT, -TERM, -KILL or -9, -STOP, -CONT"),
    };
    let pid = nix::unistd::Pid::from_raw(i32::try_from(pid).expect("a pid"));
    nix::sys::signal::kill(pid, signal).unwrap_or_else(|e| panic!("kill {sig} {pid}: {e}"));
}

/// A fresh directory under the system's temporary one, for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tellegen-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("creating a temporary directory");
    dir
}

/// The set file text of the paper's case study (A to B in 2 s) for `robot` on `transport`
/// (`zenoh`, `iceoryx2`, `auto`). Concurrent tests need robot ids of their own: iceoryx2 services
/// are host-wide.
pub fn case_study_toml(robot: &str, transport: &str) -> String {
    format!(
        "robot = \"{robot}\"\ntransport = \"{transport}\"\n[task]\nstart = [233.0, -172.0]\nto = [269.0, 155.0]\ntime_s = 2.0\n"
    )
}

/// [`case_study_toml`] on the default transport (`auto`), written to `dir`; returns its path.
pub fn case_study_set(dir: &Path, robot: &str) -> String {
    let path = dir.join("set.toml");
    std::fs::write(&path, case_study_toml(robot, "auto")).expect("writing the set file");
    path.to_str().expect("a UTF-8 path").to_owned()
}

/// A loopback TCP port that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("binding a loopback port")
        .port()
}

/// Nanoseconds since the Unix epoch (the simulated bus logs its events on this clock too).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// A servo's torque going off, from the bridge's log of the simulated bus (`sim bus: servo N
/// torque brake at bus time T s (unix_ns X)`).
#[derive(Debug)]
pub struct Release<'a> {
    /// The servo's id.
    pub id: u8,
    /// `brake` or `free`.
    pub to: &'a str,
    /// Bus time \[s\].
    pub bus_s: f64,
    /// The same as ns since the Unix epoch, where the bus is paced by the wall clock.
    pub unix_ns: Option<u64>,
}

/// Every torque release the simulated bus logged in `log`, in order.
pub fn releases(log: &str) -> Vec<Release<'_>> {
    log.lines()
        .filter_map(|l| {
            let r = l.split("sim bus: servo ").nth(1)?;
            let mut w = r.split_whitespace();
            let id = w.next()?.parse().ok()?;
            let to = w.nth(1)?;
            let bus_s = r
                .split("bus time ")
                .nth(1)?
                .split_whitespace()
                .next()?
                .parse()
                .ok()?;
            let unix_ns = r
                .split("unix_ns ")
                .nth(1)
                .and_then(|v| v.trim_end_matches(')').trim().parse().ok());
            Some(Release {
                id,
                to,
                bus_s,
                unix_ns,
            })
        })
        .collect()
}

/// Per servo, the first time its torque went off after `since_ns` (Unix), in ms after it.
pub fn fault_to_safe_ms(log: &str, since_ns: u64) -> Vec<(u8, f64)> {
    let mut first = std::collections::BTreeMap::new();
    for r in releases(log) {
        if let Some(ns) = r.unix_ns.filter(|ns| *ns >= since_ns) {
            first.entry(r.id).or_insert((ns - since_ns) as f64 * 1e-6);
        }
    }
    first.into_iter().collect()
}

/// `up`'s report of where the gripper ended: the distance from the goal \[mm\] and the line.
pub fn gripper_miss(log: &str) -> (f64, &str) {
    let end = log
        .lines()
        .find(|l| l.starts_with("up: gripper ends at"))
        .unwrap_or_else(|| panic!("no gripper report in {log}"));
    let miss = end
        .split(" mm from the goal")
        .next()
        .and_then(|x| x.rsplit(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("distance in {end}"));
    (miss, end)
}

/// `up`'s largest tracking error \[rad\].
pub fn tracking_error(log: &str) -> f64 {
    log.lines()
        .find_map(|l| l.strip_prefix("up: tracking error max "))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no tracking report in {log}"))
}

/// How far from its goal the case study's gripper may end for the servos' readings to tell
/// \[mm\]: one position count (0.325 deg) at each of the three joints moves it up to 3.3 mm at B
/// (the joints' axes 0.31, 0.17 and 0.10 m from it), and the settled computed-torque loop hunts
/// by about a count (the simulated gear has no friction).
pub const RESOLVED_MM: f64 = 3.5;

/// `tellegen sim-bus --pty` with `args` (`--bus URL`, `--config SET`) as its own process, once it
/// serves: the process, and the pty's path (`/dev/pts/N`) for a serial client to open. Its stdin is
/// a hand on the arm: [`Running::say`] `place Q1,Q2,...`.
pub fn sim_bus_pty(tellegen: &Binary, args: &[&str]) -> (Running, String) {
    let mut sim = tellegen.spawn_talking(&[&["sim-bus", "--pty"], args].concat());
    let line = sim.wait_for(std::time::Duration::from_secs(20), |l| {
        l.starts_with("sim-bus:") && l.contains(" on /dev/")
    });
    let path = line
        .rsplit(" on ")
        .next()
        .unwrap_or_default()
        .trim()
        .to_owned();
    (sim, path)
}

/// The case study's set of `robot` (`tellegen up`), a Zenoh router standing for `rmw_zenohd`,
/// and `tellegen ros2` beside the set publishing through the router: what the ROS 2 tests and
/// bench run against. Started in that order, each waited for; [`RosSet::stop`] ends them.
#[derive(Debug)]
pub struct RosSet {
    /// `tellegen router`.
    pub router: Running,
    /// `tellegen up`, the set.
    pub up: Running,
    /// `tellegen ros2`, the ROS 2 node.
    pub ros2: Running,
    /// Where the router listens (a ROS node connects there).
    pub router_endpoint: String,
    /// Where the set's clients connect.
    pub set_endpoint: String,
    /// The line in which `tellegen ros2` named its node.
    pub started: String,
}

impl RosSet {
    /// The set's task stretched to `time_s` seconds, on `transport`, its file in `dir`.
    pub fn start(
        tellegen: &Binary,
        dir: &Path,
        robot: &str,
        transport: &str,
        time_s: f64,
    ) -> RosSet {
        let file = dir.join("set.toml");
        let text = case_study_toml(robot, transport)
            .replace("time_s = 2.0", &format!("time_s = {time_s:?}"));
        std::fs::write(&file, text).expect("writing the set file");
        let set = file.to_str().expect("a UTF-8 path");
        let router_endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let mut router = tellegen.spawn(&["router", "--listen", &router_endpoint]);
        router.wait_for(std::time::Duration::from_secs(20), |l| {
            l.starts_with("router: listening")
        });
        let mut up = tellegen.spawn(&["up", "--config", set]);
        let line = up.wait_for(std::time::Duration::from_secs(30), |l| {
            l.contains("joining the set: --connect")
        });
        let set_endpoint = line.rsplit(' ').next().unwrap_or_default().to_owned();
        up.wait_for(std::time::Duration::from_secs(30), |l| {
            l.contains("all 3 processes live")
        });
        let mut ros2 = tellegen.spawn(&[
            "ros2",
            "--config",
            set,
            "--connect",
            &set_endpoint,
            "--domain-connect",
            &router_endpoint,
        ]);
        let started = ros2.wait_for(std::time::Duration::from_secs(20), |l| {
            l.starts_with("ros2: node")
        });
        RosSet {
            router,
            up,
            ros2,
            router_endpoint,
            set_endpoint,
            started,
        }
    }

    /// SIGTERM to the role, the set and the router in turn: the role's exit and every line it
    /// wrote.
    pub fn stop(mut self) -> (std::process::ExitStatus, String) {
        signal(self.ros2.pid(), "-TERM");
        let ended = self.ros2.finish(std::time::Duration::from_secs(20));
        signal(self.up.pid(), "-TERM");
        let _ = self.up.finish(std::time::Duration::from_secs(30));
        signal(self.router.pid(), "-TERM");
        let _ = self.router.finish(std::time::Duration::from_secs(10));
        ended
    }
}
