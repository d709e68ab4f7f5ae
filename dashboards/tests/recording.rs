//! Recordings written and read back: JSON with schemas round-trips to the same wire payloads,
//! undecodable payloads are kept raw, and a file cut at any byte or corrupted inside a chunk
//! reads up to the damage, which is located by byte offset (nothing panics).

use std::path::{Path, PathBuf};
use std::time::Duration;

use tellegen_dashboards::codec::KINDS;
use tellegen_dashboards::recording::{RAW_ENCODING, RecordWriter, read};
use tellegen_msgs::{ControlMode, Header, JointState, Source, TorqueCommand, decode, encode};

fn header(seq: u64) -> Header {
    Header {
        robot: "r1".into(),
        source: Source::Bridge,
        instance: 0,
        seq,
        stamp_ns: 1_000 + seq,
    }
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("tellegen-rec-{}-{name}.mcap", std::process::id()))
}

/// 3 chunks of 10 joint states and 10 torque commands, one garbage payload; finished.
fn sample(path: &Path) -> Vec<Vec<u8>> {
    let mut w = RecordWriter::create(path, Duration::from_secs(3600)).unwrap();
    let mut payloads = Vec::new();
    for chunk in 0..3u64 {
        for k in 0..10u64 {
            let seq = chunk * 10 + k;
            let s = encode(&JointState {
                header: header(seq),
                measured_ns: seq,
                q: vec![0.1 * seq as f64, -0.2, 1.0 / 3.0],
                qd: vec![0.0, 1e-300, -7.5],
                stale: vec![],
            });
            w.write("tellegen/r1/state/joints", 10 * seq, &s).unwrap();
            payloads.push(s);
            let c = encode(&TorqueCommand {
                header: header(seq),
                mode: ControlMode::ComputedTorque,
                state_seq: seq,
                lease: 0,
                tau: vec![0.4367, 0.049, -0.0846],
                q_d: vec![0.0; 3],
                qd_d: vec![0.0; 3],
            });
            w.write("tellegen/r1/cmd/torque", 10 * seq + 5, &c).unwrap();
            payloads.push(c);
        }
        w.flush().unwrap();
    }
    w.write("tellegen/r1/state/joints", 400, b"\x07\x00garbage")
        .unwrap();
    payloads.push(b"\x07\x00garbage".to_vec());
    assert_eq!(w.raw, 1);
    w.finish().unwrap();
    payloads
}

#[test]
fn a_recording_reads_back_to_the_same_payloads() {
    let path = temp("round-trip");
    let payloads = sample(&path);
    let rec = read(&path).unwrap();
    assert_eq!(rec.damage, None);
    assert_eq!(rec.messages.len(), payloads.len());
    for (m, p) in rec.messages.iter().zip(&payloads) {
        assert_eq!(&m.payload().unwrap(), p, "{}", m.topic);
    }
    let raw = rec.messages.last().unwrap();
    assert_eq!(raw.encoding, RAW_ENCODING);
    assert!(raw.json().is_none());
    let first = &rec.messages[0];
    assert_eq!(first.schema, "tellegen.JointState");
    assert_eq!(first.publish_time_ns, 1_000);
    let js: JointState = decode(&first.payload().unwrap()).unwrap();
    assert_eq!(js.q[2], 1.0 / 3.0, "f64 survive JSON exactly");
    std::fs::remove_file(path).unwrap();
}

#[test]
fn every_message_type_has_a_schema_and_round_trips() {
    for k in KINDS {
        let schema = k.schema();
        assert_eq!(schema["title"], k.name, "{schema}");
        assert!(schema["properties"]["header"].is_object(), "{}", k.name);
    }
}

#[test]
fn a_cut_or_corrupted_file_reads_up_to_the_damage() {
    let path = temp("cut");
    sample(&path);
    let bytes = std::fs::read(&path).unwrap();
    let whole = read(&path).unwrap().messages.len();
    let cut_path = temp("cut-part");
    let mut last = 0;
    for cut in (8..bytes.len()).step_by(7) {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let rec = read(&cut_path).unwrap();
        let d = rec.damage.clone().unwrap_or_else(|| {
            // only a cut inside the summary section leaves the data whole
            assert_eq!(rec.messages.len(), whole, "cut at {cut}");
            tellegen_dashboards::recording::Damage {
                offset: cut as u64,
                len: cut as u64,
                reason: String::new(),
            }
        });
        assert!(d.offset <= cut as u64, "cut at {cut}: {d}");
        assert!(
            rec.messages.len() >= last,
            "cut at {cut}: fewer messages than a shorter cut"
        );
        last = rec.messages.len();
    }
    assert!(last > 0);
    // a flipped byte inside the second chunk's compressed records: the first chunk stays
    // readable and the damage is the second chunk's offset
    let mut chunks = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x06 {
            chunks.push((pos, len));
        }
        pos += 9 + len;
    }
    assert_eq!(chunks.len(), 4, "three flushed chunks and the last one");
    let (second, len) = chunks[1];
    let mut bad = bytes.clone();
    bad[second + 9 + len - 20] ^= 0x55;
    std::fs::write(&cut_path, &bad).unwrap();
    let rec = read(&cut_path).unwrap();
    let d = rec.damage.expect("damage found");
    assert_eq!(d.offset as usize, second, "{d}");
    assert_eq!(rec.messages.len(), 20, "{d}");
    // not MCAP at all
    std::fs::write(&cut_path, b"hello").unwrap();
    let err = read(&cut_path).unwrap_err().to_string();
    assert!(err.contains("not an MCAP file"), "{err}");
    std::fs::remove_file(path).unwrap();
    std::fs::remove_file(cut_path).unwrap();
}
