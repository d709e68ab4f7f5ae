//! Every byte vector of PROTOCOL.md, round trips of every request and ACK, and property tests of
//! the streaming decoder on arbitrary byte streams.

use proptest::prelude::*;
use tellegen_herkulex::registers::{self, Memory};
use tellegen_herkulex::units::*;
use tellegen_herkulex::*;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn decode_all(bytes: &[u8]) -> Vec<Packet> {
    let mut d = Decoder::new();
    d.push(bytes);
    let mut out = Vec::new();
    while let Some(p) = d.decode().expect("a valid stream") {
        out.push(p);
    }
    assert_eq!(d.pending(), 0);
    out
}

/// Request -> bytes equals the vector, and the vector decodes back to the request.
fn request_vector(id: u8, r: Request, bytes: &str) {
    let wire = hex(bytes);
    assert_eq!(r.to_packet(id).unwrap().to_bytes().unwrap(), wire, "{r:?}");
    let p = decode_all(&wire);
    assert_eq!(p.len(), 1);
    assert_eq!(p[0].id, id);
    assert_eq!(Request::from_packet(&p[0]).unwrap(), r);
}

fn ack_vector(a: Ack, bytes: &str) {
    let wire = hex(bytes);
    assert_eq!(a.to_packet().unwrap().to_bytes().unwrap(), wire, "{a:?}");
    let p = decode_all(&wire);
    assert_eq!(Ack::from_packet(&p[0]).unwrap(), a);
}

const OK_IN_POSITION: Status = Status {
    error: StatusError::empty(),
    detail: StatusDetail::MOTOR_ON.union(StatusDetail::INPOSITION),
};

#[test]
fn vectors_of_protocol_md() {
    request_vector(0xFD, Request::Reboot, "FF FF 07 FD 09 F2 0C");
    request_vector(BROADCAST, Request::Stat, "FF FF 07 FE 07 FE 00");
    request_vector(
        0xFD,
        Request::Write {
            memory: Memory::Ram,
            addr: registers::TORQUE_CONTROL.ram.unwrap(),
            bytes: [registers::torque::ON].into_iter().collect(),
        },
        "FF FF 0A FD 03 A0 5E 34 01 60",
    );
    request_vector(
        0xFD,
        Request::Write {
            memory: Memory::Ram,
            addr: registers::LED_CONTROL.ram.unwrap(),
            bytes: [0x01].into_iter().collect(),
        },
        "FF FF 0A FD 03 C0 3E 35 01 01",
    );
    request_vector(
        0xFD,
        Request::Read {
            memory: Memory::Ram,
            addr: 58,
            len: 2,
        },
        "FF FF 09 FD 04 C8 36 3A 02",
    );
    ack_vector(
        Ack {
            id: 0xFD,
            command: Command::RamRead,
            read: Some(ReadReply {
                addr: 58,
                bytes: [0x1F, 0x62].into_iter().collect(),
            }),
            status: OK_IN_POSITION,
        },
        "FF FF 0D FD 44 B2 4C 3A 02 1F 62 00 42",
    );
    request_vector(
        0xFD,
        Request::Read {
            memory: Memory::Ram,
            addr: 53,
            len: 1,
        },
        "FF FF 09 FD 04 C4 3A 35 01",
    );
    ack_vector(
        Ack {
            id: 0xFD,
            command: Command::RamRead,
            read: Some(ReadReply {
                addr: 53,
                bytes: [0x01].into_iter().collect(),
            }),
            status: OK_IN_POSITION,
        },
        "FF FF 0C FD 44 C2 3C 35 01 01 00 42",
    );
    let jog = Jog::position(0xFD, 512, Set::GREEN).unwrap();
    request_vector(
        0xFD,
        Request::IJog([TimedJog { jog, playtime: 60 }].into_iter().collect()),
        "FF FF 0C FD 05 32 CC 00 02 04 FD 3C",
    );
    request_vector(
        0xFD,
        Request::SJog {
            playtime: 60,
            jogs: [jog].into_iter().collect(),
        },
        "FF FF 0C FD 06 30 CE 3C 00 02 04 FD",
    );
    assert_eq!(Status::from_bytes(0x00, 0x42), OK_IN_POSITION);
    // the two RAM_READ replies' sizes are what Request::ack_len predicts
    let r = Request::Read {
        memory: Memory::Ram,
        addr: 58,
        len: 2,
    };
    assert_eq!(r.ack_len(), 13);
    assert_eq!(Request::Stat.ack_len(), 9);
}

