//! A ROS 2 node that is not this project's (hiroz) on the domain behind the Zenoh router
//! `ROUTER`:
//!
//! - `tellegen-ros2-peer ROUTER N` takes `N` messages from `/joint_states` and prints each as a
//!   line of JSON: its joint names, positions, velocities and efforts, and its stamp;
//! - `tellegen-ros2-peer ROUTER command PKI IDENTITY ROBOT` joins a domain secured with mutual
//!   TLS (the certificate authority and `IDENTITY`'s certificate and key in `PKI`), reads the
//!   arm's pose from `/joint_states`, and sends one `trajectory_msgs/JointTrajectory` point on
//!   `/tellegen/ROBOT/joint_trajectory`: joints 1 and 3 moved by -0.1 and +0.1 rad in 2 s. It
//!   prints the target and the pose 4 s later as JSON (`{"names", "target", "last"}`);
//! - `tellegen-ros2-peer ROUTER action PKI IDENTITY ROBOT` joins that domain as an action client
//!   of `control_msgs/action/FollowJointTrajectory` on `/tellegen/ROBOT/follow_joint_trajectory`
//!   (the types and hashes hiroz's generator makes from `interfaces/control_msgs`) and sends
//!   three goals: two points with a path and a goal tolerance (printed: its result, the last status, the
//!   feedback count, the target and the pose after it); a goal naming a joint the arm lacks
//!   (printed: whether it was refused); a slow point canceled 1 s after it started (printed: the
//!   cancel's return code, the result, the status, and the pose 0.5 s and 1.5 s after the
//!   cancel). One line of JSON for all.

use std::time::Duration;

use hiroz::action::{GoalStatus, ZAction};
use hiroz::{Builder, TypeHash, TypeInfo, context::ZContextBuilder};
use hiroz_msgs::builtin_interfaces::Duration as RosDuration;
use hiroz_msgs::sensor_msgs::JointState;
use hiroz_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};

