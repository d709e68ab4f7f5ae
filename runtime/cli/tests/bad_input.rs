//! The bad-input catalogue, at the edges a user or a network reaches:
//! * command lines and files (model, set, recording) given to `tellegen`: each gets its clear
//!   error, naming what is wrong, and a failure status; none panics;
//! * garbage on the wire of a running set (another wire version, another kind, cut off, the
//!   wrong joint count, not finite, absurd values) on the joint-state, setpoint, torque-command
//!   and e-stop keys: the set keeps running, counts what it refused, and its next task completes;
//! * a forger of the same user publishing well-formed torque commands that answer the newest
//!   joint state but lack the bridge's lease: ignored and counted, the arm holds its pose.
//!
//! The parsers' and decoders' own catalogues and properties are in `runtime/dynamics/tests/`
//! (`bad_models.rs`, `parsers_never_panic.rs`), `runtime/msgs/tests/fuzz.rs` and
//! `servo-bridge/herkulex/tests/protocol.rs`; bad set files in `daemon.rs`.

use std::time::{Duration, Instant};

use tellegen_e2e::{Binary, case_study_set, free_port, signal, temp_dir};
use tellegen_msgs::{Header, JointState, Setpoint, Source, TorqueCommand, decode, encode};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

#[test]
fn bad_command_lines_and_files_get_clear_errors_and_never_panic() {
    let tmp = temp_dir("bad-input");
    let not_toml = tmp.join("model.toml");
    std::fs::write(
        &not_toml,
        "convention = \"modified\"\n[[links]]\ntype = \"twisty\"\n",
    )
    .unwrap();
    let no_task = tmp.join("no-task.toml");
    std::fs::write(&no_task, "robot = \"e2e-no-task\"\n").unwrap();
    let no_task = no_task.to_str().unwrap().to_owned();
    let not_mcap = tmp.join("run.mcap");
    std::fs::write(&not_mcap, b"\x89MCAP0\r\nshort").unwrap();
    let (not_toml, not_mcap) = (not_toml.to_str().unwrap(), not_mcap.to_str().unwrap());
    let ep = "tcp/127.0.0.1:1";
    let tmp_str = tmp.to_str().unwrap();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["frobnicate"],
            vec!["unrecognized subcommand", "frobnicate"],
        ),
        (
            vec!["move", "--to", "1", "--connect", ep],
            vec!["--to", "expected 2"],
        ),
        (
            vec!["move", "--to", "1,x", "--connect", ep],
            vec!["--to", "`x` is not a number"],
        ),
        (
            vec!["move", "--to", "1,2", "--in", "fast", "--connect", ep],
            vec!["--in", "`fast` is not a duration"],
        ),
        (
            vec!["move", "--to", "1,2", "--robot", "e2e-nowhere"],
            vec![
                "no set of robot `e2e-nowhere` is running on this host",
                "--connect",
            ],
        ),
        (
            vec!["dashboard", "--rate", "0", "--connect", ep],
            vec!["--rate 0", "between 0.5 and 100"],
        ),
        (
            vec!["dashboard", "--listen", "nowhere", "--connect", ep],
            vec!["--listen", "nowhere"],
        ),
        (
            vec!["mirror", "--rate", "nan", "--connect", ep],
            vec!["--rate NaN"],
        ),
        (vec!["record", "--connect", ep], vec!["--output"]),
        (
            vec!["record", "-o", "/tmp/x.mcap", "--connect", "udp/1.2.3.4:5"],
            vec!["udp/1.2.3.4:5", "not built in"],
        ),
        (
            vec!["up", "--ready-timeout", "x"],
            vec!["--ready-timeout", "'x'"],
        ),
        (
            vec!["up", "--config", "/nonexistent.toml"],
            vec!["/nonexistent.toml"],
        ),
        (
            vec!["up", "--once", "--config", &no_task],
            vec!["no-task.toml has no [task]", "tellegen move"],
        ),
        (
            vec!["servos", "scan", "--bus", "sim://?baud=115200"],
            vec!["servos scan needs a serial bus"],
        ),
        (
            vec![
                "servos",
                "scan",
                "--bus",
                "serial:///dev/null",
                "--baud",
                "9600",
            ],
            vec!["--baud 9600", "not a rate a DRS-0101 can be set to"],
        ),
        (
            vec![
                "servos",
                "scan",
                "--bus",
                "serial:///dev/null",
                "--ids",
                "9-2",
            ],
            vec!["--ids", "expected FROM-TO"],
        ),
        (
            vec!["plot", "/nonexistent.mcap"],
            vec!["/nonexistent.mcap", "No such file"],
        ),
        (
            vec!["plot", "README.md"],
            vec!["README.md", "not an MCAP file"],
        ),
        (vec!["plot", not_mcap], vec!["run.mcap"]),
        (
            vec!["replay", not_mcap, "--listen", ep],
            vec!["run.mcap", "no message to replay", "cut off at byte 8"],
        ),
        (
            vec!["closed-form", "--model", not_toml],
            vec!["model.toml", "twisty"],
        ),
        (
            vec!["certs", "--out", tmp_str, "Bad/Id"],
            vec!["identity `Bad/Id`", "a-z, 0-9"],
        ),
        (
            vec!["certs", "--out", tmp_str, "--host", ""],
            vec!["host ``", "not a host name"],
        ),
        (
            vec!["up", "--only", "bridge,bogus"],
            vec!["--only", "unknown process `bogus`"],
        ),
        (
            vec!["planner", "--robot", "arm/1"],
            vec!["--robot", "arm/1"],
        ),
        (
            vec!["top", "--robot", "a1", "--robot", "a2", "--once", "1"],
            vec!["--robot given more than once", "only the planner"],
        ),
        (vec!["router"], vec!["needs an endpoint to listen on"]),
        (
            vec!["closed-form", "--format", "pdf"],
            vec!["--format", "pdf", "possible values"],
        ),
        (
            vec!["dynamics", "--model", not_toml, "--states", "x.json"],
            vec!["model.toml"],
        ),
    ];
    for (args, fragments) in cases {
        let out = tellegen().run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        for f in &fragments {
            assert!(err.contains(f), "{args:?}: `{f}` not in: {err}");
        }
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

fn header(robot: &str) -> Header {
    Header {
        robot: robot.into(),
        source: Source::Cli,
        instance: 9,
        seq: 0,
        stamp_ns: 0,
    }
}

#[test]
fn garbage_on_the_wire_leaves_a_running_set_running() {
    let tmp = temp_dir("garbage");
    let robot = "e2e-garbage";
    let set = case_study_set(&tmp, robot);
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // no --once: the set runs on after its task, as on a real cell
    let mut up = tellegen().spawn(&["up", "--config", &set, "--listen", &endpoint]);
    up.wait_for(Duration::from_secs(30), |l| l.contains("task 1: Completed"));

    let state = JointState {
        header: header(robot),
        measured_ns: 0,
        q: vec![0.1, 0.2, 0.3],
        qd: vec![0.0; 3],
        stale: vec![],
    };
    let setpoint = Setpoint {
        header: header(robot),
        task: 99,
        t_ns: 0,
        lease: 0,
        q: vec![0.1, 0.2, 0.3],
        qd: vec![0.0; 3],
        qdd: vec![0.0; 3],
    };
    let command = TorqueCommand {
        header: header(robot),
        mode: tellegen_msgs::ControlMode::ComputedTorque,
        state_seq: 0,
        lease: 0,
        tau: vec![0.0; 3],
        q_d: vec![0.0; 3],
        qd_d: vec![0.0; 3],
    };
    let mut wrong_version = encode(&state);
    wrong_version[0] = 0x7f;
    let mut cut = encode(&command);
    cut.truncate(cut.len() - 5);
    let garbage: Vec<(String, Vec<u8>)> = [
        ("state/joints", Vec::new()),
        ("state/joints", b"\xff\xff\xff\xff\xff".to_vec()),
        ("state/joints", wrong_version),
        ("state/joints", encode(&setpoint)), // another kind on the key
        (
            "state/joints",
            encode(&JointState {
                q: vec![0.1, 0.2],
                qd: vec![0.0; 2],
                ..state.clone()
            }),
        ),
        (
            "state/joints",
            encode(&JointState {
                q: vec![f64::NAN, 0.2, 0.3],
                ..state.clone()
            }),
        ),
        (
            "setpoint",
            encode(&Setpoint {
                qdd: vec![f64::INFINITY, 0.0, 0.0],
                ..setpoint.clone()
            }),
        ),
        ("cmd/torque", cut),
        (
            "cmd/torque",
            encode(&TorqueCommand {
                tau: vec![f64::NAN; 3],
                ..command.clone()
            }),
        ),
        (
            "cmd/torque",
            encode(&TorqueCommand {
                tau: vec![1e9; 3],
                ..command.clone()
            }),
        ),
        (
            "cmd/torque",
            encode(&TorqueCommand {
                tau: vec![0.0; 7],
                ..command.clone()
            }),
        ),
        ("ctl/estop", b"\x03\x00\x09garbage".to_vec()),
    ]
    .into_iter()
    .map(|(k, v)| (format!("tellegen/{robot}/{k}"), v))
    .collect();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let (moved, forged) = rt.block_on(async {
        let mut config = zenoh::Config::default();
        config
            .insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
            .unwrap();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        let session = zenoh::open(config).await.unwrap();
        // 0.5 s of it, every kind 50 times
        for _ in 0..50 {
            for (key, payload) in &garbage {
                session.put(key.as_str(), payload.clone()).await.unwrap();
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        // the forger: 1.1 N m per joint at about 1 kHz for 1 s, each command answering the
        // newest joint state, with a guessed lease
        let states = session
            .declare_subscriber(format!("tellegen/{robot}/state/joints"))
            .await
            .unwrap();
        let q = |sample: zenoh::sample::Sample| {
            decode::<JointState>(&sample.payload().to_bytes()).unwrap()
        };
        let first = q(states.recv_async().await.unwrap());
        let mut forged = TorqueCommand {
            lease: 0x5eed_5eed_5eed_5eed,
            tau: vec![1.1; 3],
            ..command.clone()
        };
        let (mut moved, mut sent) = (0.0f64, 0u64);
        let until = Instant::now() + Duration::from_secs(1);
        while Instant::now() < until {
            while let Ok(Some(sample)) = states.try_recv() {
                let s = q(sample);
                forged.state_seq = s.header.seq;
                let d = s.q.iter().zip(&first.q).map(|(a, b)| (a - b).abs());
                moved = d.fold(moved, f64::max);
            }
            forged.header.seq += 1;
            let key = format!("tellegen/{robot}/cmd/torque");
            session.put(key, encode(&forged)).await.unwrap();
            sent += 1;
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        session.close().await.unwrap();
        (moved, sent)
    });
    println!("forger: {forged} commands in 1 s, the arm moved {moved:.2e} rad");
    // holding: a count or two of the servos' encoders (5.7 mrad each); unleased, the same forger
    // moved joint 1 by 3.86 rad
    assert!(moved < 0.02, "the forger moved the arm {moved} rad");
    // still running: the next task completes
    let out = tellegen().run(&[
        "move",
        "--config",
        &set,
        "--connect",
        &endpoint,
        "--to",
        "233,-172",
        "--in",
        "2s",
        "--wait",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("Completed"),
        "{text}\n{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        up.log_so_far()
    );
    signal(up.pid(), "-INT");
    let (status, log) = up.finish(Duration::from_secs(30));
    assert!(status.success(), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        log.contains("restarts bridge 0 torque 0 planner 0"),
        "{log}"
    );
    // what was refused, said where it was refused
    for refused in [
        "ignored without the lease: ",
        "joint state with 2 / 2 values for 3 joints (or not finite) dropped",
        "joint state with 3 / 3 values for 3 joints (or not finite) dropped",
        // (a forged setpoint carries no setpoint lease: it goes no further)
        "ignored without the setpoint lease",
    ] {
        assert!(log.contains(refused), "`{refused}` not in {log}");
    }
    let bridge = log
        .lines()
        .find(|l| l.contains("[bridge] bridge: "))
        .unwrap_or_else(|| panic!("no bridge report in {log}"));
    // the commands decoded but carried no lease: none reached the range checks
    let refused: u64 = bridge
        .split(" without the lease")
        .next()
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no refused count in {bridge}"));
    println!("garbage on the wire: {bridge}");
    // the forger's and the garbage's (150) well-formed commands
    assert!(refused >= forged * 9 / 10, "{forged} forged: {bridge}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
