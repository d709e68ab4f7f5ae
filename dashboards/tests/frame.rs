//! The web dashboard's frames from synthetic messages on the paper's arm: the pose is the
//! model's forward kinematics, the predicted torque its inverse dynamics at the setpoint, the
//! tool paths restart with each task and thin out to 1 mm steps, servo flags are named, a silent
//! robot is not live, and joints that do not fit the model give no pose.

use std::path::Path;
use std::time::{Duration, Instant};

use tellegen_dashboards::frame::{Framer, PATH_POINTS, PATH_STEP_M};
use tellegen_dashboards::view::View;
use tellegen_dynamics::{Data, Validation, inverse_dynamics, load_model};
use tellegen_msgs::{
    ControlMode, Header, JointState, ServoStatus, Setpoint, Source, TorqueCommand, encode,
};

fn header(source: Source) -> Header {
    Header {
        robot: "arm9".into(),
        source,
        instance: 0,
        seq: 0,
        stamp_ns: 0,
    }
}

fn model() -> tellegen_dynamics::Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml");
    load_model(&path, Validation::default()).unwrap()
}

fn state(q: [f64; 3]) -> Vec<u8> {
    encode(&JointState {
        header: header(Source::Bridge),
        measured_ns: 0,
        q: q.to_vec(),
        qd: vec![0.1, -0.2, 0.3],
        stale: vec![],
    })
}

fn setpoint(task: u64, q: [f64; 3]) -> Vec<u8> {
    encode(&Setpoint {
        header: header(Source::Planner),
        lease: 0,
        task,
        t_ns: 0,
        q: q.to_vec(),
        qd: vec![0.5, -0.4, 0.2],
        qdd: vec![1.0, 2.0, -3.0],
    })
}

#[test]
fn frames_carry_the_models_pose_and_prediction() {
    let t0 = Instant::now();
    let mut view = View::default();
    let mut framer = Framer::new(model());
    view.update(&state([0.0, 0.0, 0.0]), t0);
    let q_plan = [0.3, -0.5, 0.7];
    view.update(&setpoint(1, q_plan), t0);
    view.update(
        &encode(&TorqueCommand {
            header: header(Source::Torque),
            mode: ControlMode::ComputedTorque,
            state_seq: 0,
            lease: 0,
            tau: vec![0.1, 0.2, 0.3],
            q_d: q_plan.to_vec(),
            qd_d: vec![0.0; 3],
        }),
        t0,
    );
    view.update(
        &encode(&ServoStatus {
            header: header(Source::Bridge),
            servo_id: 2,
            temperature_raw: 81,
            voltage_v: 7.4,
            status_error: 0x14,
            status_detail: 0x40,
            checksum_errors: 3,
            timeouts: 1,
            torque_on: false,
        }),
        t0,
    );
    let f = framer.frame(&view, t0 + Duration::from_millis(100), 2);
    assert_eq!((f.seq, f.peers), (1, 2));
    let r = &f.robots[0];
    assert_eq!(r.id, "arm9");
    assert!(r.live);
    assert_eq!(r.mode.as_deref(), Some("ComputedTorque"));
    let pose = r.pose.as_ref().unwrap();
    // q = 0: the links along x at the height d_1 = 0.15 m; tool a_3 = 0.1 m beyond joint 3
    let expect = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.15],
        [0.15, 0.0, 0.15],
        [0.25, 0.0, 0.15],
        [0.35, 0.0, 0.15],
    ];
    assert_eq!(pose.measured.len(), expect.len());
    for (p, e) in pose.measured.iter().zip(expect) {
        for k in 0..3 {
            assert!((f64::from(p[k]) - e[k]).abs() < 1e-4, "{p:?} vs {e:?}");
        }
    }
    // planned tool point: the planar sum of the link vectors at q_plan
    let (a, b, c) = (
        q_plan[0],
        q_plan[0] + q_plan[1],
        q_plan[0] + q_plan[1] + q_plan[2],
    );
    let x = 0.15 * a.cos() + 0.1 * b.cos() + 0.1 * c.cos();
    let y = 0.15 * a.sin() + 0.1 * b.sin() + 0.1 * c.sin();
    let tool = pose.planned.last().unwrap();
    assert!((f64::from(tool[0]) - x).abs() < 1e-4 && (f64::from(tool[1]) - y).abs() < 1e-4);
    // T_pred = ID(q_d, q_d', q_d'')
    let m = model();
    let mut data = Data::new(&m);
    let tau = inverse_dynamics(
        &m,
        &mut data,
        &q_plan,
        &[0.5, -0.4, 0.2],
        &[1.0, 2.0, -3.0],
        None,
    )
    .unwrap()
    .clone();
    for (i, j) in r.joints.iter().enumerate() {
        assert!((j.tau_pred.unwrap() - tau[i]).abs() < 1e-12);
        assert_eq!(j.tau_cmd, Some([0.1, 0.2, 0.3][i]));
        assert!((j.error.unwrap() - q_plan[i]).abs() < 1e-15);
        assert_eq!(j.force, None, "no reactions yet");
    }
    let s = &r.servos[0];
    assert_eq!(s.errors, ["TEMPERATURE", "OVERLOAD"]);
    assert_eq!(s.details, ["MOTOR_ON"]);
    assert!(!s.torque_on);
    // silent for 2 s: not live, with the silence measured
    let f = framer.frame(&view, t0 + Duration::from_secs(2), 0);
    assert!(!f.robots[0].live);
    assert!((f.robots[0].silent_s.unwrap() - 2.0).abs() < 1e-6);
    // JSON the page reads, points short (0.1 mm)
    let text = serde_json::to_string(&f).unwrap();
    assert!(text.contains("[0.35,0.0,0.15]"), "{text}");
}

