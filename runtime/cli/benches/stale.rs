//! The bridge's stale response measured on the running set (`tellegen up`, the case study's
//! set on the simulated bus), with `--load N` busy processes beside it (2: both cores of the
//! development VM busy):
//!
//! - **flicker**: after the task, the arm holds its pose for `--hold-s` seconds (60); every safe
//!   action the bridge takes meanwhile (a hold of a late command, or the brake) is counted from
//!   its log, with the oldest command it followed and the torque loop's period jitter.
//! - **kill**: `--kills` times (5), the torque process is killed (`SIGKILL`) mid-motion and the
//!   time from the kill to every servo braked is read from the simulated bus's log (its releases
//!   carry the wall clock), and to the bridge's first action from its log.
//!
//! With `--pty URL` the set's bus is `serial://` to a `tellegen sim-bus --pty --bus URL` of its
//! own process (a fresh one each kill run; `sim://?baud=666666&drop=0.2`: a bus that drops a
//! fifth of the replies), whose log carries the servos' releases.
//!
//! `cargo bench -p tellegen --bench stale -- [--hold-s S] [--kills K] [--load N] [--bridge
//! 'KEY = VALUE; ...'] [--pty URL]`; the figures go to RELIABILITY.md and BENCHMARKS.md.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use tellegen_e2e::{Binary, case_study_toml, fault_to_safe_ms, signal, unix_ns};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// `n` processes spinning on a core each until dropped.
struct Load(Vec<Child>);

