//! Latency from a put to the subscriber's receiving thread, in one process: a control loop's
//! `LoopPublisher::put_now` (the loop thread hands the encoded message to one sender thread per
//! transport) against `Publisher::put` (the calling task puts on the transports itself), over
//! iceoryx2 shared memory (mode `iceoryx2`) and over Zenoh alone (loopback TCP). A joint state
//! every millisecond; the latency is the arrival stamp of the receiving thread (what the bridge
//! ages a command by) less the send time carried in the message.
//!
//! Run: `cargo bench -p tellegen-transport --bench loop_publisher [-- N]` (default 5 000 messages
//! per case); figures go into BENCHMARKS.md.

use std::time::{Duration, Instant};

use tellegen_msgs::{JointState, keys};
use tellegen_transport::{
    Local, Node, RobotId, Source, Subscriber, TransportConfig, free_tcp_endpoint,
};

#[derive(Clone, Copy, Debug)]
enum Put {
    Loop,
    Async,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Arrival latencies [us] of `n` messages taken by `sub`, the send time in `measured_ns` since
/// `epoch`.
fn collect(sub: &Subscriber<JointState>, n: usize, epoch: Instant) -> Vec<f64> {
    let mut msg = JointState {
        header: tellegen_msgs::Header {
            robot: String::new(),
            source: Source::Bridge,
            instance: 0,
            seq: 0,
            stamp_ns: 0,
        },
        measured_ns: 0,
        q: Vec::new(),
        qd: Vec::new(),
        stale: vec![],
    };
    let mut lat = Vec::with_capacity(n);
    let deadline = Instant::now() + Duration::from_secs(60);
    while lat.len() < n && Instant::now() < deadline {
        match sub.try_recv_into(&mut msg) {
            Some(at) => {
                let sent = epoch + Duration::from_nanos(msg.measured_ns);
                lat.push(at.duration_since(sent).as_secs_f64() * 1e6);
            }
            None => std::thread::sleep(Duration::from_micros(50)),
        }
    }
    lat
}

async fn case(local: Local, put: Put, n: usize) -> Vec<f64> {
    let robot = RobotId::new("bench").unwrap();
    let hub = free_tcp_endpoint().unwrap();
    let sub_node = Node::open(
        &TransportConfig::peer(&hub, &[]).with_local(local),
        robot.clone(),
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    let pub_node = Node::open(
        &TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub))
            .with_local(local),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap()
    .with_realtime_readers(true);
    let sub = sub_node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let key = keys::joint_state(&robot);
    let stamp = pub_node.stamp();
    let mut msg = JointState {
        header: stamp.header(0),
        measured_ns: 0,
        q: vec![0.1; 3],
        qd: vec![0.2; 3],
        stale: vec![],
    };
    let epoch = Instant::now();
    // warm up the path (subscriber matched, buffers made), then measure
    let total = n + 500;
    let receiver = std::thread::spawn(move || {
        let lat = collect(&sub, total, epoch);
        lat[500.min(lat.len())..].to_vec()
    });
    match put {
        Put::Loop => {
            let mut p = pub_node.loop_publisher(&key).await.unwrap();
            std::thread::spawn(move || {
                for _ in 0..total {
                    msg.measured_ns = epoch.elapsed().as_nanos() as u64;
                    p.put_now(&mut msg);
                    std::thread::sleep(Duration::from_millis(1));
                }
                // the sender threads go with the publisher: let the last messages out
                std::thread::sleep(Duration::from_millis(200));
            })
            .join()
            .unwrap();
        }
        Put::Async => {
            let p = pub_node.publisher(&key).await.unwrap();
            for _ in 0..total {
                msg.measured_ns = epoch.elapsed().as_nanos() as u64;
                msg.header = stamp.header(p.next_seq());
                p.put(&msg).await.unwrap();
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        }
    }
    let mut lat = tokio::task::spawn_blocking(move || receiver.join().unwrap())
        .await
        .unwrap();
    pub_node.close().await.unwrap();
    sub_node.close().await.unwrap();
    lat.sort_by(f64::total_cmp);
    lat
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(5000);
    println!("| transport | put | messages | median [us] | p99 [us] | max [us] |");
    println!("|---|---|---|---|---|---|");
    for local in [Local::Iceoryx2, Local::Zenoh] {
        for put in [Put::Async, Put::Loop] {
            let lat = case(local, put, n).await;
            if lat.is_empty() {
                println!("| {} | {put:?} | 0 | - | - | - |", local.as_str());
                continue;
            }
            println!(
                "| {} | {} | {} | {:.1} | {:.1} | {:.1} |",
                local.as_str(),
                match put {
                    Put::Loop => "LoopPublisher::put_now",
                    Put::Async => "Publisher::put",
                },
                lat.len(),
                percentile(&lat, 0.5),
                percentile(&lat, 0.99),
                lat[lat.len() - 1]
            );
        }
    }
}