#[test]
fn ack_policy_and_broadcast() {
    let read = Request::Read {
        memory: Memory::Ram,
        addr: 58,
        len: 2,
    };
    let write = Request::Write {
        memory: Memory::Ram,
        addr: 53,
        bytes: [1].into_iter().collect(),
    };
    for (policy, reads, writes) in [(0, false, false), (1, true, false), (2, true, true)] {
        assert_eq!(read.answered(1, policy), reads, "policy {policy}");
        assert_eq!(write.answered(1, policy), writes, "policy {policy}");
        assert!(Request::Stat.answered(1, policy));
        assert!(Request::Stat.answered(BROADCAST, policy));
        assert!(!read.answered(BROADCAST, policy));
    }
}

#[test]
fn jog_goals_and_limits() {
    let j = Jog::pwm(3, -700, Set::BLUE).unwrap();
    assert_eq!(j.value, 700 | 0x4000);
    assert_eq!(j.set, Set::CONTINUOUS | Set::BLUE);
    assert_eq!(j.goal(), Goal::Pwm(-700));
    assert_eq!(
        Jog::pwm(3, 1023, Set::empty()).unwrap().goal(),
        Goal::Pwm(1023)
    );
    assert_eq!(
        Jog::position(3, 1023, Set::RED).unwrap().goal(),
        Goal::Position(1023)
    );
    assert!(Jog::position(3, 1024, Set::empty()).is_err());
    assert!(Jog::pwm(3, -1024, Set::empty()).is_err());
    assert!(Jog::position(0xFE, 0, Set::empty()).is_err());
    assert_eq!((Set::GREEN | Set::RED).led_control(), 0x05);
    // the largest multi-servo packets: 43 I_JOG entries, 53 S_JOG entries; a request that would
    // not fit one packet cannot be made
    let timed = |n: usize| {
        let jogs: Vec<TimedJog> = (0..n)
            .map(|i| TimedJog {
                jog: Jog::position(i as u8, 512, Set::empty()).unwrap(),
                playtime: 1,
            })
            .collect();
        Request::i_jog(&jogs)
    };
    assert_eq!(
        timed(43).unwrap().to_packet(BROADCAST).unwrap().wire_len(),
        222
    );
    assert!(matches!(timed(44), Err(EncodeError::TooLong { len: 227 })));
    let s = |n: usize| {
        let jogs: Vec<Jog> = (0..n)
            .map(|i| Jog::position(i as u8, 512, Set::empty()).unwrap())
            .collect();
        Request::s_jog(1, &jogs)
    };
    assert_eq!(s(53).unwrap().to_packet(BROADCAST).unwrap().wire_len(), 220);
    assert!(s(54).is_err());
}

