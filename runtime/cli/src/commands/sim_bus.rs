//! `tellegen sim-bus --pty`: the simulated HerkuleX bus behind a pseudo-terminal, for any serial
//! client (another HerkuleX library, a terminal, `tellegen bridge` with a `serial://` bus). The
//! set file gives the model, the joint <-> servo mapping and the initial pose; `--bus` the bus's
//! settings. Runs until SIGINT/SIGTERM, then prints what the bus saw.
//!
//! A hand on the arm, on stdin: a line `place Q1,Q2,...` puts the joints there at rest (what a
//! person does to an arm with its torque off during a calibration).

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use tellegen_launch::SetConfig;
use tellegen_servo_bridge::{Bus, OpenBus, open_bus};
use tellegen_sim_bus::{PtyBus, describe};
use tellegen_transport::realtime::{SERVO_FIRMWARE_PRIORITY, promote_or_warn};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Expose the bus as a pseudo-terminal and print its path (the one way so far).
    #[arg(long)]
    pty: bool,
    /// Set file (model, `[[bridge.servo]]` mapping, initial pose); default: the built-in set.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// The simulated bus, instead of the set's `bridge.bus`: `sim://?baud=115200&corrupt=0.01`.
    #[arg(long)]
    bus: Option<String>,
}

pub fn run(a: Args, set: SetConfig) -> Result<()> {
    if !a.pty {
        bail!("sim-bus: say how to expose the bus: --pty");
    }
    let bus = match &a.bus {
        Some(url) => url.parse::<Bus>()?,
        None => set.bridge.bus.clone(),
    };
    let joints = set.joints();
    let arm = set.bus_arm(&joints);
    let Bus::Sim(config) = &bus else {
        bail!("sim-bus serves a simulated bus (sim://...), not {bus}");
    };
    if config.watchdog.is_some() {
        bail!(
            "sim-bus --pty: the bus URL's watchdog=: a pseudo-terminal carries no modem \
             lines, so no watchdog relay can hang on one (watchdog= is for the bridge's own \
             simulated bus)"
        );
    }
    let baud = config.baud;
    let OpenBus::Sim(sim) = open_bus(&bus, &arm)? else {
        unreachable!("a sim:// bus opens as the simulated bus")
    };
    // the ids the servos answer at: the set's mapping, or the bus URL's (`ids=`)
    let ids = config
        .ids
        .clone()
        .unwrap_or_else(|| joints.iter().map(|j| j.id).collect());
    // the servos' firmware: above the bridge's loop, which it must never wait behind
    let pty = PtyBus::serve(*sim, || {
        promote_or_warn(Some(SERVO_FIRMWARE_PRIORITY), "sim-bus servos")
    })
    .context("opening a pseudo-terminal")?;
    println!(
        "sim-bus: {} servos (ids {ids:?}) at {baud} baud on {}",
        ids.len(),
        pty.path().display()
    );
    std::io::stdout().flush()?;
    let hand = pty.hand();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::stdin().lock().lines().map_while(Result::ok) {
            let Some(q) = line.trim().strip_prefix("place ") else {
                eprintln!("sim-bus: `{line}`: the hand knows only `place Q1,Q2,...`");
                continue;
            };
            let q: Result<Vec<f64>, _> = q.split(',').map(|x| x.trim().parse::<f64>()).collect();
            match q {
                Ok(q) => match hand.place(q.clone()) {
                    Ok(()) => {
                        println!("sim-bus: the arm placed at {q:?}");
                        let _ = std::io::stdout().flush();
                    }
                    Err(e) => eprintln!("sim-bus: `{line}`: {e}"),
                },
                Err(e) => eprintln!("sim-bus: `{line}`: {e}"),
            }
        }
    });
    super::connection::serve(|stop| async {
        stop.await;
        Ok(())
    })?;
    let bus = pty.stop().context("stopping the pseudo-terminal server")?;
    println!("sim-bus: {}", describe(&bus.stats()));
    Ok(())
}
