//! `tellegen servos`: bringing up a real HerkuleX bus (docs/hardware.md), each verb a call into
//! `tellegen_servo_bridge::bringup`.

use anyhow::{Result, bail};
use tellegen_herkulex::registers::{self as reg, Memory, torque};
use tellegen_port::{Client, ClientConfig, Port, SerialPort};
use tellegen_servo_bridge::Bus;
use tellegen_servo_bridge::actuators::Servos;
use tellegen_servo_bridge::bringup::{
    RegisterValue, SERVO_BAUDS, describe, register_map, scan, set_baud, set_id, write_checked,
};

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Every servo on the bus, at every baud rate a DRS-0101 can be set to (or `--baud`): id,
    /// model, firmware, status, supply, temperature.
    Scan(ScanArgs),
    /// Turn one servo's torque on, brake it, or free it (RAM Torque Control, read back).
    Torque(OneArgs<TorqueState>),
    /// Set one servo's LED (RAM LED Control, read back).
    Led(OneArgs<Led>),
    /// Clear one servo's status error (RAM Status Error to 0) and show its status after.
    Clear(OneArgs<NoValue>),
    /// Every register of one servo, EEP and RAM.
    Registers(OneArgs<NoValue>),
    /// Give one servo another id (EEP, read back, reboot, checked at both ids).
    SetId(SetIdArgs),
    /// Set one servo to another baud rate (EEP, read back, reboot, checked at both rates).
    SetBaud(SetBaudArgs),
    /// Before torque mode: hold the arm of a set file at a few poses on the servos' own
    /// position controllers and compare the torque each servo takes with the model's gravity
    /// torque there (the arm moves, slowly). Fails naming the joints and poses that disagree.
    CheckModel(CheckModelArgs),
    /// Each joint's zero and direction from where you put the arm (torque off): at its reference
    /// pose, then every joint moved by hand in its positive sense; checked one joint at a time
    /// on the servos' position controllers while you watch, then written as the set file's
    /// `[[bridge.servo]]` tables (`--write`).
    Calibrate(CalibrateArgs),
    /// Each joint's drive as it is (stall torque, no-load speed, friction, and its inertia
    /// against the model's), fitted from a recorded excitation about a pose gravity loads, on
    /// the servos' own position controllers; written as the set file's `[bridge.motor]`
    /// (`--write`).
    Identify(IdentifyArgs),
}

#[derive(clap::Args, Debug)]
pub struct IdentifyArgs {
    /// The set file: its model (its masses fix the scale), bus and servo tables.
    #[arg(long)]
    config: std::path::PathBuf,
    /// The pose the joints are excited about, one value per joint [rad or m]: one gravity
    /// loads every joint identified.
    #[arg(long, value_name = "Q1,Q2,...", allow_hyphen_values = true)]
    pose: String,
    /// A joint to identify (index; repeat; default: all).
    #[arg(long = "joint")]
    joints: Vec<usize>,
    /// Write the mean of the fitted drives as the set file's `[bridge.motor]`.
    #[arg(long)]
    write: bool,
}

#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    /// The set file: its model, its `[bridge]` bus and servo ids (and gears).
    #[arg(long)]
    config: std::path::PathBuf,
    /// Write the calibrated `[[bridge.servo]]` tables into the set file (its other keys and
    /// comments kept).
    #[arg(long)]
    write: bool,
    /// How far each joint moves in the check [rad or m] (at most half its upper limit).
    #[arg(long, default_value_t = 0.2)]
    angle: f64,
    /// The fastest a joint moves in the check [rad/s or m/s].
    #[arg(long, default_value_t = 0.2)]
    speed: f64,
}

#[derive(clap::Args, Debug)]
pub struct CheckModelArgs {
    /// The set file: its model, its `[bridge]` bus and `[[bridge.servo]]` mapping.
    #[arg(long)]
    config: std::path::PathBuf,
    /// A pose to hold, one value per joint [rad or m] (repeat; default: the zero pose and
    /// every joint at 30 % of its range from zero, each way).
    #[arg(long = "pose", value_name = "Q1,Q2,...", value_parser = parse_pose)]
    poses: Vec<Vec<f64>>,
    /// The fastest a joint moves between poses [rad/s or m/s].
    #[arg(long, default_value_t = 0.3)]
    speed: f64,
    /// A joint passes within FLOOR + SHARE x |gravity torque| [N m or N]: the motor model's
    /// stall torque is not calibrated, and gear friction holds some of the load.
    #[arg(long, default_value_t = 0.05)]
    floor: f64,
    #[arg(long, default_value_t = 0.15)]
    share: f64,
}

