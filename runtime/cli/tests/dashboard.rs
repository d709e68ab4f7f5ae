//! The web dashboard in a real browser: Debian's chromium, driven through chromedriver
//! (WebDriver, the `fantoccini` client). The daemon set runs on the simulated bus; the page must
//! fill its plots with changing values while the arm moves, draw the arm where the model puts
//! the gripper at the goal, list the servos and processes, and have no controls. Then the set is
//! stopped: the page says it is disconnected; the set is started again on the same endpoint: the
//! page turns live again (Zenoh reconnects by itself). Screenshots go to
//! `target/test-artifacts/`.
//!
//! Without chromium and chromedriver (`apt-get install chromium chromium-driver`) the test says so
//! and passes, unless `TELLEGEN_REQUIRE_BROWSER` is set, as CI sets it.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder};
use serde_json::{Value, json};
use tellegen_e2e::{Binary, Running, case_study_set, free_port, root, signal, temp_dir};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// What the page shows, read in one script.
const STATE_JS: &str = r#"
const rows = (id) => [...document.querySelectorAll(`#${id} tbody tr`)]
  .map((tr) => [...tr.children].map((td) => td.textContent));
const arm = document.getElementById("arm");
return {
  conn: document.getElementById("conn").dataset.state,
  connText: document.getElementById("conn").textContent,
  task: document.getElementById("task").textContent,
  points: Object.fromEntries([...document.querySelectorAll("canvas.plot")]
    .map((c) => [c.id, Number(c.dataset.points || 0)])),
  segments: Number(arm.dataset.segments || 0),
  pathPoints: Number(arm.dataset.pathPoints || 0),
  tool: arm.dataset.tool || null,
  joints: rows("joints"),
  servos: rows("servos"),
  processes: rows("processes"),
  controls: document.querySelectorAll("button, input, select, textarea, form").length,
};
"#;

/// The processes of the test, whose logs a failure prints.
struct Procs(Vec<Running>);

impl Procs {
    fn logs(&mut self) -> String {
        self.0
            .iter_mut()
            .map(|r| r.log_so_far())
            .collect::<Vec<_>>()
            .join("\n---\n")
    }
}

struct Page {
    client: Client,
    rt: tokio::runtime::Runtime,
}

impl Page {
    fn state(&self) -> Value {
        self.rt
            .block_on(self.client.execute(STATE_JS, vec![]))
            .expect("reading the page")
    }