#[test]
fn malformed_packets_are_values_not_panics() {
    let mut d = Decoder::new();
    // wrong checksum (the torque-on vector with its value changed)
    d.push(&hex("FF FF 0A FD 03 A0 5E 34 01 62"));
    assert!(matches!(
        d.decode(),
        Err(FrameError::Checksum {
            id: 0xFD,
            cmd: 0x03,
            ..
        })
    ));
    assert!(matches!(
        d.decode(),
        Err(FrameError::Garbage { skipped: 9 })
    ));
    assert_eq!(d.decode(), Ok(None));
    // size too small, too large
    d.push(&hex("FF FF 06 FD 07 00 00"));
    assert_eq!(d.decode(), Err(FrameError::Size { size: 6 }));
    d.discard();
    d.push(&hex("FF FF E0 FD 07"));
    assert_eq!(d.decode(), Err(FrameError::Size { size: 0xE0 }));
    d.discard();
    // unknown command with a correct checksum
    let (c1, c2) = packet::checksums(7, 1, 0x0A, &[]);
    d.push(&[0xFF, 0xFF, 7, 1, 0x0A, c1, c2]);
    assert_eq!(d.decode(), Err(FrameError::Command { id: 1, cmd: 0x0A }));
    d.discard();
    // well framed, wrong data for the command
    let p = |kind, data: &[u8]| Packet::new(1, kind, data).unwrap();
    let rq = |c| Kind::Request(c);
    assert!(matches!(
        Request::from_packet(&p(rq(Command::RamWrite), &[53, 2, 1])),
        Err(ParseError::LengthField {
            field: 2,
            actual: 1,
            ..
        })
    ));
    assert!(Request::from_packet(&p(rq(Command::RamRead), &[53])).is_err());
    assert!(Request::from_packet(&p(rq(Command::IJog), &[0, 2, 4, 1])).is_err());
    assert!(Request::from_packet(&p(rq(Command::SJog), &[60])).is_err());
    assert!(Request::from_packet(&p(rq(Command::Stat), &[0])).is_err());
    assert!(matches!(
        Request::from_packet(&p(rq(Command::SJog), &[60, 0, 2, 4, 0xFE])),
        Err(ParseError::JogId { id: 0xFE, .. })
    ));
    assert!(matches!(
        Request::from_packet(&p(Kind::Ack(Command::Stat), &[0, 0])),
        Err(ParseError::Direction { .. })
    ));
    assert!(Ack::from_packet(&p(Kind::Ack(Command::RamRead), &[58, 2, 1, 0, 0x42])).is_err());
    assert!(Ack::from_packet(&p(Kind::Ack(Command::Stat), &[0])).is_err());
    assert!(Ack::from_packet(&p(rq(Command::Stat), &[0, 0])).is_err());
}

#[test]
fn units() {
    assert_eq!(rad_from_counts(512), 0.0);
    assert_eq!(counts_from_rad(0.0).unwrap(), 512);
    assert_eq!(counts_from_rad(rad_from_counts(21)).unwrap(), 21);
    assert_eq!(counts_from_rad(rad_from_counts(1023)).unwrap(), 1023);
    assert!(counts_from_rad(3.0).is_err());
    assert!(counts_from_rad(f64::NAN).is_err());
    // 0.325 deg per count, 1 count per 11.2 ms tick = 29.02 deg/s
    assert!((rad_from_counts(512 + 277).to_degrees() - 90.025).abs() < 1e-9);
    assert!((rad_per_s_from_differential(1).to_degrees() - 29.017_857).abs() < 1e-5);
    assert_eq!(
        differential_from_rad_per_s(rad_per_s_from_differential(-7)),
        -7
    );
    assert_eq!(differential_from_rad_per_s(1e9), i16::MAX);
    assert_eq!(playtime_from_secs(0.672).unwrap(), 60);
    assert!((secs_from_playtime(254) - 2.8448).abs() < 1e-12);
    assert!(playtime_from_secs(2.9).is_err());
    assert!(playtime_from_secs(-0.1).is_err());
    assert_eq!(pwm_from_duty(-1.0).unwrap(), -1023);
    assert_eq!(duty_from_pwm(1023), 1.0);
    assert!(pwm_from_duty(1.01).is_err());
    assert_eq!(raw_from_volts(7.4), 100);
    assert!((volts_from_raw(91) - 6.734).abs() < 1e-12);
    for (code, baud) in [
        (0x02, 666_666),
        (0x03, 500_000),
        (0x04, 400_000),
        (0x07, 250_000),
        (0x09, 200_000),
        (0x10, 115_200),
        (0x22, 57_600),
    ] {
        assert_eq!(code_from_baud(baud), Some(code), "{baud}");
        let actual = f64::from(baud_from_code(code));
        assert!((actual / f64::from(baud) - 1.0).abs() <= 0.03, "{baud}");
    }
    assert_eq!(code_from_baud(9600 * 3 / 2), code_from_baud(14_400));
    assert_eq!(code_from_baud(0), None);
}