fn parse_pose(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{x}` in `{s}`: not a finite number"))
        })
        .collect()
}

#[derive(clap::Args, Debug)]
pub struct SetIdArgs {
    /// The bus, at the servo's baud rate: `serial:///dev/ttyUSB0?baud=115200`.
    #[arg(long)]
    bus: String,
    /// The servo's id now (a new servo: 253).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=253))]
    id: u8,
    /// Its new id.
    #[arg(value_parser = clap::value_parser!(u8).range(0..=253))]
    new_id: u8,
}

#[derive(clap::Args, Debug)]
pub struct SetBaudArgs {
    /// The bus, at the servo's baud rate now: `serial:///dev/ttyUSB0?baud=115200`.
    #[arg(long)]
    bus: String,
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=253))]
    id: u8,
    /// Its new baud rate (one of the DRS-0101's: 57600 ... 666666).
    new_baud: u32,
}

/// A verb on one servo: `--bus serial:///dev/ttyUSB0?baud=115200 --id 1 [VALUE]`.
#[derive(clap::Args, Debug)]
pub struct OneArgs<V: clap::ValueEnum + Clone + Send + Sync + 'static> {
    /// The bus, at the servo's baud rate: `serial:///dev/ttyUSB0?baud=115200`.
    #[arg(long)]
    bus: String,
    /// The servo's id (a new servo: 253).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=253))]
    id: u8,
    #[arg(value_enum)]
    value: Option<V>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum TorqueState {
    On,
    Brake,
    Free,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Led {
    Off,
    Green,
    Blue,
    Red,
    White,
}

/// A verb that takes no value.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum NoValue {}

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
        Command::Torque(a) => {
            let value = match a.value {
                Some(TorqueState::On) => torque::ON,
                Some(TorqueState::Brake) => torque::BRAKE,
                Some(TorqueState::Free) => torque::FREE,
                None => bail!("say on, brake or free"),
            };
            let (mut c, id) = (open_one(&a.bus)?, a.id);
            let status = write_checked(&mut c, id, &reg::TORQUE_CONTROL, u16::from(value))?;
            println!(
                "servo {id}: torque control {value:#04x}; {}",
                describe(status)
            );
            Ok(())
        }
        Command::Led(a) => {
            let value = match a.value {
                Some(Led::Off) => 0,
                Some(Led::Green) => 0x01,
                Some(Led::Blue) => 0x02,
                Some(Led::Red) => 0x04,
                Some(Led::White) => 0x07,
                None => bail!("say off, green, blue, red or white"),
            };
            let (mut c, id) = (open_one(&a.bus)?, a.id);
            let status = write_checked(&mut c, id, &reg::LED_CONTROL, value)?;
            println!("servo {id}: LED {value:#04x}; {}", describe(status));
            Ok(())
        }
        Command::Clear(a) => {
            let (mut c, id) = (open_one(&a.bus)?, a.id);
            let before = c.stat(id)?;
            c.write(id, Memory::Ram, &reg::STATUS_ERROR, 0)?;
            // a condition that persists flags again (the servo checks its conditions every few
            // of its 11.2 ms ticks; an overload only after its detection period)
            std::thread::sleep(CLEAR_SETTLE);
            let after = c.stat(id)?;
            println!(
                "servo {id}: before: {}; after: {}",
                describe(before),
                describe(after)
            );
            if !after.error.is_empty() {
                bail!(
                    "servo {id}: status error {} again within {CLEAR_SETTLE:?}: its cause persists",
                    after.error
                );
            }
            Ok(())
        }
        Command::SetId(a) => {
            let mut c = open_one(&a.bus)?;
            set_id(&mut c, a.id, a.new_id)?;
            println!("servo {} is servo {} now", a.id, a.new_id);
            Ok(())
        }
        Command::SetBaud(a) => {
            let Bus::Serial { path, baud, .. } = a.bus.parse::<Bus>()? else {
                bail!(
                    "--bus {}: a serial bus (serial:///dev/ttyUSB0?baud=115200)",
                    a.bus
                );
            };
            set_baud(|b| SerialPort::open(&path, b), a.id, baud, a.new_baud)?;
            println!(
                "servo {} runs at {} baud now (was {baud})",
                a.id, a.new_baud
            );
            Ok(())
        }
        Command::CheckModel(a) => check_model(a),
        Command::Calibrate(a) => calibrate(a),
        Command::Identify(a) => identify(a),
        Command::Registers(a) => {
            let (mut c, id) = (open_one(&a.bus)?, a.id);
            let map = register_map(&mut c, id)?;
            // a reader that stops early (`| head`) ends the listing, not the program
            match print_registers(&map) {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                other => Ok(other?),
            }
        }
    }
}

