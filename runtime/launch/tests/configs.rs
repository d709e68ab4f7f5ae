//! The shipped set files parse and say what their comments say; the defaults are stated once (in
//! each section's `Default`) and `configs/sim.toml` documents exactly them; settings that only make
//! sense together are refused together, naming the key.

use std::path::Path;

use tellegen_launch::SetConfig;
use tellegen_servo_bridge::Bus;
use tellegen_transport::{Local, Mode};

fn shipped(name: &str) -> SetConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    SetConfig::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn parse(text: &str) -> Result<SetConfig, String> {
    SetConfig::parse(text, "test.toml", None).map_err(|e| e.to_string())
}

#[test]
fn the_three_host_cell_is_a_set_of_router_clients_at_a_rate_its_bus_carries() {
    let cell = shipped("cell.toml");
    assert_eq!(cell.robot.as_str(), "arm1");
    assert_eq!(cell.transport.zenoh.mode, Mode::Client);
    assert_eq!(cell.transport.zenoh.connect, ["tcp/192.168.1.20:7447"]);
    assert!(cell.transport.zenoh.listen.is_empty());
    assert!(matches!(cell.bridge.bus, Bus::Serial { baud: 115_200, .. }));
    assert_eq!(cell.bridge.rate_hz, 100.0);
    assert_eq!(cell.bridge.command_timeout_ms, 12.0);
    // its bus cycle, which the timeout covers
    let cycle = cell.bridge.bus_cycle(3).unwrap().as_secs_f64();
    assert!((cycle - 110.0 * 10.0 / 115_200.0).abs() < 1e-9, "{cycle}");
}

#[test]
fn the_real_arm_set_is_position_mode_at_a_rate_an_ftdi_adapter_at_1_ms_carries() {
    let arm = shipped("herkulex-arm.toml");
    assert!(matches!(arm.bridge.bus, Bus::Serial { baud: 666_666, .. }));
    assert_eq!(arm.bridge.mode, tellegen_servo_bridge::Mode::Position);
    assert!(!arm.bridge.position_feedforward);
    assert!(arm.task.is_none(), "a real arm does not move on `up`");
    // its rate, through an FTDI adapter at 1 ms; not at the factory 16 ms
    arm.bridge.check_rate(3, 666_666, 1e-3).unwrap();
    let e = arm.bridge.check_rate(3, 666_666, 16e-3).unwrap_err();
    assert!(e.to_string().contains("set it to 1 ms"), "{e}");
}

#[test]
fn servos_are_mapped_to_joints_by_the_models_joint_names() {
    // written in another order than the joints': put in joint order
    let set = parse(
        "robot = \"a\"\n[[bridge.servo]]\njoint = \"joint3\"\nid = 7\n\
         [[bridge.servo]]\njoint = \"joint1\"\nid = 5\ndirection = -1\n\
         [[bridge.servo]]\njoint = \"joint2\"\nid = 6\n",
    )
    .unwrap();
    let ids: Vec<u8> = set.joints().iter().map(|j| j.id).collect();
    assert_eq!(ids, [5, 6, 7]);
    assert_eq!(set.joints()[0].direction, -1.0);
    for (body, needles) in [
        (
            "[[bridge.servo]]\njoint = \"elbow\"\nid = 1\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\n",
            vec![
                "bridge.servo[0].joint",
                "\"elbow\" is not a joint of the model (joint1, joint2, joint3)",
            ],
        ),
        (
            "[[bridge.servo]]\njoint = \"joint1\"\nid = 1\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\n",
            vec![
                "bridge.servo[1].joint",
                "missing: 1 of the tables name their joint",
            ],
        ),
        (
            "[[bridge.servo]]\njoint = \"joint1\"\nid = 1\n[[bridge.servo]]\njoint = \"joint1\"\nid = 2\n[[bridge.servo]]\njoint = \"joint3\"\nid = 3\n",
            vec!["bridge.servo[1].joint", "\"joint1\" is driven twice"],
        ),
        (
            "[[bridge.servo]]\nid = 1\ndirectoin = -1\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\n",
            vec!["directoin"],
        ),
    ] {
        let e = parse(&format!("robot = \"a\"\n{body}")).unwrap_err();
        for n in needles {
            assert!(e.contains(n), "{body}: `{n}` missing from {e}");
        }
    }
}

#[test]
fn a_set_of_only_a_robot_is_what_sim_toml_documents_but_its_task() {
    let file = shipped("sim.toml");
    let bare = parse("robot = \"arm1\"\n").unwrap();
    assert_eq!(bare.robot, file.robot);
    assert_eq!(bare.model, file.model);
    assert_eq!(bare.transport, file.transport);
    assert_eq!(bare.torque, file.torque);
    assert_eq!(bare.planner, file.planner);
    assert_eq!(bare.bridge, file.bridge);
    assert_eq!(bare.restart, file.restart);
    assert!(bare.task.is_none() && file.task.is_some());
    // and the embedded set is the shipped file
    let builtin = SetConfig::sim().unwrap();
    assert_eq!(builtin.bridge, file.bridge);
    assert_eq!(builtin.task, file.task);
    assert_eq!(builtin.q0, file.q0);
}

