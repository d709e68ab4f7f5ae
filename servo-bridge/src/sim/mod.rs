//! The simulated HerkuleX bus: byte-level emulated DRS-0101 servos ([`SimServo`]) on one wire
//! with its timing ([`SimBus`]), their drives moving the arm through the dynamics core.

mod bus;
mod pty;
mod servo;

pub use bus::{RELEASES_KEPT, Release, SimBus, SimBusConfig, SimBusStats};
pub use pty::{PtyBus, describe};
pub use servo::{AMBIENT_TEMPERATURE_RAW, Drive, Fault, GAIN_SCALE, SUPPLY_RAW, SimServo};
