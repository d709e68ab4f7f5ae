//! `tellegen servos`: bringing up a real HerkuleX bus (docs/hardware.md), each verb a call into
//! `tellegen_servo_bridge::bringup`.

use anyhow::{Result, bail};
use tellegen_port::SerialPort;
use tellegen_servo_bridge::Bus;
use tellegen_servo_bridge::bringup::{SERVO_BAUDS, scan};

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Every servo on the bus, at every baud rate a DRS-0101 can be set to (or `--baud`): id,
    /// model, firmware, status, supply, temperature.
    Scan(ScanArgs),
}

#[derive(clap::Args, Debug)]
pub struct ScanArgs {
    /// The bus: `serial:///dev/ttyUSB0` (its `baud=` is not used: every rate is tried).
    #[arg(long)]
    bus: String,
    /// Only this baud rate.
    #[arg(long)]
    baud: Option<u32>,
    /// Only ids from..=to (`1-10`); all of 0..=253 without.
    #[arg(long, value_parser = parse_ids, value_name = "FROM-TO")]
    ids: Option<(u8, u8)>,
}

fn parse_ids(s: &str) -> Result<(u8, u8), String> {
    let bad = || format!("`{s}`: expected FROM-TO, servo ids within 0..=253 (e.g. 1-10)");
    let (a, b) = s.split_once('-').ok_or_else(bad)?;
    let id = |x: &str| x.trim().parse::<u8>().ok().filter(|id| *id <= 253);
    match (id(a), id(b)) {
        (Some(a), Some(b)) if a <= b => Ok((a, b)),
        _ => Err(bad()),
    }
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Scan(a) => scan_bus(a),
    }
}

fn scan_bus(a: ScanArgs) -> Result<()> {
    let path = match a.bus.parse::<Bus>()? {
        Bus::Serial { path, .. } => path,
        other => bail!("--bus {other}: servos scan needs a serial bus (serial:///dev/ttyUSB0)"),
    };
    let bauds = match a.baud {
        Some(b) if SERVO_BAUDS.contains(&b) => vec![b],
        Some(b) => bail!("--baud {b}: not a rate a DRS-0101 can be set to ({SERVO_BAUDS:?})"),
        None => SERVO_BAUDS.to_vec(),
    };
    let (from, to) = a.ids.unwrap_or((0, 253));
    let found = scan(|baud| SerialPort::open(&path, baud), &bauds, from..=to)?;
    for f in &found {
        println!("{f}");
    }
    println!(
        "servos scan: {} servo(s) on {path} at {} rate(s), ids {from}..={to}",
        found.len(),
        bauds.len()
    );
    Ok(())
}
