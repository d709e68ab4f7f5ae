//! The shipped set files parse, and say what their comments say.

use std::path::Path;

use tellegen_launch::SetConfig;
use tellegen_transport::Mode;

fn shipped(name: &str) -> SetConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    SetConfig::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_three_host_cell_is_a_set_of_router_clients() {
    let cell = shipped("cell.toml");
    assert_eq!(cell.robot.as_str(), "arm1");
    assert_eq!(cell.transport.zenoh.mode, Mode::Client);
    assert_eq!(cell.transport.zenoh.connect, ["tcp/192.168.1.20:7447"]);
    assert!(cell.transport.zenoh.listen.is_empty());
    assert_eq!(cell.bridge.command_timeout_ms, 8.0);
}

#[test]
fn the_simulated_set_is_the_embedded_default() {
    let file = shipped("sim.toml");
    let builtin = SetConfig::sim().unwrap();
    assert_eq!(file.robot, builtin.robot);
    assert_eq!(file.transport, builtin.transport);
    assert_eq!(file.bridge, builtin.bridge);
}
