//! Golden wire vectors: the exact bytes of one message of every type. A failure here is a protocol
//! change: bump `WIRE_VERSION`, do not edit the bytes.

use tellegen_msgs::*;

fn header(seq: u64) -> Header {
    Header {
        robot: "arm1".into(),
        source: Source::Bridge,
        instance: 2,
        seq,
        stamp_ns: 1_000_000_007,
    }
}

// Header bytes: "arm1" (length 4), Bridge = 2, instance 2, seq (varint), stamp 1_000_000_007
// (varint 87 94 eb dc 03).

fn hexd(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn joint_state_bytes() {
    let m = JointState {
        header: header(5),
        measured_ns: 300,
        q: vec![0.5, -1.0],
        qd: vec![0.0],
        stale: vec![false, true],
    };
    let bytes = encode(&m);
    // prefix | header | measured_ns 300 | q: len 2, 0.5, -1.0 | qd: len 1, 0.0 | stale: len 2,
    // false, true
    let want = "07 00 01 04 61 72 6d 31 02 02 05 87 94 eb dc 03 ac 02 \
                02 00 00 00 00 00 00 e0 3f 00 00 00 00 00 00 f0 bf 01 00 00 00 00 00 00 00 00 \
                02 00 01";
    assert_eq!(
        hexd(&bytes),
        want.split_whitespace().collect::<Vec<_>>().join(" ")
    );
    assert_eq!(decode::<JointState>(&bytes).unwrap(), m);
}

#[test]
fn every_type_has_a_pinned_encoding() {
    let h = header(1);
    let cases: Vec<(u8, Vec<u8>, &str)> = vec![
        (
            13,
            encode(&RecoverRequest { header: h.clone() }),
            "07 00 0d 04 61 72 6d 31 02 02 01 87 94 eb dc 03",
        ),
        (
            14,
            encode(&RecoverReply {
                header: h.clone(),
                report: "ok".into(),
                refused: None,
            }),
            // report "ok" (length 2) | refused None
            "07 00 0e 04 61 72 6d 31 02 02 01 87 94 eb dc 03 02 6f 6b 00",
        ),
        (
            2,
            encode(&Setpoint {
                header: h.clone(),
                task: 7,
                t_ns: 300,
                lease: 5,
                q: vec![1.5],
                qd: vec![],
                qdd: vec![],
            }),
            // task 7 | t_ns 300 (varint ac 02) | lease 5 | q: one f64 | qd, qdd empty
            "07 00 02 04 61 72 6d 31 02 02 01 87 94 eb dc 03 07 ac 02 05 01 00 00 00 00 00 00 f8 3f 00 00",
        ),
        (
            3,
            encode(&TorqueCommand {
                header: h.clone(),
                mode: ControlMode::ComputedTorque,
                state_seq: 9,
                lease: 300,
                tau: vec![1.5],
                q_d: vec![-1.0],
                qd_d: vec![],
            }),
            // mode 0 | state_seq 9 | lease 300 (varint ac 02) | tau: one f64 | q_d: one f64 |
            // qd_d empty
            "07 00 03 04 61 72 6d 31 02 02 01 87 94 eb dc 03 00 09 ac 02 01 00 00 00 00 00 00 f8 3f \
             01 00 00 00 00 00 00 f0 bf 00",
        ),
        (
            11,
            encode(&LeaseRequest {
                header: h.clone(),
                token: 300,
                release: true,
            }),
            // token 300 | release
            "07 00 0b 04 61 72 6d 31 02 02 01 87 94 eb dc 03 ac 02 01",
        ),
        (
            12,
            encode(&LeaseReply {
                header: h.clone(),
                token: 0,
                refused: Some("x".into()),
            }),
            // token 0 | refused: Some (1), "x"
            "07 00 0c 04 61 72 6d 31 02 02 01 87 94 eb dc 03 00 01 01 78",
        ),
        (
            9,
            encode(&EStop {
                header: h.clone(),
                engaged: true,
                reason: "x".into(),
            }),
            "07 00 09 04 61 72 6d 31 02 02 01 87 94 eb dc 03 01 01 78",
        ),
        (
            10,
            encode(&ActuatorState {
                header: h.clone(),
                safe: Some("x".into()),
                estop: None,
            }),
            // safe: Some (1), "x" | estop: None (0)
            "07 00 0a 04 61 72 6d 31 02 02 01 87 94 eb dc 03 01 01 78 00",
        ),
        (
            7,
            encode(&TaskStatus {
                header: h.clone(),
                id: 3,
                state: TaskState::Completed,
            }),
            "07 00 07 04 61 72 6d 31 02 02 01 87 94 eb dc 03 03 03",
        ),
        (
            6,
            encode(&TaskRequest {
                header: h.clone(),
                id: 4,
                task: Task::Stop,
            }),
            "07 00 06 04 61 72 6d 31 02 02 01 87 94 eb dc 03 04 02",
        ),
        (
            6,
            // variant 3, then three f64 and one f64, little endian (postcard's fixed-size floats)
            encode(&TaskRequest {
                header: h.clone(),
                id: 5,
                task: Task::Reach {
                    position: [1.0, 0.0, -0.5],
                    duration_s: 2.0,
                    frame: None,
                },
            }),
            "07 00 06 04 61 72 6d 31 02 02 01 87 94 eb dc 03 05 03 \
             00 00 00 00 00 00 f0 3f 00 00 00 00 00 00 00 00 00 00 00 00 00 00 e0 bf \
             00 00 00 00 00 00 00 40 00",
        ),
        (
            6,
            // the frame: Some, length 5, "tool0"
            encode(&TaskRequest {
                header: h.clone(),
                id: 5,
                task: Task::Reach {
                    position: [1.0, 0.0, -0.5],
                    duration_s: 2.0,
                    frame: Some("tool0".into()),
                },
            }),
            "07 00 06 04 61 72 6d 31 02 02 01 87 94 eb dc 03 05 03 \
             00 00 00 00 00 00 f0 3f 00 00 00 00 00 00 00 00 00 00 00 00 00 00 e0 bf \
             00 00 00 00 00 00 00 40 01 05 74 6f 6f 6c 30",
        ),
        (
            5,
            encode(&ServoStatus {
                header: h.clone(),
                servo_id: 1,
                temperature_raw: 0x50,
                voltage_v: 0.0,
                status_error: 0x40,
                status_detail: 0,
                checksum_errors: 300,
                timeouts: 0,
                torque_on: false,
            }),
            "07 00 05 04 61 72 6d 31 02 02 01 87 94 eb dc 03 01 50 00 00 00 00 00 00 00 00 40 00 ac 02 00 00",
        ),
    ];
    for (kind, bytes, want) in cases {
        assert_eq!(bytes[2], kind);
        assert_eq!(hexd(&bytes), want, "kind {kind}");
    }
}

#[test]
fn decode_rejects_other_versions_kinds_trailing_and_garbage() {
    let m = EStop {
        header: header(0),
        engaged: false,
        reason: "stop".into(),
    };
    let good = encode(&m);
    // version 1 (before ServoStatus carried the raw temperature) is refused
    let mut v1 = good.clone();
    v1[0] = 1;
    assert_eq!(decode::<EStop>(&v1), Err(DecodeError::Version { got: 1 }));
    assert!(matches!(
        decode::<Heartbeat>(&good),
        Err(DecodeError::Kind {
            got: 9,
            expected: 8,
            ..
        })
    ));
    let mut long = good.clone();
    long.push(0);
    assert_eq!(
        decode::<EStop>(&long),
        Err(DecodeError::Trailing {
            count: 1,
            name: "EStop"
        })
    );
    assert!(matches!(
        decode::<EStop>(&good[..good.len() - 1]),
        Err(DecodeError::Body { .. })
    ));
    assert_eq!(
        decode::<EStop>(&[1]),
        Err(DecodeError::Truncated { len: 1 })
    );
    assert_eq!(decode::<EStop>(&good).unwrap(), m);
}