#[test]
fn tool_paths_restart_with_each_task_and_keep_millimetre_steps() {
    let t0 = Instant::now();
    let mut view = View::default();
    let mut framer = Framer::new(model());
    let frame_at = |framer: &mut Framer, view: &View| {
        framer
            .frame(view, t0, 1)
            .robots
            .remove(0)
            .pose
            .unwrap()
            .path_planned
    };
    // 0.1 mrad steps of joint 1 move the tool 0.035 mm: most frames add no point
    for k in 0..200 {
        view.update(&setpoint(7, [k as f64 * 1e-4, 0.0, 0.0]), t0);
        frame_at(&mut framer, &view);
    }
    let path = frame_at(&mut framer, &view);
    // 200 * 0.035 mm = 7 mm of arc: one point per 1 mm, and the first
    assert!((7..=8).contains(&path.len()), "{}", path.len());
    for w in path.windows(2) {
        let d: f64 = (0..3).map(|k| f64::from(w[0][k] - w[1][k]).powi(2)).sum();
        assert!(d.sqrt() >= PATH_STEP_M - 1e-4, "{w:?}");
    }
    // a new task starts a new path
    view.update(&setpoint(8, [1.0, 0.0, 0.0]), t0);
    assert_eq!(frame_at(&mut framer, &view).len(), 1);
    // the length is capped: big steps, more than PATH_POINTS of them
    for k in 0..PATH_POINTS + 50 {
        let q = if k % 2 == 0 { 0.0 } else { 0.5 };
        view.update(&setpoint(8, [q, 0.0, 0.0]), t0);
        frame_at(&mut framer, &view);
    }
    assert_eq!(frame_at(&mut framer, &view).len(), PATH_POINTS);
    // joints that do not fit the model: no pose, but the rows
    let mut other = View::default();
    other.update(
        &encode(&JointState {
            header: header(Source::Bridge),
            measured_ns: 0,
            q: vec![0.0; 5],
            qd: vec![0.0; 5],
            stale: vec![],
        }),
        t0,
    );
    let f = framer.frame(&other, t0, 1);
    assert!(f.robots[0].pose.is_none());
    assert_eq!(f.robots[0].joints.len(), 5);
}