#[test]
fn settings_that_only_make_sense_together_are_refused_by_key() {
    for (body, key, needles) in [
        // the case the old parser took: 500 Hz on a 115 200 baud bus, 3 ms
        (
            "[bridge]\nbus = \"serial:///dev/ttyUSB0?baud=115200\"\n",
            "bridge.rate_hz",
            vec![
                "500 Hz is more than the bus carries",
                "9.55 ms",
                "at most 104 Hz",
            ],
        ),
        // behind an FTDI adapter each read waits for its latency timer
        (
            "[bridge]\nbus = \"sim://?baud=666666&ftdi_latency_ms=16\"\nrate_hz = 100\n",
            "bridge.rate_hz",
            vec![
                "100 Hz is more than the bus carries",
                "64.30 ms",
                "its 16 ms latency timer",
                "set it to 1 ms",
                "at most 15 Hz",
            ],
        ),
        (
            "[bridge]\nbus = \"serial:///dev/ttyUSB0?baud=115200&ftdi_latency_ms=0\"\n",
            "bridge.bus",
            vec!["ftdi_latency_ms=\"0\": expected 1..=255 [ms]"],
        ),
        // the torque loop closes through the joint states: 30 Hz is too slow for omega 15
        (
            "[torque]\nstale_after_ms = 100\n[planner]\nstate_timeout_ms = 100\n[bridge]\nbus = \"ideal\"\nrate_hz = 30\ncommand_timeout_ms = 40\nbrake_after_ms = 80\n",
            "torque.omega",
            vec![
                "omega T = 0.50, beyond 0.4",
                "Lower torque.omega to 12.0 rad/s",
            ],
        ),
        (
            "[bridge]\nbus = \"sim://?baud=115200\"\nrate_hz = 100\n",
            "bridge.command_timeout_ms",
            vec!["3 ms is shorter than one bus cycle", "9.55 ms"],
        ),
        (
            "[bridge]\ncommand_timeout_ms = 2\n",
            "bridge.command_timeout_ms",
            vec!["not longer than one torque period", "2.00 ms"],
        ),
        (
            "[planner]\nrate_hz = 200\n[bridge]\nmode = \"position\"\n",
            "bridge.command_timeout_ms",
            vec!["one planner period", "5.00 ms"],
        ),
        (
            "[bridge]\nposition_gain_scale = 0\n",
            "bridge.position_gain_scale",
            vec!["0 is out of range 0.001..=1000000"],
        ),
        (
            "[torque]\nstale_after_ms = 5\n[bridge]\nbus = \"ideal\"\nrate_hz = 100\ncommand_timeout_ms = 12\n",
            "torque.stale_after_ms",
            vec!["not longer than one bridge cycle", "10.00 ms"],
        ),
        (
            "[planner]\nstate_timeout_ms = 8\n[bridge]\nbus = \"ideal\"\nrate_hz = 100\ncommand_timeout_ms = 12\n",
            "planner.state_timeout_ms",
            vec!["not longer than one bridge cycle", "10.00 ms"],
        ),
        (
            "[task]\nto = [269.0, 155.0]\ntime_s = 2.0\ntolerance = { goal_mm = 0 }\n",
            "task.tolerance.goal_mm",
            vec!["0 is out of range"],
        ),
        (
            "[task]\nto = [269.0, 155.0]\ntime_s = 2.0\ntolerance = { tracking = 0.1 }\n",
            "task.tolerance.tracking",
            vec!["unknown field `tracking`"],
        ),
    ] {
        let e = parse(&format!("robot = \"a\"\n{body}")).unwrap_err();
        assert!(e.contains(&format!("`{key}`")), "{body}: {e}");
        for n in needles {
            assert!(e.contains(n), "{body}: `{n}` missing from {e}");
        }
    }
    // what the bus carries is accepted
    parse("robot = \"a\"\n[bridge]\nbus = \"sim://?baud=115200\"\nrate_hz = 100\ncommand_timeout_ms = 10\n")
        .unwrap();
}