#[test]
fn register_map() {
    // EEP 6..=53 mirror RAM 0..=47; nothing overlaps; everything fits its memory
    for r in registers::ALL {
        if let (Some(e), Some(m)) = (r.eep, r.ram) {
            assert_eq!(e - registers::EEP_TO_RAM, m, "{}", r.name);
        }
        for memory in [Memory::Eep, Memory::Ram] {
            if let Some(a) = r.addr(memory) {
                assert!(
                    usize::from(a + r.size) <= registers::size(memory),
                    "{}",
                    r.name
                );
                for b in a..a + r.size {
                    assert_eq!(
                        registers::covering(memory, b).map(|c| c.name),
                        Some(r.name),
                        "{memory:?} {b}"
                    );
                }
            }
        }
    }
    assert_eq!(
        registers::at(Memory::Ram, 58),
        Some(&registers::CALIBRATED_POSITION)
    );
    assert_eq!(
        registers::covering(Memory::Ram, 59).unwrap().name,
        "Calibrated Position"
    );
    assert_eq!(registers::covering(Memory::Eep, 5), None);
    assert_eq!(registers::POSITION_KD.value(&[0x40, 0x1F]), Some(8000));
    assert_eq!(registers::POSITION_KD.value(&[0x40]), None);
}

/// The protocol's checksums ignore bit 0 of the XOR of the bytes (`& 0xFE`), so a flipped bit 0
/// goes unnoticed: a fact of HerkuleX, not of this decoder. The bridge bounds what that costs by
/// range-checking every reading.
#[test]
fn checksum_misses_bit_0() {
    let mut wire = hex("FF FF 0C FD 44 C2 3C 35 01 01 00 42");
    wire[9] ^= 0x01;
    let p = decode_all(&wire);
    assert_eq!(
        Ack::from_packet(&p[0]).unwrap().read.unwrap().bytes[..],
        [0x00]
    );
}

// ---- property tests ----

fn memory() -> impl Strategy<Value = Memory> {
    prop_oneof![Just(Memory::Eep), Just(Memory::Ram)]
}

fn jog() -> impl Strategy<Value = Jog> {
    (0u8..=0xFD, 0u16..0x8000, 0u8..0x40).prop_map(|(id, value, set)| Jog {
        id,
        value,
        set: Set::from_bits_truncate(set),
    })
}

fn request() -> impl Strategy<Value = Request> {
    prop_oneof![
        (
            memory(),
            any::<u8>(),
            prop::collection::vec(any::<u8>(), 0..40)
        )
            .prop_map(|(memory, addr, bytes)| Request::write(memory, addr, &bytes).unwrap()),
        (memory(), any::<u8>(), any::<u8>()).prop_map(|(memory, addr, len)| Request::Read {
            memory,
            addr,
            len
        }),
        prop::collection::vec((jog(), any::<u8>()), 1..10).prop_map(|v| Request::IJog(
            v.into_iter()
                .map(|(jog, playtime)| TimedJog { jog, playtime })
                .collect()
        )),
        (any::<u8>(), prop::collection::vec(jog(), 1..10))
            .prop_map(|(playtime, jogs)| Request::s_jog(playtime, &jogs).unwrap()),
        Just(Request::Stat),
        Just(Request::Reboot),
        (any::<bool>(), any::<bool>())
            .prop_map(|(keep_id, keep_baud)| Request::Rollback { keep_id, keep_baud }),
    ]
}

fn ack() -> impl Strategy<Value = Ack> {
    (
        0u8..=0xFD,
        prop::sample::select(Command::ALL.to_vec()),
        any::<u8>(),
        prop::collection::vec(any::<u8>(), 0..40),
        0u8..0x80,
        0u8..0x80,
    )
        .prop_map(|(id, command, addr, bytes, e, d)| Ack {
            id,
            command,
            read: matches!(command, Command::EepRead | Command::RamRead).then(|| ReadReply {
                addr,
                bytes: bytes.into_iter().collect(),
            }),
            status: Status::from_bytes(e, d),
        })
}

/// Cut `bytes` at the given fractions into chunks.
fn chunked(bytes: &[u8], cuts: &[prop::sample::Index]) -> Vec<Vec<u8>> {
    let mut at: Vec<usize> = cuts.iter().map(|i| i.index(bytes.len() + 1)).collect();
    at.push(0);
    at.push(bytes.len());
    at.sort();
    at.windows(2).map(|w| bytes[w[0]..w[1]].to_vec()).collect()
}