#[tokio::main]
async fn main() -> hiroz::Result<()> {
    let mut args = std::env::args().skip(1);
    let router = args.next().expect("the router's endpoint");
    let mode = args.next().unwrap_or_else(|| "5".to_owned());
    if mode == "command" || mode == "action" {
        let pki = args.next().expect("the certificates' directory");
        let identity = args.next().expect("the identity");
        let robot = args.next().expect("the robot");
        let ctx = secured(&router, &pki, &identity)?;
        return match mode.as_str() {
            "command" => command(ctx, &robot).await,
            _ => action(ctx, &robot).await,
        };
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

/// A context on a domain secured with mutual TLS, listening on TLS only.
fn secured(router: &str, pki: &str, identity: &str) -> hiroz::Result<hiroz::context::ZContext> {
    let tls = "transport/link/tls";
    ZContextBuilder::default()
        .with_connect_endpoints([router])
        .with_listen_endpoints(["tls/127.0.0.1:0"])
        .disable_multicast_scouting()
        .with_json(
            format!("{tls}/root_ca_certificate"),
            format!("{pki}/ca.pem"),
        )
        .with_json(
            format!("{tls}/connect_certificate"),
            format!("{pki}/{identity}.pem"),
        )
        .with_json(
            format!("{tls}/connect_private_key"),
            format!("{pki}/{identity}.key"),
        )
        .with_json(
            format!("{tls}/listen_certificate"),
            format!("{pki}/{identity}.pem"),
        )
        .with_json(
            format!("{tls}/listen_private_key"),
            format!("{pki}/{identity}.key"),
        )
        .with_json(format!("{tls}/enable_mtls"), true)
        .build()
}

/// The arm's joint states, through one subscription made when the node starts: a subscription
/// declared later, while this peer's links to the others come up, was once given nothing for
/// 20 s (the suite on a loaded host).
type States = hiroz::pubsub::ZSub<
    JointState,
    zenoh::sample::Sample,
    <JointState as hiroz::msg::ZMessage>::Serdes,
>;

fn states(node: &hiroz::node::ZNode) -> hiroz::Result<States> {
    node.create_sub::<JointState>("/joint_states").build()
}

/// The newest joint state: the queued ones are dropped, the next one taken (within 20 s).
async fn measured(states: &States) -> hiroz::Result<JointState> {
    while states.recv_timeout(Duration::ZERO).is_ok() {}
    tokio::time::timeout(Duration::from_secs(20), states.async_recv())
        .await
        .map_err(|_| "no joint state within 20 s")?
}

fn point(positions: Vec<f64>, sec: i32, nanosec: u32) -> JointTrajectoryPoint {
    JointTrajectoryPoint {
        positions,
        time_from_start: RosDuration { sec, nanosec },
        ..Default::default()
    }
}

async fn command(ctx: hiroz::context::ZContext, robot: &str) -> hiroz::Result<()> {
    let node = ctx.create_node("tellegen_commander").build()?;
    let states = states(&node)?;
    let pose = measured(&states).await?;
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
        points: vec![point(target.clone(), 2, 0)],
        ..Default::default()
    };
    // the role's subscription is found through the graph before the first sample goes out
    tokio::time::sleep(Duration::from_secs(1)).await;
    publisher.async_publish(&trajectory).await?;
    // the motion takes 2 s: then the pose, from a subscription made then (no old samples)
    tokio::time::sleep(Duration::from_secs(4)).await;
    let last = measured(&states).await?;
    println!(
        "{{\"names\": {:?}, \"target\": {target:?}, \"last\": {:?}}}",
        pose.name, last.position
    );
    Ok(())
}

/// FollowJointTrajectory as hiroz's generator makes it, but for the cancel service's type
/// hash: hiroz 0.2.1 hashes `action_msgs/srv/CancelGoal` under the name
/// `action_msgs/action/CancelGoal`, which no ROS 2 server uses; this is ROS 2's (Jazzy) hash
/// of the service, as an rmw_zenoh key carries it.
struct FollowJointTrajectory;

type Generated = generated::ros::control_msgs::action::FollowJointTrajectory;

impl ZAction for FollowJointTrajectory {
    type Goal = <Generated as ZAction>::Goal;
    type Result = <Generated as ZAction>::Result;
    type Feedback = <Generated as ZAction>::Feedback;
    fn name() -> &'static str {
        Generated::name()
    }
    fn send_goal_type_info() -> TypeInfo {
        Generated::send_goal_type_info()
    }
    fn get_result_type_info() -> TypeInfo {
        Generated::get_result_type_info()
    }
    fn cancel_goal_type_info() -> TypeInfo {
        TypeInfo::new(
            "action_msgs::srv::dds_::CancelGoal_",
            TypeHash::from_rihs_string(
                "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
            )
            .expect("a RIHS01 hash"),
        )
    }
    fn feedback_type_info() -> TypeInfo {
        Generated::feedback_type_info()
    }
    fn status_type_info() -> TypeInfo {
        Generated::status_type_info()
    }
}

