//! The simulated bus behind [`Port`], in one of two clocks: bus time that passes only as the
//! host waits on it (lockstep, as fast as the host runs), or bus time that follows the wall clock
//! (the running bridge, whose cycles must take what they take on a real wire).

use std::io;
use std::time::{Duration, Instant};

use tellegen_port::{ModemLine, Port, READ_CHUNK};

use crate::SimBus;

/// The last stretch of a wall-clock wait spent spinning rather than asleep [s].
const SPIN_S: f64 = 60e-6;

/// Who moves the simulated bus's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Bus time passes only as the host waits on it: as fast as the host runs.
    Lockstep,
    /// Bus time follows the wall clock from the port's creation; reads sleep until bytes are due.
    WallClock,
}

/// The simulated bus behind [`Port`].
#[derive(Debug)]
pub struct SimPort {
    bus: SimBus,
    pacing: Pacing,
    epoch: Instant,
}

impl SimPort {
    /// A port onto `bus`, its time kept by `pacing` (the wall clock's from now on).
    pub fn new(mut bus: SimBus, pacing: Pacing) -> SimPort {
        let epoch = match pacing {
            Pacing::WallClock => bus.start_wall_clock(),
            Pacing::Lockstep => Instant::now(),
        };
        SimPort { bus, pacing, epoch }
    }

    /// The bus behind the port.
    pub fn bus(&self) -> &SimBus {
        &self.bus
    }

    /// The same, to change (its servos' faults, a hand on the arm).
    pub fn bus_mut(&mut self) -> &mut SimBus {
        &mut self.bus
    }

    /// Give the bus back.
    pub fn into_bus(self) -> SimBus {
        self.bus
    }

    /// How the port keeps bus time.
    pub fn pacing(&self) -> Pacing {
        self.pacing
    }

    fn catch_up(&mut self, t: f64) -> io::Result<()> {
        self.bus.advance_to(t).map_err(io::Error::other)
    }

    fn wall(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }
}

impl Port for SimPort {
    /// Lockstep: bus time passes until `t` without traffic. Wall-clock pacing: sleeps until
    /// then.
    fn idle_until(&mut self, t: f64) -> io::Result<()> {
        if self.pacing == Pacing::WallClock {
            // sleep to just short of the deadline, then spin: a wake-up from sleep is late by
            // tens of microseconds, a byte at 666 666 baud lasts 15
            let wait = t - self.wall();
            if wait > SPIN_S {
                std::thread::sleep(Duration::from_secs_f64(wait - SPIN_S));
            }
            while self.wall() < t {
                std::hint::spin_loop();
            }
        }
        self.catch_up(t)
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.pacing == Pacing::WallClock {
            self.catch_up(self.wall())?;
        }
        self.bus.send(bytes);
        Ok(())
    }

    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        let start = self.now();
        let deadline = start + timeout.as_secs_f64();
        self.catch_up(start)?;
        loop {
            let n = self.bus.receive(buf, READ_CHUNK);
            if n > 0 {
                return Ok(n);
            }
            let now = self.bus.now();
            if now >= deadline {
                return Ok(0);
            }
            // Nothing changes on the wire before the next byte arrives somewhere. A request still
            // on its way is taken by the servos at once (bus time runs ahead of the wall clock by
            // at most its wire time), and a reply is handed over as one burst when its last
            // byte is in, as a UART with an idle-line timeout does: one wait per reply.
            let next = match self.bus.burst_end() {
                Some(end) => Some(end),
                None => {
                    if let Some(t) = self.bus.host_bytes_arrived_at() {
                        self.catch_up(t.min(deadline))?;
                        continue;
                    }
                    None
                }
            };
            self.idle_until(next.map_or(deadline, |t| t.min(deadline)).max(now))?;
        }
    }

    fn clear_input(&mut self) -> io::Result<usize> {
        Ok(self.bus.discard_arrived())
    }

    fn byte_time(&self) -> f64 {
        self.bus.byte_time()
    }

    fn now(&self) -> f64 {
        match self.pacing {
            Pacing::Lockstep => self.bus.now(),
            Pacing::WallClock => self.wall(),
        }
    }

    fn adapter_latency(&self) -> f64 {
        self.bus.config().ftdi_latency.unwrap_or(0.0)
    }

    fn set_line(&mut self, line: ModemLine, level: bool) -> io::Result<()> {
        if self.pacing == Pacing::WallClock {
            self.catch_up(self.wall())?;
        }
        self.bus.set_line(line, level);
        Ok(())
    }
}
