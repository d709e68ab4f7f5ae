//! Property tests: round trips of arbitrary messages, and no panic on arbitrary bytes.

use proptest::prelude::*;
use tellegen_msgs::*;

fn arb_header() -> impl Strategy<Value = Header> {
    ("[a-z0-9]{1,8}", any::<u16>(), any::<u64>(), any::<u64>()).prop_map(
        |(robot, instance, seq, stamp_ns)| Header {
            robot,
            source: Source::Torque,
            instance,
            seq,
            stamp_ns,
        },
    )
}

proptest! {
    #[test]
    fn joint_state_round_trips(h in arb_header(), t in any::<u64>(), q in proptest::collection::vec(any::<f64>(), 0..40)) {
        let m = JointState { header: h, measured_ns: t, qd: q.clone(), stale: q.iter().map(|x| *x > 0.0).collect(), q };
        let back: JointState = decode(&encode(&m)).unwrap();
        // compare bitwise: NaN payloads must survive too
        prop_assert_eq!(back.q.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), m.q.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        prop_assert_eq!(back.header, m.header);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let _ = decode::<JointState>(&bytes);
        let _ = decode::<TaskRequest>(&bytes);
        let _ = decode::<TaskStatus>(&bytes);
        let _ = decode::<ServoStatus>(&bytes);
    }

    #[test]
    fn truncation_is_an_error(tau in proptest::collection::vec(-1e3f64..1e3, 1..10), cut in 0usize..50) {
        let m = TorqueCommand { header: Header { robot: "r".into(), source: Source::Torque, instance: 0, seq: 1, stamp_ns: 2 }, mode: ControlMode::Hold, state_seq: 0, lease: 0, q_d: tau.clone(), qd_d: tau.clone(), tau };
        let b = encode(&m);
        let cut = cut.min(b.len() - 1);
        prop_assert!(decode::<TorqueCommand>(&b[..cut]).is_err());
    }
}

proptest! {
    /// Decoding in place gives what decoding gives, into the message's own buffers when they
    /// have the room (no allocation: the vectors keep their storage), and refuses what `decode`
    /// refuses.
    #[test]
    fn decode_into_is_decode_in_the_same_buffers(
        h in arb_header(),
        first in proptest::collection::vec(-1e3f64..1e3, 0..12),
        second in proptest::collection::vec(-1e3f64..1e3, 0..12),
        bytes in proptest::collection::vec(any::<u8>(), 0..80),
    ) {
        let msg = |q: &[f64], h: Header| JointState { header: h, measured_ns: 7, q: q.to_vec(), qd: q.iter().map(|x| 2.0 * x).collect(), stale: vec![false; q.len()] };
        let mut place = JointState { header: h.clone(), measured_ns: 0, q: Vec::with_capacity(12), qd: Vec::with_capacity(12), stale: Vec::with_capacity(12) };
        place.header.robot.reserve(8);
        let (q_at, qd_at, robot_at) = (place.q.as_ptr(), place.qd.as_ptr(), place.header.robot.as_ptr());
        for q in [&first, &second] {
            let m = msg(q, h.clone());
            decode_into(&encode(&m), &mut place).unwrap();
            prop_assert_eq!(&place, &m);
            prop_assert_eq!(place.q.as_ptr(), q_at);
            prop_assert_eq!(place.qd.as_ptr(), qd_at);
            prop_assert_eq!(place.header.robot.as_ptr(), robot_at);
        }
        prop_assert_eq!(decode_into(&bytes, &mut place).is_ok(), decode::<JointState>(&bytes).is_ok());
    }
}
