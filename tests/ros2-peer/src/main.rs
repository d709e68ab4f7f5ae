//! `tellegen-ros2-peer ROUTER N`: a ROS 2 node (hiroz) on the domain behind the Zenoh router
//! `ROUTER` takes `N` messages from `/joint_states` and prints each as a line of JSON: its joint
//! names, positions, velocities and efforts, and its stamp.

use std::time::Duration;

use hiroz::{Builder, context::ZContextBuilder};
use hiroz_msgs::sensor_msgs::JointState;

#[tokio::main]
async fn main() -> hiroz::Result<()> {
    let mut args = std::env::args().skip(1);
    let router = args.next().expect("the router's endpoint");
    let n: usize = args.next().map_or(5, |n| n.parse().expect("a count"));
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