/// The register map as a table on stdout.
fn print_registers(map: &[RegisterValue]) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let cell = |v: Option<u16>, size: u8| match (v, size) {
        (None, _) => "-".to_owned(),
        (Some(v), 1) => format!("{v:#04x} {v:5}"),
        (Some(v), _) => format!("{v:#06x} {v:5}"),
    };
    writeln!(
        out,
        "{:<40} {:>5} {:>12} {:>5} {:>12}",
        "register", "EEP", "", "RAM", ""
    )?;
    for v in map {
        let r = v.register;
        let addr = |m| r.addr(m).map_or("-".into(), |a: u8| a.to_string());
        writeln!(
            out,
            "{:<40} {:>5} {:>12} {:>5} {:>12}",
            r.name,
            addr(Memory::Eep),
            cell(v.eep, r.size),
            addr(Memory::Ram),
            cell(v.ram, r.size)
        )?;
    }
    out.flush()
}

/// How long `servos clear` watches a cleared servo before it reports its status.
const CLEAR_SETTLE: std::time::Duration = std::time::Duration::from_millis(100);

/// The client of a one-servo verb's bus, at its URL's baud rate.
fn open_one(bus: &str) -> Result<Client<SerialPort>> {
    match bus.parse::<Bus>()? {
        Bus::Serial { path, baud, .. } => Ok(Client::new(
            SerialPort::open(&path, baud)?,
            ClientConfig::at_baud(baud),
        )),
        other => bail!("--bus {other}: a serial bus (serial:///dev/ttyUSB0?baud=115200)"),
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

fn check_model(a: CheckModelArgs) -> Result<()> {
    use tellegen_servo_bridge::model_check::{CheckConfig, check_model as check};
    use tellegen_servo_bridge::{TakenOver, take_over};
    let set = tellegen_launch::SetConfig::load_or_sim(Some(&a.config))?;
    let defaults = CheckConfig::of(&set.model);
    let config = CheckConfig {
        poses: match a.poses.is_empty() {
            true => defaults.poses.clone(),
            false => a.poses,
        },
        speed: a.speed,
        floor: a.floor,
        share: a.share,
        ..defaults
    };
    if !(config.speed > 0.0 && config.floor >= 0.0 && config.share >= 0.0) {
        bail!("--speed must be positive, --floor and --share at least 0");
    }
    let settings =
        tellegen_servo_bridge::actuators::ServoSettings::new(&set.bridge, set.model.nv());
    let (joints, motor) = (&settings.joints, &settings.motor);
    println!(
        "servos check-model: {} poses in position mode, joints at most {} rad/s, from where the arm is",
        config.poses.len(),
        config.speed
    );
    let check = match take_over(&set.bridge, &set.model, &set.q0)? {
        TakenOver::Ideal(_) => bail!("bridge.bus = ideal: check-model needs servos"),
        TakenOver::Sim(mut s) => check(&mut s, &set.model, joints, motor, &config)?,
        TakenOver::Serial(mut s) => check(&mut s, &set.model, joints, motor, &config)?,
    };
    for p in &check.poses {
        println!("{p}");
    }
    if !check.passed() {
        bail!(
            "the model disagrees with the arm (tolerance {} N m + {:.0} %): check its masses, \
             centres of mass, joint senses and zeros before torque mode",
            config.floor,
            config.share * 100.0
        );
    }
    println!("servos check-model: the servos hold what the model says at every pose");
    Ok(())
}

/// Say `what` and wait for a line on stdin; the line.
fn ask(what: &str) -> Result<String> {
    use std::io::{BufRead, Write};
    println!("{what}");
    std::io::stdout().flush()?;
    let mut line = String::new();
    if std::io::stdin().lock().read_line(&mut line)? == 0 {
        bail!("stdin closed before an answer to: {what}");
    }
    Ok(line.trim().to_owned())
}

fn calibrate(a: CalibrateArgs) -> Result<()> {
    use tellegen_servo_bridge::{OpenClient, open_client};
    if !(a.angle > 0.0 && a.speed > 0.0) {
        bail!("--angle and --speed must be positive");
    }
    let set = tellegen_launch::SetConfig::load_or_sim(Some(&a.config))?;
    let tables = match open_client(&set.bridge, &set.model, &set.q0)? {
        OpenClient::Ideal(_) => bail!("bridge.bus = ideal: calibrate needs servos"),
        OpenClient::Sim(c) => calibrate_on(*c, &set, &a)?,
        OpenClient::Serial(c) => calibrate_on(*c, &set, &a)?,
    };
    if a.write {
        write_tables(&a.config, &tables)?;
        println!(
            "servos calibrate: the [[bridge.servo]] tables of {} written",
            a.config.display()
        );
    } else {
        println!("servos calibrate: not written (--write puts them into the set file)");
    }
    Ok(())
}

/// [`calibrate`] on the bus behind `c`: the set's servo tables, calibrated and checked.
fn calibrate_on<P: Port>(
    mut c: Client<P>,
    set: &tellegen_launch::SetConfig,
    a: &CalibrateArgs,
) -> Result<Vec<tellegen_servo_bridge::ServoTable>> {
    use tellegen_servo_bridge::ServoTable;
    use tellegen_servo_bridge::calibrate::{calibrated, check_calibration, mean_positions};
    let model = &set.model;
    let joints = set.joints();
    let ids: Vec<u8> = joints.iter().map(|j| j.id).collect();
    for id in &ids {
        c.without_retries(|c| c.stat(*id)).map_err(|e| {
            anyhow::anyhow!("servo {id} does not answer ({e}): servos scan finds the servos")
        })?;
    }
    let free = tellegen_herkulex::Request::write(
        Memory::Ram,
        reg::TORQUE_CONTROL.ram.unwrap_or(52),
        &[torque::FREE],
    )?;
    c.transact(tellegen_herkulex::BROADCAST, &free)?;
    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    ask(&format!(
        "servos calibrate: torque off. Put the arm at its reference pose (every joint at 0: {}), \
         then press Enter",
        names.join(", ")
    ))?;
    let zero = mean_positions(&mut c, &ids)?;
    ask(
        "servos calibrate: now move every joint by hand about 30 degrees in its positive sense \
         (the model's), then press Enter",
    )?;
    let moved = mean_positions(&mut c, &ids)?;
    let mut tables: Vec<ServoTable> = match &set.bridge.servo {
        Some(t) => t.clone(),
        None => joints
            .iter()
            .zip(&names)
            .map(|(j, name)| ServoTable {
                joint: Some((*name).to_owned()),
                mode: None,
                id: j.id,
                direction: j.direction,
                zero_counts: j.zero_counts,
                gear: j.gear,
            })
            .collect(),
    };
    for (i, t) in tables.iter_mut().enumerate() {
        let j = calibrated(i, &joints[i], zero[i], moved[i]).map_err(anyhow::Error::msg)?;
        (t.direction, t.zero_counts) = (j.direction, j.zero_counts);
        println!(
            "joint {i} ({}): servo {} direction {:+} zero_counts {}",
            names[i], t.id, t.direction, t.zero_counts
        );
    }
    let mut bridge = set.bridge.clone();
    bridge.servo = Some(tables.clone());
    bridge.validate(model)?;
    let settings = tellegen_servo_bridge::actuators::ServoSettings::new(&bridge, model.nv());
    println!(
        "servos calibrate: the check moves the arm to its reference pose, then each joint to +{} \
         and back, at most {} rad/s",
        a.angle, a.speed
    );
    let mut servos = Servos::start(c, settings, model.clone())?;
    let mut answer = Ok(());
    check_calibration(&mut servos, model, a.angle, a.speed, 50.0, |i, peak| {
        let said = ask(&format!(
            "joint {i} ({}) went to {peak:+.3} and back: in its positive sense? [y/n]",
            names[i]
        ));
        match said {
            Ok(s) => s.starts_with('y'),
            Err(e) => {
                answer = Err(e);
                false
            }
        }
    })?;
    answer?;
    Ok(tables)
}

/// Put `tables` as the `[[bridge.servo]]` array of the set file at `path`, its other keys and
/// comments kept.
fn write_tables(
    path: &std::path::Path,
    tables: &[tellegen_servo_bridge::ServoTable],
) -> Result<()> {
    use toml_edit::{ArrayOfTables, DocumentMut, Item, Table, value};
    let text = std::fs::read_to_string(path)?;
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let bridge = bridge_table(&mut doc, path)?;
    let mut array = ArrayOfTables::new();
    for t in tables {
        let mut table = Table::new();
        if let Some(j) = &t.joint {
            table["joint"] = value(j.as_str());
        }
        table["id"] = value(i64::from(t.id));
        table["direction"] = value(t.direction);
        table["zero_counts"] = value(t.zero_counts);
        table["gear"] = value(t.gear);
        if let Some(m) = t.mode {
            table["mode"] = value(match m {
                tellegen_servo_bridge::Mode::Torque => "torque",
                tellegen_servo_bridge::Mode::Position => "position",
            });
        }
        array.push(table);
    }
    bridge.insert("servo", Item::ArrayOfTables(array));
    std::fs::write(path, doc.to_string())?;
    Ok(())
}

fn identify(a: IdentifyArgs) -> Result<()> {
    use tellegen_servo_bridge::identify::{IdentifyConfig, identify};
    use tellegen_servo_bridge::{TakenOver, take_over};
    let set = tellegen_launch::SetConfig::load_or_sim(Some(&a.config))?;
    let pose = parse_pose(&a.pose).map_err(|e| anyhow::anyhow!("--pose {e}"))?;
    let mut config = IdentifyConfig::about(&set.model, pose);
    if !a.joints.is_empty() {
        config.joints = a.joints;
    }
    let joints = set.joints();
    // the samples' timing is the fit's: the control loops' priority where permitted
    tellegen_transport::realtime::promote_or_warn(
        Some(tellegen_transport::realtime::LOOP_PRIORITY),
        "servos identify",
    );
    println!(
        "servos identify: joints {:?} driven in turn by PWM about {:?} for {} s each, the others \
         held by their servos",
        config.joints, config.pose, config.duration_s
    );
    let fits = match take_over(&set.bridge, &set.model, &set.q0)? {
        TakenOver::Ideal(_) => bail!("bridge.bus = ideal: identify needs servos"),
        TakenOver::Sim(mut s) => identify(&mut s, &set.model, &joints, &config)?,
        TakenOver::Serial(mut s) => identify(&mut s, &set.model, &joints, &config)?,
    };
    for f in &fits {
        println!("{f}");
    }
    let mean = |x: fn(&tellegen_servo_bridge::identify::DriveFit) -> f64| {
        fits.iter().map(x).sum::<f64>() / fits.len() as f64
    };
    let (stall, speed) = (mean(|f| f.stall_torque), mean(|f| f.no_load_speed));
    println!(
        "servos identify: the drives: stall torque {stall:.3} N m, no-load speed {speed:.2} rad/s"
    );
    if a.write {
        use toml_edit::{DocumentMut, Item, Table, value};
        let text = std::fs::read_to_string(&a.config)?;
        let mut doc: DocumentMut = text
            .parse()
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.config.display()))?;
        let mut motor = Table::new();
        motor["stall_torque"] = value((stall * 1e3).round() / 1e3);
        motor["no_load_speed"] = value((speed * 1e2).round() / 1e2);
        bridge_table(&mut doc, &a.config)?.insert("motor", Item::Table(motor));
        std::fs::write(&a.config, doc.to_string())?;
        println!(
            "servos identify: [bridge.motor] of {} written",
            a.config.display()
        );
    }
    Ok(())
}

/// The `[bridge]` table of a set file being edited (made if missing).
fn bridge_table<'d>(
    doc: &'d mut toml_edit::DocumentMut,
    path: &std::path::Path,
) -> Result<&'d mut toml_edit::Table> {
    doc.entry("bridge")
        .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()))
        .as_table_mut()
        .ok_or_else(|| anyhow::anyhow!("{}: `bridge` is not a table", path.display()))
}