impl Load {
    fn start(n: usize) -> Load {
        Load(
            (0..n)
                .map(|_| {
                    Command::new("yes")
                        .stdout(Stdio::null())
                        .spawn()
                        .expect("spawning yes")
                })
                .collect(),
        )
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The case study's set for `robot`, with `bridge` (TOML lines) as its `[bridge]` section.
fn set_file(robot: &str, bridge: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("tellegen-bench-{robot}.toml"));
    let body = format!("{}[bridge]\n{bridge}\n", case_study_toml(robot, "auto"));
    std::fs::write(&p, body).unwrap();
    p
}

/// The number after `after` in `line`.
fn number_after(line: &str, after: &str) -> Option<f64> {
    line.split(after)
        .nth(1)?
        .split([' ', ')', ';', ','])
        .next()?
        .parse()
        .ok()
}

/// The bridge's safe actions in `log` (holds of late commands, and the safe state).
fn safe_actions(log: &str) -> (usize, usize) {
    let holds = log
        .lines()
        .filter(|l| l.contains("actuators holding:"))
        .count();
    let brakes = log
        .lines()
        .filter(|l| l.contains("actuators to the safe state:"))
        .count();
    (holds, brakes)
}

fn flicker(hold_s: u64, load: usize, bridge: &str) {
    let robot = "bench-flicker";
    let file = set_file(robot, bridge);
    let mut up = tellegen().spawn(&["up", "--config", file.to_str().unwrap()]);
    up.wait_for(Duration::from_secs(60), |l| l.contains("task 1: Completed"));
    let before = up.log_so_far().len();
    let busy = Load::start(load);
    std::thread::sleep(Duration::from_secs(hold_s));
    let window = up.log_so_far()[before..].to_owned();
    drop(busy);
    signal(up.pid(), "-INT");
    let (_, log) = up.finish(Duration::from_secs(30));
    let (holds, brakes) = safe_actions(&window);
    let bridge = log
        .lines()
        .find(|l| l.contains("] bridge: "))
        .unwrap_or("no bridge report");
    let torque = log
        .lines()
        .find(|l| l.contains("] torque: ") && l.contains("period jitter"))
        .unwrap_or("no torque report");
    let oldest = number_after(bridge, "oldest followed ").unwrap_or(f64::NAN);
    let jitter_max = torque
        .split("period jitter")
        .nth(1)
        .and_then(|r| number_after(r, "max "))
        .unwrap_or(f64::NAN);
    println!(
        "flicker: {hold_s} s holding a pose, {load} busy processes: {holds} holds, {brakes} brakes; \
         oldest command followed {oldest:.0} us (whole run); torque period jitter max {jitter_max:.0} us"
    );
}

/// `tellegen sim-bus --pty --bus url`, and the `bus = "serial://..."` line that reaches it.
fn pty_bus(url: &str) -> (tellegen_e2e::Running, String) {
    let baud = match url.parse::<tellegen_servo_bridge::Bus>() {
        Ok(tellegen_servo_bridge::Bus::Sim(config)) => config.baud,
        other => panic!("--pty {url}: not a simulated bus ({other:?})"),
    };
    let (sim, path) = tellegen_e2e::sim_bus_pty(&tellegen(), &["--bus", url]);
    (sim, format!("bus = \"serial://{path}?baud={baud}\""))
}

fn kills(runs: usize, load: usize, bridge: &str, pty: Option<&str>) {
    let robot = "bench-kill";
    let mut braked = Vec::new();
    let mut acted = Vec::new();
    for run in 1..=runs {
        let mut sim = pty.map(pty_bus);
        let bridge = match &sim {
            Some((_, bus)) => format!("{bus}\n{bridge}"),
            None => bridge.to_owned(),
        };
        let file = set_file(robot, &bridge);
        let mut up = tellegen().spawn(&["up", "--config", file.to_str().unwrap()]);
        let pid = up.wait_started("torque");
        up.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
        let busy = Load::start(load);
        std::thread::sleep(Duration::from_millis(300)); // mid-motion
        let kill_ns = unix_ns();
        signal(pid, "-9");
        up.wait_for(Duration::from_secs(10), |l| l.contains("restarting torque"));
        std::thread::sleep(Duration::from_millis(200));
        drop(busy);
        signal(up.pid(), "-INT");
        let (_, log) = up.finish(Duration::from_secs(30));
        // the servos' releases: in the bus's log, the bridge's own or the pty server's
        let bus_log = match &mut sim {
            Some((sim, _)) => {
                signal(sim.pid(), "-TERM");
                sim.finish(Duration::from_secs(10)).1
            }
            None => log.clone(),
        };
        let servos = fault_to_safe_ms(&bus_log, kill_ns);
        let all = servos.iter().map(|(_, ms)| *ms).fold(f64::NAN, f64::max);
        // the bridge's first action after the kill, by its log's clock
        let action = log
            .lines()
            .filter(|l| l.contains("[bridge]") && l.contains("actuators "))
            .filter_map(|l| Some((log_ns(l)?, l)))
            .find(|(ns, _)| *ns >= kill_ns)
            .map(|(ns, l)| ((ns - kill_ns) as f64 * 1e-6, l.to_owned()));
        let (first_ms, what) = action.unwrap_or((f64::NAN, "none".into()));
        println!(
            "kill {run}: every servo braked {all:.2} ms after the kill; the bridge's first action \
             {first_ms:.2} ms after: {}",
            what.split("process: ").nth(1).unwrap_or(&what)
        );
        braked.push(all);
        acted.push(first_ms);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    println!(
        "kill -9 of the torque process, {load} busy processes, {runs} runs: braked median {:.2} ms, \
         max {:.2} ms; first action median {:.2} ms, max {:.2} ms",
        median(&mut braked.clone()),
        max(&braked),
        median(&mut acted.clone()),
        max(&acted)
    );
}

/// The Unix time [ns] of a log line's RFC 3339 stamp (`[role] 2026-12-22T10:53:46.933982Z ...`).
fn log_ns(line: &str) -> Option<u64> {
    let stamp = line.split_whitespace().nth(1)?;
    let t = time::OffsetDateTime::parse(stamp, &time::format_description::well_known::Rfc3339);
    u64::try_from(t.ok()?.unix_timestamp_nanos()).ok()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: u64| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(|v| {
                v.parse()
                    .unwrap_or_else(|_| panic!("{name} {v}: not a number"))
            })
            .unwrap_or(default)
    };
    let (hold_s, runs, load) = (arg("--hold-s", 60), arg("--kills", 5), arg("--load", 2));
    // `--bridge 'command_timeout_ms = 10'`: keys of the set's [bridge] section (the shipped
    // defaults without)
    let bridge = args
        .iter()
        .position(|a| a == "--bridge")
        .and_then(|i| args.get(i + 1))
        .map_or(String::new(), |b| b.replace(';', "\n"));
    let pty = args
        .iter()
        .position(|a| a == "--pty")
        .and_then(|i| args.get(i + 1));
    println!(
        "[bridge] {}{}",
        bridge.replace('\n', "; "),
        pty.map_or(String::new(), |u| format!(" (sim-bus --pty --bus {u})"))
    );
    assert!(
        pty.is_none() || hold_s == 0,
        "--pty measures the kills only: add --hold-s 0"
    );
    if hold_s > 0 {
        flicker(hold_s, load as usize, &bridge);
    }
    if runs > 0 {
        kills(
            runs as usize,
            load as usize,
            &bridge,
            pty.map(String::as_str),
        );
    }
}
