//! The shipped secured set (`configs/secure.toml`: QUIC with mutual TLS 1.3,
//! `configs/access-control.json5`), certificates made by `tellegen certs` in the test: the case
//! study completes over `quic/127.0.0.1` (Zenoh's `tls/` link is covered in process, by
//! `runtime/transport/tests/security.rs`, as it can abort a process under load); a monitor
//! watches it; an e-stop sent under the monitor's identity is refused by the bridge and logged
//! (had it been delivered, the arm would have braked and the task would not have completed).

use std::time::Duration;

use tellegen_e2e::{Binary, root, temp_dir};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

#[test]
fn the_set_runs_over_mutual_tls_on_quic_and_a_monitor_cannot_command_it() {
    let tmp = temp_dir("security");
    let pki = tmp.join("pki");
    let pki_str = pki.to_str().unwrap();
    let out = tellegen().run_ok(&["certs", "--out", pki_str]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("new certificate authority"), "{text}");
    // nothing is overwritten
    let again = tellegen().run(&["certs", "--out", pki_str, "monitor"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        !again.status.success() && err.contains("monitor.pem: exists"),
        "{err}"
    );

    // the shipped secured set and access control, beside the certificates just made; 5 s: the
    // monitor's frame and the refused e-stop come while the arm moves
    for f in ["secure.toml", "access-control.json5"] {
        std::fs::copy(root().join("configs").join(f), tmp.join(f)).unwrap();
    }
    let file = tmp.join("secure.toml");
    let set = std::fs::read_to_string(&file).unwrap();
    let slower = set.replace("time_s = 2.0", "time_s = 5.0");
    assert_ne!(set, slower);
    std::fs::write(&file, slower).unwrap();
    let udp = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let hub = format!("quic/127.0.0.1:{}", udp.local_addr().unwrap().port());
    drop(udp);
    let config = file.to_str().unwrap();
    let mut up = tellegen().spawn(&["up", "--once", "--config", config, "--listen", &hub]);
    let line = up.wait_for(Duration::from_secs(30), |l| {
        l.contains("joining the set: --connect")
    });
    let endpoint = line.rsplit(' ').next().unwrap().to_owned();
    assert_eq!(endpoint, hub, "{line}");
    // its control loop over Zenoh, under the access control (not shared memory)
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live") && l.contains("transport zenoh")
    });
    // a monitor sees the set (its identity by default: `monitor`)
    let out = tellegen().run_ok(&[
        "top",
        "--config",
        config,
        "--connect",
        &endpoint,
        "--once",
        "0.5",
        "--height",
        "14",
    ]);
    let frame = String::from_utf8_lossy(&out.stdout);
    assert!(
        frame.contains("arm1  live") && frame.contains("torque-0"),
        "{frame}"
    );
    // the monitor engages the e-stop: published, refused where it arrives, and the command
    // says so (the bridge never reports it engaged)
    let refused = tellegen().run(&[
        "estop",
        "--config",
        config,
        "--connect",
        &endpoint,
        "--identity",
        "monitor",
        "--reason",
        "not mine to give",
    ]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("the e-stop was sent but not engaged"),
        "{err}"
    );
    let (status, log) = up.finish(Duration::from_secs(60));
    assert!(
        status.success() && log.contains("task 1: Completed"),
        "{log}"
    );
    assert!(
        !log.contains("not mine to give"),
        "the e-stop was delivered: {log}"
    );
    let refusal = log
        .lines()
        .find(|l| l.contains("access control refused") && l.contains("arm1/ctl/estop"))
        .unwrap_or_else(|| panic!("no refusal logged: {log}"));
    assert!(refusal.contains("CertCommonName(monitor)"), "{refusal}");
    eprintln!("{refusal}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