#[test]
fn a_set_secured_without_access_control_is_refused() {
    let dir = std::env::temp_dir().join(format!("tellegen-secured-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let hosts = ["127.0.0.1".to_owned()];
    tellegen_transport::pki::issue(&dir.join("pki"), &["bridge".into()], &hosts, 1).unwrap();
    let secured =
        "robot = \"a\"\n[zenoh]\nlisten = [\"quic/127.0.0.1:5\"]\n[zenoh.tls]\ndir = \"pki\"\n";
    let e = SetConfig::parse(secured, "secured.toml", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`zenoh.access_control`") && e.contains("needs its access control too"),
        "{e}"
    );
    // with it, the same set is accepted
    let acl = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/access-control.json5");
    std::fs::copy(acl, dir.join("access-control.json5")).unwrap();
    let with_acl = secured.replace(
        "[zenoh.tls]",
        "access_control = \"access-control.json5\"\n[zenoh.tls]",
    );
    let set =
        SetConfig::parse(&with_acl, "secured.toml", Some(&dir)).unwrap_or_else(|e| panic!("{e}"));
    // its control loop runs over Zenoh, under the access control; shared memory, open to every
    // process of the user, only where the file says it trusts them
    assert_eq!(set.transport.local, Local::Zenoh);
    let on_shm = with_acl.replace("robot = \"a\"\n", "robot = \"a\"\ntransport = \"auto\"\n");
    let e = SetConfig::parse(&on_shm, "secured.toml", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`transport`") && e.contains("shared_memory_trusts_same_user = true"),
        "{e}"
    );
    let e = set
        .control_loop_override(Local::Iceoryx2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`--transport`"), "{e}");
    let trusted = on_shm.replace(
        "transport = \"auto\"\n",
        "transport = \"auto\"\nshared_memory_trusts_same_user = true\n",
    );
    let set = SetConfig::parse(&trusted, "secured.toml", Some(&dir)).unwrap();
    assert_eq!(set.transport.local, Local::Auto);
    assert_eq!(
        set.control_loop_override(Local::Iceoryx2).unwrap(),
        Local::Iceoryx2
    );
    // an unsecured set keeps shared memory by default
    let plain = SetConfig::parse("robot = \"a\"\n", "plain.toml", None).unwrap();
    assert_eq!(plain.transport.local, Local::Auto);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `[joints] armature = [...]` gives the model rotor inertias, `acceleration = [...]` the
/// planner's limits (URDF has no element for either); a wrong count or a bad value is refused by
/// key.
#[test]
fn a_set_file_gives_the_model_its_rotor_inertias_and_acceleration_limits() {
    let set = parse(
        "robot = \"a\"\n[joints]\narmature = [0.01, 0.02, 0.005]\nacceleration = [3.0, 4.0, 5.0]\n",
    )
    .unwrap();
    let acc: Vec<Option<f64>> = set
        .model
        .joints
        .iter()
        .map(|j| j.limits.acceleration)
        .collect();
    assert_eq!(acc, [Some(3.0), Some(4.0), Some(5.0)]);
    let a: Vec<f64> = set.model.joints.iter().map(|j| j.drive.armature).collect();
    assert_eq!(a, [0.01, 0.02, 0.005]);
    // the torque process's model is the set's: its inverse dynamics carry the rotors
    let mut data = tellegen_dynamics::Data::new(&set.model);
    let m = tellegen_dynamics::mass_matrix(&set.model, &mut data, &[0.1, 0.2, 0.3])
        .unwrap()
        .clone();
    let bare = SetConfig::sim().unwrap().model;
    let m0 = tellegen_dynamics::mass_matrix(&bare, &mut data, &[0.1, 0.2, 0.3]).unwrap();
    assert!(((&m - m0)[(1, 1)] - 0.02).abs() < 1e-15);
    for (body, key, needle) in [
        (
            "armature = [0.01, 0.02]\n",
            "joints.armature",
            "one value per joint: the model has 3",
        ),
        (
            "armature = [0.01, -0.02, 0.0]\n",
            "joints.armature",
            "armature[1]",
        ),
        (
            "acceleration = [1.0, 0.0, 1.0]\n",
            "joints.acceleration",
            "acceleration[1]",
        ),
    ] {
        let e = parse(&format!("robot = \"a\"\n[joints]\n{body}")).unwrap_err();
        assert!(e.contains(key) && e.contains(needle), "{e}");
    }
}

#[test]
fn a_ros2_section_is_checked_key_by_key_and_defaults_to_rmw_zenohds_router() {
    let set = parse("robot = \"a\"\n[ros2]\n").unwrap();
    let r = set.ros2.expect("the section");
    assert_eq!(r.connect, ["tcp/localhost:7447"]);
    assert_eq!((r.domain_id, r.namespace.as_str()), (0, "/"));
    assert_eq!(r.distro, tellegen_ros2::wire::Distro::Jazzy);
    let humble = parse("robot = \"a\"\n[ros2]\ndistro = \"humble\"\n").unwrap();
    assert_eq!(
        humble.ros2.unwrap().distro,
        tellegen_ros2::wire::Distro::Humble
    );
    assert!(parse("robot = \"a\"\n").unwrap().ros2.is_none());
    for (body, key) in [
        ("namespace = \"arm\"", "ros2.namespace"),
        ("rate_hz = -1.0", "ros2.rate_hz"),
        ("domain_id = 300", "ros2.domain_id"),
        ("connect = []", "ros2.connect"),
        ("domain = 3", "domain"),
        ("distro = \"foxy\"", "distro"),
    ] {
        let e = parse(&format!("robot = \"a\"\n[ros2]\n{body}\n")).unwrap_err();
        assert!(e.contains(key), "{body}: {e}");
    }
}
