//! The terminal monitor's frame from synthetic messages: joint rows, processes, and a lost
//! process and a silent robot marked as such; undecodable payloads are counted, not shown.

use std::time::{Duration, Instant};

use tellegen_dashboards::top::text;
use tellegen_dashboards::view::View;
use tellegen_msgs::{Header, Heartbeat, JointState, Setpoint, Source, encode};

fn header(source: Source) -> Header {
    Header {
        robot: "arm7".into(),
        source,
        instance: 0,
        seq: 0,
        stamp_ns: 0,
    }
}

#[test]
fn the_frame_shows_joints_processes_and_what_is_lost() {
    let t0 = Instant::now();
    let mut v = View::default();
    v.update(
        &encode(&Heartbeat {
            header: header(Source::Torque),
            rate_hz: 500.0,
            overruns: 3,
            loop_p99_us: 120.0,
        }),
        t0,
    );
    v.update(
        &encode(&JointState {
            header: header(Source::Bridge),
            measured_ns: 0,
            q: vec![0.5, -1.0],
            qd: vec![0.1, 0.0],
            stale: vec![],
        }),
        t0 + Duration::from_secs(4),
    );
    v.update(
        &encode(&Setpoint {
            header: header(Source::Planner),
            lease: 0,
            task: 1,
            t_ns: 0,
            q: vec![0.6, -1.0],
            qd: vec![0.0, 0.0],
            qdd: vec![0.0, 0.0],
        }),
        t0 + Duration::from_secs(4),
    );
    v.update(b"\x03\x00\x63junk", t0);
    assert_eq!(v.undecodable, 1);
    let live = text(&v, t0 + Duration::from_millis(4100), 120, 12);
    assert!(live.contains("arm7  live"), "{live}");
    assert!(live.contains("torque-0") && live.contains("LOST"), "{live}");
    assert!(live.contains("+0.5000   +0.6000   +0.1000"), "{live}");
    let silent = text(&v, t0 + Duration::from_secs(10), 120, 12);
    assert!(silent.contains("DISCONNECTED (silent 6.0 s)"), "{silent}");
    let empty = text(&View::default(), t0, 60, 5);
    assert!(empty.contains("waiting for a set"), "{empty}");
}

#[test]
fn processes_show_from_their_liveliness_tokens() {
    let t0 = Instant::now();
    let mut v = View::default();
    v.token("tellegen/arm7/ctl/alive/bridge/0", true);
    v.token("tellegen/arm7/ctl/alive/planner/0", true);
    v.token("tellegen/arm7/ctl/not-a-token", true);
    assert_eq!(v.undecodable, 1);
    let r = &v.robots["arm7"];
    // declared, no heartbeat yet: alive
    assert!(!r.processes["bridge-0"].lost(t0));
    let frame = text(&v, t0, 100, 8);
    assert!(
        frame.contains("bridge-0") && frame.contains("alive"),
        "{frame}"
    );
    assert!(!frame.contains("LOST"), "{frame}");
    // a heartbeat, then silence with the token still there: a stalled process
    v.update(
        &encode(&Heartbeat {
            header: header(Source::Bridge),
            rate_hz: 500.0,
            overruns: 0,
            loop_p99_us: 40.0,
        }),
        t0,
    );
    let bridge = &v.robots["arm7"].processes["bridge-0"];
    assert!(!bridge.lost(t0 + Duration::from_secs(2)));
    assert!(bridge.lost(t0 + Duration::from_secs(4)));
    // the token goes: lost at once
    v.token("tellegen/arm7/ctl/alive/planner/0", false);
    assert!(v.robots["arm7"].processes["planner-0"].lost(t0));
    let frame = text(&v, t0, 100, 8);
    assert!(frame.contains("planner-0    LOST"), "{frame}");
}
