//! Key expressions: one per payload type, planes kept apart.

use tellegen_msgs::Source;
use tellegen_msgs::keys::{self, Plane, RobotId, monitor_wildcards};

#[test]
fn keys_have_the_documented_shape() {
    let r = RobotId::new("arm1").unwrap();
    assert_eq!(keys::joint_state(&r).as_str(), "tellegen/arm1/state/joints");
    assert_eq!(keys::setpoint(&r).as_str(), "tellegen/arm1/setpoint");
    assert_eq!(
        keys::torque_command(&r).as_str(),
        "tellegen/arm1/cmd/torque"
    );
    assert_eq!(keys::reactions(&r).as_str(), "tellegen/arm1/reactions");
    assert_eq!(
        keys::servo_status(&r, 3).as_str(),
        "tellegen/arm1/servo/3/status"
    );
    assert_eq!(keys::task(&r).as_str(), "tellegen/arm1/task");
    assert_eq!(keys::task_status(&r).as_str(), "tellegen/arm1/task/status");
    assert_eq!(
        keys::heartbeat(&r, Source::Torque).as_str(),
        "tellegen/arm1/ctl/heartbeat/torque"
    );
    assert_eq!(keys::estop(&r).as_str(), "tellegen/arm1/ctl/estop");
    assert_eq!(keys::torque_command(&r).plane(), Plane::Cmd);
    let alive = keys::alive(&r, Source::Bridge, 2);
    assert_eq!(alive, "tellegen/arm1/ctl/alive/bridge/2");
    assert_eq!(keys::parse_alive(&alive), Some(("arm1", "bridge", 2)));
    assert!(matches(&keys::alive_wildcard(Some(&r)), &alive));
    assert!(matches(&keys::alive_wildcard(None), &alive));
    for bad in [
        "tellegen/arm1/ctl/alive/bridge",
        "tellegen/arm1/ctl/alive/bridge/x",
        "tellegen/arm1/ctl/heartbeat/bridge/0",
        "other/arm1/ctl/alive/bridge/0",
    ] {
        assert_eq!(keys::parse_alive(bad), None, "{bad}");
    }
}

/// Zenoh-style matching of `*` (one chunk) and `**` (any number of chunks), enough for the test.
fn matches(pattern: &str, key: &str) -> bool {
    fn go(p: &[&str], k: &[&str]) -> bool {
        match (p.first(), k.first()) {
            (None, None) => true,
            (Some(&"**"), _) => go(&p[1..], k) || (!k.is_empty() && go(p, &k[1..])),
            (Some(&"*"), Some(_)) => go(&p[1..], &k[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &k[1..]),
            _ => false,
        }
    }
    let (p, k): (Vec<&str>, Vec<&str>) = (pattern.split('/').collect(), key.split('/').collect());
    go(&p, &k)
}

#[test]
fn monitoring_wildcards_never_match_control_traffic() {
    let r = RobotId::new("arm1").unwrap();
    let control = [
        keys::torque_command(&r).to_string(),
        keys::estop(&r).to_string(),
    ];
    let monitored = [
        keys::joint_state(&r).to_string(),
        keys::setpoint(&r).to_string(),
        keys::reactions(&r).to_string(),
        keys::servo_status(&r, 1).to_string(),
        keys::task_status(&r).to_string(),
        keys::heartbeat(&r, Source::Bridge).to_string(),
    ];
    for robot in [Some(&r), None] {
        let w = monitor_wildcards(robot);
        for c in &control {
            assert!(!w.iter().any(|p| matches(p, c)), "{c} matched by {w:?}");
        }
        for m in &monitored {
            assert!(w.iter().any(|p| matches(p, m)), "{m} not matched by {w:?}");
        }
    }
    // each plane's wildcard matches only its own plane
    for p in Plane::ALL {
        for q in Plane::ALL {
            let key = format!("tellegen/arm1/{}/x", q.as_str());
            if p != q {
                assert!(!matches(&p.wildcard(Some(&r)), &key));
            }
        }
    }
}

#[test]
fn robot_ids_are_validated() {
    for bad in ["", "Arm", "a/b", "*", "-x", "a b", &"x".repeat(33)] {
        assert!(RobotId::new(bad).is_err(), "{bad:?}");
    }
    assert!(RobotId::new("paper-arm_2").is_ok());
    assert_eq!(
        RobotId::new("a/b").unwrap_err().to_string(),
        "robot id `a/b`: only a-z, 0-9, `_` and `-` are allowed"
    );
}
