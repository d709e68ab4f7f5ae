//! What the `ros2` role costs at the set's rate (500 Hz): the case study's set (`tellegen up`,
//! simulated bus, the motion stretched to 8 s), `tellegen ros2` beside it, and a Zenoh router
//! standing for `rmw_zenohd`. This process subscribes to the set's joint states (as the role
//! does) and to `/joint_states` on the ROS domain through the router (as a ROS node would), and
//! takes for each ROS sample the time since the same joint state reached it from the set: what
//! the role adds (decode, forward kinematics for `/tf`, CDR, the hop through the router). The
//! role's CPU time comes from `/proc/<pid>/stat` over the same window.
//!
//! `cargo bench -p tellegen --bench ros2 -- [--seconds S]`; the figures go to BENCHMARKS.md.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tellegen_e2e::{Binary, RosSet, temp_dir};
use tellegen_msgs::{RobotId, keys};
use tellegen_ros2::msg::JointState;
use tellegen_ros2::{cdr, interface, wire};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

fn session(endpoint: &str) -> zenoh::Config {
    let peer = tellegen_transport::ZenohConfig {
        connect: vec![endpoint.to_owned()],
        ..tellegen_transport::ZenohConfig::default()
    };
    peer.to_zenoh().unwrap()
}

/// CPU time (user + system) of `pid` so far [s], at the kernel's 100 ticks per second.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    // fields 14 and 15 of stat(5), counted from the state (field 3) here
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}

/// The set's joint states in arrival order: their positions' bits and arrival time.
type Arrivals = Arc<Mutex<VecDeque<(Vec<u64>, Instant)>>>;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .map_or(5.0, |s| s.parse().unwrap());
    let robot = "bench-ros2";
    let set = RosSet::start(&tellegen(), &temp_dir("bench-ros2"), robot, "auto", 8.0);
    let (endpoint, router_ep) = (set.set_endpoint.clone(), set.router_endpoint.clone());
    let pid = set.ros2.pid();

    let rt = tokio::runtime::Runtime::new().unwrap();
    let (latencies, matched, missed, cpu, set_rate) = rt.block_on(async {
        let from_set = zenoh::open(session(&endpoint)).await.unwrap();
        let from_ros = zenoh::open(session(&router_ep)).await.unwrap();
        let arrived: Arrivals = Arc::default();
        let from_set_count: Arc<std::sync::atomic::AtomicU64> = Arc::default();
        let (a, count) = (arrived.clone(), from_set_count.clone());
        let robot = RobotId::new(robot).unwrap();
        let _set_sub = from_set
            .declare_subscriber(keys::joint_state(&robot).as_str())
            .callback(move |s| {
                let at = Instant::now();
                count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if let Ok(m) =
                    tellegen_msgs::decode::<tellegen_msgs::JointState>(&s.payload().to_bytes())
                {
                    let bits = m.q.iter().map(|x| x.to_bits()).collect();
                    let mut a = a.lock().unwrap();
                    a.push_back((bits, at));
                    if a.len() > 10_000 {
                        a.pop_front();
                    }
                }
            })
            .await
            .unwrap();
        let key = wire::topic_key(
            0,
            "/joint_states",
            &interface::JOINT_STATE,
            wire::Distro::Jazzy,
        );
        let ros_sub = from_ros.declare_subscriber(key).await.unwrap();
        tokio::time::sleep(Duration::from_millis(500)).await;
        // what queued up meanwhile is not the role's latency
        while let Ok(Some(_)) = ros_sub.try_recv() {}
        let (cpu0, t0) = (cpu_s(pid), Instant::now());
        let set0 = from_set_count.load(std::sync::atomic::Ordering::Relaxed);
        let (mut latencies, mut matched, mut missed) = (Vec::new(), 0u64, 0u64);
        while t0.elapsed().as_secs_f64() < seconds {
            let Ok(Ok(s)) =
                tokio::time::timeout(Duration::from_secs(1), ros_sub.recv_async()).await
            else {
                break;
            };
            let at = Instant::now();
            let m: JointState = cdr::decode(&s.payload().to_bytes()).unwrap();
            let bits: Vec<u64> = m.position.iter().map(|x| x.to_bits()).collect();
            let mut a = arrived.lock().unwrap();
            // the same joint state, the oldest not yet matched (both streams keep their order)
            match a.iter().position(|(b, _)| *b == bits) {
                Some(k) => {
                    let (_, from) = a[k];
                    a.drain(..=k);
                    latencies.push(at.duration_since(from).as_secs_f64() * 1e6);
                    matched += 1;
                }
                None => missed += 1,
            }
        }
        let elapsed = t0.elapsed().as_secs_f64();
        let cpu = (cpu_s(pid) - cpu0) / elapsed;
        let set_rate =
            (from_set_count.load(std::sync::atomic::Ordering::Relaxed) - set0) as f64 / elapsed;
        (latencies, matched, missed, cpu, set_rate)
    });
    let mut sorted = latencies.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "ros2 role over {seconds} s: {matched} ROS joint states matched to the set's ({missed} \
         unmatched), {:.0} per second; the set's joint states here: {set_rate:.0} per second",
        matched as f64 / seconds
    );
    if !sorted.is_empty() {
        println!(
            "  set joint state -> ROS sample through the router: median {:.0} us, p99 {:.0} us, \
             max {:.0} us",
            percentile(&sorted, 0.5),
            percentile(&sorted, 0.99),
            sorted[sorted.len() - 1]
        );
    }
    println!("  the role's CPU: {:.1} % of one core", cpu * 100.0);
    let (_, log) = set.stop();
    println!("  {}", log.lines().last().unwrap_or(""));
}