proptest! {
    #[test]
    fn requests_round_trip(r in request(), id in prop_oneof![0u8..=0xFD, Just(0xFE)]) {
        let p = r.to_packet(id).unwrap();
        let back = decode_all(&p.to_bytes().unwrap());
        prop_assert_eq!(&back, &vec![p]);
        prop_assert_eq!(Request::from_packet(&back[0]).unwrap(), r);
    }

    #[test]
    fn acks_round_trip(a in ack()) {
        let p = a.to_packet().unwrap();
        let back = decode_all(&p.to_bytes().unwrap());
        prop_assert_eq!(Ack::from_packet(&back[0]).unwrap(), a);
    }

    /// Packets in any chunking, with garbage (no 0xFF) between them, come out in order; the
    /// garbage is reported, never a packet lost.
    #[test]
    fn stream_in_any_chunking_with_garbage(
        rs in prop::collection::vec((request(), prop::collection::vec(0u8..0xFF, 0..8)), 1..8),
        cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..12),
    ) {
        let mut wire = Vec::new();
        let mut sent = Vec::new();
        let mut garbage = 0;
        for (r, g) in &rs {
            wire.extend_from_slice(g);
            garbage += g.len();
            let p = r.to_packet(1).unwrap();
            p.encode(&mut wire).unwrap();
            sent.push(p);
        }
        let mut d = Decoder::new();
        let mut got = Vec::new();
        let mut skipped = 0;
        for chunk in chunked(&wire, &cuts) {
            d.push(&chunk);
            loop {
                match d.decode() {
                    Ok(Some(p)) => got.push(p),
                    Ok(None) => break,
                    Err(FrameError::Garbage { skipped: n }) => skipped += n,
                    Err(e) => prop_assert!(false, "unexpected {e}"),
                }
            }
        }
        prop_assert_eq!(got, sent);
        prop_assert_eq!(skipped, garbage);
        prop_assert_eq!(d.pending(), 0);
    }

    /// One corrupted byte costs at most the packet it hits: every other packet comes out.
    #[test]
    fn resynchronises_after_corruption(
        n in 2usize..6,
        victim in any::<prop::sample::Index>(),
        at in any::<prop::sample::Index>(),
        flip in 1u8..=0xFF,
    ) {
        // packets whose data hold no 0xFF, so no false header appears inside them
        let sent: Vec<Packet> = (0..n)
            .map(|i| Request::Write { memory: Memory::Ram, addr: 53, bytes: std::iter::repeat_n(i as u8, i + 1).collect() }
                .to_packet(i as u8).unwrap())
            .collect();
        let k = victim.index(n);
        let mut wire = Vec::new();
        let mut range = 0..0;
        for (i, p) in sent.iter().enumerate() {
            let start = wire.len();
            p.encode(&mut wire).unwrap();
            if i == k {
                range = start..wire.len();
            }
        }
        let pos = range.start + at.index(range.len());
        wire[pos] ^= flip;
        let mut d = Decoder::new();
        d.push(&wire);
        let mut got = Vec::new();
        let mut errors = 0;
        loop {
            match d.decode() {
                Ok(Some(p)) => got.push(p),
                Ok(None) => break,
                Err(_) => errors += 1,
            }
        }
        // A corrupted size byte may make the decoder wait for bytes that never come: the
        // transport's timeout discards them (Decoder::discard); here the stream simply ends, and
        // everything before the victim came out. Otherwise every other packet came out, in order
        // (the victim itself may too, altered: see `checksum_misses_bit_0`).
        let expected: Vec<&Packet> = if d.pending() == 0 {
            sent.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, p)| p).collect()
        } else {
            sent[..k].iter().collect()
        };
        let mut rest = got.iter();
        for p in expected {
            prop_assert!(rest.any(|g| g == p), "lost {:?} (got {:?}, {} errors)", p, got, errors);
        }
    }

    /// Arbitrary bytes: no panic, every call makes progress or asks for more.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut d = Decoder::new();
        d.push(&bytes);
        let mut calls = 0;
        loop {
            let before = d.pending();
            match d.decode() {
                Ok(None) => break,
                Ok(Some(p)) => {
                    let _ = Request::from_packet(&p);
                    let _ = Ack::from_packet(&p);
                }
                Err(_) => {}
            }
            prop_assert!(d.pending() < before, "no progress");
            calls += 1;
            prop_assert!(calls <= bytes.len());
        }
    }
}