async fn action(ctx: hiroz::context::ZContext, robot: &str) -> hiroz::Result<()> {
    use generated::ros::control_msgs::{FollowJointTrajectoryGoal, JointTolerance};
    let node = ctx.create_node("tellegen_action_client").build()?;
    let states = states(&node)?;
    let client = node
        .create_action_client::<FollowJointTrajectory>(&format!(
            "/tellegen/{robot}/follow_joint_trajectory"
        ))
        .build()?;
    if !client.wait_for_server(Duration::from_secs(20)).await {
        return Err("no FollowJointTrajectory server within 20 s".into());
    }
    // the links to the server settle first: a query sent while this peer's links come up can
    // end before the server's reply arrives ("ended before any response": once in 6 runs on
    // the serial path after 0 s, once in 10 runs of the test on a loaded host after 1 s)
    tokio::time::sleep(Duration::from_secs(3)).await;
    let start = measured(&states).await?;
    let names = start.name.clone();
    let offset =
        |d: [f64; 3]| -> Vec<f64> { start.position.iter().zip(d).map(|(q, d)| q + d).collect() };
    let tolerance = |names: &[String], position: f64| -> Vec<JointTolerance> {
        let tolerance = |name: &String| JointTolerance {
            name: name.clone(),
            position,
            ..Default::default()
        };
        names.iter().map(tolerance).collect()
    };
    let goal = |points: Vec<JointTrajectoryPoint>, names: Vec<String>| FollowJointTrajectoryGoal {
        trajectory: JointTrajectory {
            joint_names: names.clone(),
            points,
            ..Default::default()
        },
        // within 0.05 rad of the planner's setpoints along the way (the arm tracks to about
        // 0.005), within 0.02 rad of the last point at the end
        path_tolerance: tolerance(&names, 0.05),
        goal_tolerance: tolerance(&names, 0.02),
        ..Default::default()
    };
    // the status topic's last word on a goal: hiroz stops routing a goal's statuses once its
    // result is taken, so it is waited for first (up to 20 s)
    let terminal = |w: Option<tokio::sync::watch::Receiver<GoalStatus>>| async move {
        let Some(mut w) = w else { return -1 };
        let ended = |s: &GoalStatus| {
            matches!(
                s,
                GoalStatus::Succeeded | GoalStatus::Canceled | GoalStatus::Aborted
            )
        };
        let waited = tokio::time::timeout(Duration::from_secs(20), w.wait_for(ended))
            .await
            .map(|r| r.map(|s| *s as i32));
        match waited {
            Ok(Ok(s)) => s,
            _ => *w.borrow() as i32,
        }
    };

    // 1. two points, within 0.02 rad of the last
    let target = offset([-0.1, 0.0, 0.1]);
    let points = vec![
        point(offset([-0.05, 0.0, 0.05]), 1, 500_000_000),
        point(target.clone(), 3, 0),
    ];
    let mut handle = client
        .send_goal(goal(points, names.clone()))
        .await
        .map_err(|e| format!("goal 1, send_goal: {e}"))?;
    let mut feedback = handle.feedback().expect("a feedback stream");
    let status = terminal(handle.status_watch()).await;
    let result = handle
        .result_with_timeout(Duration::from_secs(20))
        .await
        .map_err(|e| format!("goal 1, get_result: {e}"))?;
    let mut feedbacks = 0;
    let mut last_error = f64::NAN;
    while let Ok(f) = feedback.try_recv() {
        feedbacks += 1;
        last_error = f
            .error
            .positions
            .iter()
            .fold(0.0, |m: f64, e| m.max(e.abs()));
    }
    let reached = measured(&states).await?;
    let first = format!(
        "{{\"error_code\": {}, \"error_string\": {:?}, \"status\": {}, \"feedbacks\": {feedbacks}, \"last_error\": {last_error}, \"target\": {target:?}, \"last\": {:?}}}",
        result.error_code, result.error_string, status, reached.position
    );

    // 2. a joint the arm does not have: refused
    let mut wrong = names.clone();
    wrong[1] = "elbow".to_owned();
    let refused = client
        .send_goal(goal(vec![point(offset([0.0; 3]), 2, 0)], wrong))
        .await
        .is_err();

    // 3. a slow point, canceled 1 s in: the arm stops where it is
    let far = offset([0.4, 0.0, 0.0]);
    let mut handle = client
        .send_goal(FollowJointTrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: names.clone(),
                points: vec![point(far.clone(), 8, 0)],
                ..Default::default()
            },
            ..Default::default()
        })
        .await
        .map_err(|e| format!("goal 3, send_goal: {e}"))?;
    let status = handle.status_watch();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let canceled = handle
        .cancel()
        .await
        .map_err(|e| format!("goal 3, cancel_goal: {e}"))?;
    let status = terminal(status).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let after = measured(&states).await?;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let later = measured(&states).await?;
    let result = handle
        .result_with_timeout(Duration::from_secs(10))
        .await
        .map_err(|e| format!("goal 3, get_result: {e}"))?;
    println!(
        "{{\"names\": {names:?}, \"start\": {:?}, \"goal\": {first}, \"refused\": {refused}, \"cancel\": {{\"return_code\": {}, \"canceling\": {}, \"error_code\": {}, \"error_string\": {:?}, \"status\": {}, \"far\": {far:?}, \"after\": {:?}, \"later\": {:?}}}}}",
        start.position,
        canceled.return_code,
        canceled.goals_canceling.len(),
        result.error_code,
        result.error_string,
        status,
        after.position,
        later.position
    );
    Ok(())
}

// the generated code's helpers, where it looks for them (hiroz-msgs' crate root)
use hiroz_msgs::size_estimation;

/// control_msgs, as hiroz's code generator makes it from `interfaces/control_msgs`.
#[allow(
    clippy::all,
    dead_code,
    non_snake_case,
    non_camel_case_types,
    unused,
    unexpected_cfgs
)]
mod generated {
    include!(concat!(env!("OUT_DIR"), "/generated.rs"));
}