    /// Polls the page until `pred` holds; panics with every log and then the last state (at the
    /// end, where a truncated CI log still shows it) otherwise.
    fn wait(
        &self,
        procs: &mut Procs,
        what: &str,
        timeout: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        let deadline = Instant::now() + timeout;
        loop {
            let s = self.state();
            if pred(&s) {
                return s;
            }
            if Instant::now() > deadline {
                panic!(
                    "{}\n---\nthe page shows\n{s:#}\nthe page did not show {what} within {timeout:?}",
                    procs.logs()
                );
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn screenshot(&self, path: &Path) {
        let png = self
            .rt
            .block_on(self.client.screenshot())
            .expect("a screenshot");
        assert!(
            png.starts_with(b"\x89PNG") && png.len() > 10_000,
            "{} bytes",
            png.len()
        );
        std::fs::write(path, png).unwrap();
    }
}

fn start_set(set: &str, port: u16) -> Running {
    let mut up = tellegen().spawn(&[
        "up",
        "--config",
        set,
        "--listen",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live")
    });
    up
}

fn http_status(addr: &str, request: &str) -> String {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut buf = [0u8; 64];
    let n = s.read(&mut buf).unwrap();
    String::from_utf8_lossy(&buf[..n])
        .lines()
        .next()
        .unwrap_or_default()
        .to_owned()
}

fn tool_near(s: &Value, goal_mm: [f64; 2], tol_mm: f64) -> bool {
    let Some(tool) = s["tool"].as_str() else {
        return false;
    };
    let p: Vec<f64> = tool.split(',').filter_map(|c| c.parse().ok()).collect();
    p.len() == 3 && (p[0] - goal_mm[0]).hypot(p[1] - goal_mm[1]) < tol_mm
}

#[test]
fn the_dashboard_shows_the_moving_arm_in_a_browser_and_reconnects() {
    if !Path::new(CHROMIUM).exists() || !Path::new(CHROMEDRIVER).exists() {
        assert!(
            std::env::var_os("TELLEGEN_REQUIRE_BROWSER").is_none(),
            "{CHROMIUM} and {CHROMEDRIVER} are required (apt-get install chromium chromium-driver)"
        );
        eprintln!(
            "SKIPPED: no {CHROMIUM} or {CHROMEDRIVER} (apt-get install chromium chromium-driver)"
        );
        return;
    }
    let artefacts: PathBuf = root().join("target/test-artifacts");
    std::fs::create_dir_all(&artefacts).unwrap();
    let tmp = temp_dir("dashboard");
    let set = case_study_set(&tmp, "e2e-dash");
    let set = set.as_str();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut procs = Procs(vec![start_set(set, port)]);

    let mut dash = tellegen().spawn(&[
        "dashboard",
        "--config",
        set,
        "--connect",
        &endpoint,
        "--listen",
        "127.0.0.1:0",
    ]);
    let line = dash.wait_for(Duration::from_secs(20), |l| l.starts_with("dashboard of "));
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap()
        .to_owned();
    let addr = url
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_owned();
    procs.0.push(dash);
    // read-only: nothing takes a POST
    let post = http_status(
        &addr,
        "POST /frame HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    );
    assert!(post.contains(" 405 "), "{post}");

    let driver_port = free_port();
    let mut driver =
        Binary::new(CHROMEDRIVER).spawn(&[&format!("--port={driver_port}"), "--allowed-ips="]);
    driver.wait_for(Duration::from_secs(20), |l| {
        l.contains("started successfully")
    });
    procs.0.push(driver);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let profile = tmp.join("chromium-profile");
    let caps = json!({
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--window-size=1420,1000", format!("--user-data-dir={}", profile.display()),
            ],
        }
    });
    let client = rt
        .block_on(
            ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
                .capabilities(caps.as_object().unwrap().clone())
                .connect(&format!("http://127.0.0.1:{driver_port}")),
        )
        .unwrap_or_else(|e| panic!("starting chromium through chromedriver: {e}"));
    let page = Page { client, rt };
    page.rt.block_on(page.client.goto(&url)).unwrap();

    // the set's own task (A to B) first
    page.wait(
        &mut procs,
        "live plots and the set's task completed",
        Duration::from_secs(20),
        |s| {
            s["conn"] == "live"
                && s["points"]["plot-q"].as_u64() > Some(20)
                && s["task"].as_str().is_some_and(|t| t.contains("Completed"))
        },
    );
    // a move back to A while the page watches: values change, every plot fills
    let mut mover = tellegen().spawn(&[
        "move",
        "--config",
        set,
        "--connect",
        &endpoint,
        "--to",
        "233,-172",
        "--in",
        "3s",
        "--wait",
    ]);
    let a = page.wait(
        &mut procs,
        "the task running",
        Duration::from_secs(20),
        |s| s["task"].as_str().is_some_and(|t| t.contains("Running")),
    );
    std::thread::sleep(Duration::from_millis(600));
    let b = page.state();
    assert_ne!(a["joints"], b["joints"], "joint values did not change");
    // moving: the model predicts a torque (column T pred) for the planned motion
    let predicted = b["joints"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|row| row[7].as_str()?.parse::<f64>().ok())
        .fold(0.0_f64, |m, t| m.max(t.abs()));
    assert!(predicted > 1e-4, "T pred while moving: {b:#}");
    let (status, move_log) = mover.finish(Duration::from_secs(30));
    assert!(
        status.success() && move_log.contains("Completed"),
        "{move_log}"
    );
    let s = page.wait(
        &mut procs,
        "the completed task with the gripper at A",
        Duration::from_secs(10),
        |s| {
            s["task"].as_str().is_some_and(|t| t.contains("Completed"))
                && tool_near(s, [233.0, -172.0], 3.0)
        },
    );
    for (plot, n) in s["points"].as_object().unwrap() {
        assert!(n.as_u64() > Some(50), "{plot}: {n} points\n{s:#}");
    }
    // O0 -> joint origins -> tool: n + 1 segments; the planned path of the 3 s move
    assert_eq!(s["segments"], 4, "{s:#}");
    assert!(s["pathPoints"].as_u64() > Some(50), "{s:#}");
    assert_eq!(s["joints"].as_array().unwrap().len(), 3, "{s:#}");
    let servos = s["servos"].as_array().unwrap();
    assert_eq!(servos.len(), 3, "{s:#}");
    for (i, row) in servos.iter().enumerate() {
        assert_eq!(row[0], (i + 1).to_string(), "{s:#}");
        assert_eq!(row[1], "on", "{s:#}");
        assert_eq!(row[4], "none", "status error of servo {}: {s:#}", i + 1);
    }
    let processes: Vec<&Value> = s["processes"].as_array().unwrap().iter().collect();
    for name in ["bridge-0", "planner-0", "torque-0"] {
        let row = processes
            .iter()
            .find(|r| r[0] == name)
            .unwrap_or_else(|| panic!("{name} in {s:#}"));
        assert_eq!(row[1], "alive", "{s:#}");
        assert_eq!(row[2], "500 Hz", "{s:#}");
    }
    assert_eq!(s["controls"], 0, "the page has no controls: {s:#}");
    page.screenshot(&artefacts.join("dashboard-live.png"));

    // the set goes: the page says so
    let mut up = procs.0.remove(0);
    signal(up.pid(), "-INT");
    let (status, log) = up.finish(Duration::from_secs(30));
    assert!(status.success(), "{log}");
    let s = page.wait(&mut procs, "disconnected", Duration::from_secs(10), |s| {
        s["conn"] == "disconnected"
    });
    assert!(
        s["connText"]
            .as_str()
            .is_some_and(|t| t.contains("no data from e2e-dash")),
        "{s:#}"
    );
    page.screenshot(&artefacts.join("dashboard-disconnected.png"));

    // ... and comes back on the same endpoint: live again, new data plotted
    let before = s["points"]["plot-q"].as_u64().unwrap();
    procs.0.insert(0, start_set(set, port));
    page.wait(
        &mut procs,
        "live again after the set restarted",
        Duration::from_secs(30),
        |s| s["conn"] == "live" && s["points"]["plot-q"].as_u64() > Some(before),
    );
    page.rt.block_on(page.client.clone().close()).unwrap();
    for p in procs.0.iter_mut().take(2) {
        signal(p.pid(), "-INT");
    }
    let mut dash = procs.0.remove(1);
    let (status, log) = dash.finish(Duration::from_secs(20));
    assert!(status.success() && log.contains("browser streams"), "{log}");
    let mut up = procs.0.remove(0);
    let (status, log) = up.finish(Duration::from_secs(30));
    assert!(status.success(), "{log}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
