//! A ROS 2 node that is not this project's (hiroz) on the domain behind the Zenoh router
//! `ROUTER`:
//!
//! - `tellegen-ros2-peer ROUTER N` takes `N` messages from `/joint_states` and prints each as a
//!   line of JSON: its joint names, positions, velocities and efforts, and its stamp;
//! - `tellegen-ros2-peer ROUTER command PKI IDENTITY ROBOT` joins a domain secured with mutual
//!   TLS (the certificate authority and `IDENTITY`'s certificate and key in `PKI`), reads the
//!   arm's pose from `/joint_states`, and sends one `trajectory_msgs/JointTrajectory` point on
//!   `/tellegen/ROBOT/joint_trajectory`: joints 1 and 3 moved by -0.1 and +0.1 rad in 2 s. It
//!   prints the target and the pose 4 s later as JSON (`{"names", "target", "last"}`).

use std::time::Duration;

use hiroz::{Builder, context::ZContextBuilder};
use hiroz_msgs::builtin_interfaces::Duration as RosDuration;
use hiroz_msgs::sensor_msgs::JointState;
use hiroz_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};

#[tokio::main]
async fn main() -> hiroz::Result<()> {
    let mut args = std::env::args().skip(1);
    let router = args.next().expect("the router's endpoint");
    let mode = args.next().unwrap_or_else(|| "5".to_owned());
    if mode == "command" {
        let pki = args.next().expect("the certificates' directory");
        let identity = args.next().expect("the identity");
        let robot = args.next().expect("the robot");
        return command(&router, &pki, &identity, &robot).await;
    }
    let n: usize = mode.parse().expect("a count");
    let ctx = ZContextBuilder::default()
        .with_connect_endpoints([router.as_str()])
        .disable_multicast_scouting()
        .build()?;
    let node = ctx.create_node("tellegen_peer").build()?;
    let sub = node.create_sub::<JointState>("/joint_states").build()?;
    for _ in 0..n {
        let m = tokio::time::timeout(Duration::from_secs(20), sub.async_recv())
            .await
            .map_err(|_| "no joint state within 20 s")??;
        println!(
            "{{\"name\": {:?}, \"position\": {:?}, \"velocity\": {:?}, \"effort\": {:?}, \"sec\": {}}}",
            m.name, m.position, m.velocity, m.effort, m.header.stamp.sec
        );
    }
    Ok(())
}

async fn command(router: &str, pki: &str, identity: &str, robot: &str) -> hiroz::Result<()> {
    let tls = "transport/link/tls";
    let ctx = ZContextBuilder::default()
        .with_connect_endpoints([router])
        .with_listen_endpoints(["tls/127.0.0.1:0"])
        .disable_multicast_scouting()
        .with_json(format!("{tls}/root_ca_certificate"), format!("{pki}/ca.pem"))
        .with_json(format!("{tls}/connect_certificate"), format!("{pki}/{identity}.pem"))
        .with_json(format!("{tls}/connect_private_key"), format!("{pki}/{identity}.key"))
        .with_json(format!("{tls}/listen_certificate"), format!("{pki}/{identity}.pem"))
        .with_json(format!("{tls}/listen_private_key"), format!("{pki}/{identity}.key"))
        .with_json(format!("{tls}/enable_mtls"), true)
        .build()?;
    let node = ctx.create_node("tellegen_commander").build()?;
    let sub = node.create_sub::<JointState>("/joint_states").build()?;
    let pose = tokio::time::timeout(Duration::from_secs(20), sub.async_recv())
        .await
        .map_err(|_| "no joint state within 20 s")??;
    let publisher = node
        .create_pub::<JointTrajectory>(&format!("/tellegen/{robot}/joint_trajectory"))
        .build()?;
    let target: Vec<f64> = pose
        .position
        .iter()
        .zip([-0.1, 0.0, 0.1])
        .map(|(q, d)| q + d)
        .collect();
    let trajectory = JointTrajectory {
        joint_names: pose.name.clone(),
        points: vec![JointTrajectoryPoint {
            positions: target.clone(),
            time_from_start: RosDuration { sec: 2, nanosec: 0 },
            ..Default::default()
        }],
        ..Default::default()
    };
    // the role's subscription is found through the graph before the first sample goes out
    tokio::time::sleep(Duration::from_secs(1)).await;
    publisher.async_publish(&trajectory).await?;
    // the motion takes 2 s: then the pose, from a subscription made then (no old samples)
    tokio::time::sleep(Duration::from_secs(4)).await;
    let now = node.create_sub::<JointState>("/joint_states").build()?;
    let last = tokio::time::timeout(Duration::from_secs(20), now.async_recv())
        .await
        .map_err(|_| "no joint state within 20 s")??;
    println!(
        "{{\"names\": {:?}, \"target\": {target:?}, \"last\": {:?}}}",
        pose.name, last.position
    );
    Ok(())
}
