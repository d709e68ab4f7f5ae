//! The register map of the DRS-0101: EEP (non-volatile, copied into RAM at reboot) and RAM.
//!
//! EEP addresses 6..=53 mirror RAM 0..=47 (RAM = EEP - 6). Two-byte registers are
//! little-endian. Sources disagree on Desired Velocity (1 or 2 bytes): taken as 2 bytes here; the
//! default of Overload PWM Threshold is unverified: 1023 here (never overloads on PWM alone).

/// Which memory a request addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Memory {
    /// Non-volatile registers (copied into RAM at reboot).
    Eep,
    /// Working registers.
    Ram,
}

/// Whether a request may write a register.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Access {
    /// Read only.
    ReadOnly,
    /// Read and written.
    ReadWrite,
}

/// One register: where it lives, its size and default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Register {
    /// Its name in the manual.
    pub name: &'static str,
    /// EEP address, if it has one.
    pub eep: Option<u8>,
    /// RAM address, if it has one.
    pub ram: Option<u8>,
    /// 1 or 2 bytes.
    pub size: u8,
    /// Access in EEP (model and version are read only).
    pub eep_access: Access,
    /// Access in RAM (measurements are read only).
    pub ram_access: Access,
    /// Factory default.
    pub default: u16,
}

impl Register {
    /// The register's address in `memory`, if it lives there.
    pub fn addr(&self, memory: Memory) -> Option<u8> {
        match memory {
            Memory::Eep => self.eep,
            Memory::Ram => self.ram,
        }
    }

    /// Whether a request may write it in `memory`.
    pub fn access(&self, memory: Memory) -> Access {
        match memory {
            Memory::Eep => self.eep_access,
            Memory::Ram => self.ram_access,
        }
    }

    /// Decode the register's value from `size` little-endian bytes.
    pub fn value(&self, bytes: &[u8]) -> Option<u16> {
        match (self.size, bytes) {
            (1, [b]) => Some(u16::from(*b)),
            (2, [lo, hi]) => Some(u16::from_le_bytes([*lo, *hi])),
            _ => None,
        }
    }
}

/// Bytes of EEP.
pub const EEP_SIZE: usize = 54;
/// Bytes of RAM.
pub const RAM_SIZE: usize = 74;
/// RAM address = EEP address - this, for the registers that live in both.
pub const EEP_TO_RAM: u8 = 6;

use Access::{ReadOnly as RO, ReadWrite as RW};

const fn eep_only(name: &'static str, eep: u8, access: Access, default: u16) -> Register {
    Register {
        name,
        eep: Some(eep),
        ram: None,
        size: 1,
        eep_access: access,
        ram_access: RO,
        default,
    }
}

const fn both(name: &'static str, eep: u8, size: u8, default: u16) -> Register {
    Register {
        name,
        eep: Some(eep),
        ram: Some(eep - EEP_TO_RAM),
        size,
        eep_access: RW,
        ram_access: RW,
        default,
    }
}

const fn ram(name: &'static str, ram: u8, size: u8, access: Access) -> Register {
    Register {
        name,
        eep: None,
        ram: Some(ram),
        size,
        eep_access: RO,
        ram_access: access,
        default: 0,
    }
}

pub use map::*;

/// The register map, one constant per register of the manual, named as the manual names it
/// (its `name` field), with its addresses, size, access and default: the constant is its own
/// documentation, and [`crate::registers::ALL`] lists them in address order.
#[allow(missing_docs)]
mod map {
    use super::{RO, RW, Register, both, eep_only, ram};

    pub const MODEL_NO1: Register = eep_only("Model No1", 0, RO, 0x01);
    pub const MODEL_NO2: Register = eep_only("Model No2", 1, RO, 0x01);
    pub const VERSION1: Register = eep_only("Version1", 2, RO, 0x01);
    pub const VERSION2: Register = eep_only("Version2", 3, RO, 0x00);
    pub const BAUD_RATE: Register = eep_only("Baud Rate", 4, RW, 0x10);
    pub const ID: Register = both("ID", 6, 1, 0xFD);
    pub const ACK_POLICY: Register = both("ACK Policy", 7, 1, 1);
    pub const ALARM_LED_POLICY: Register = both("Alarm LED Policy", 8, 1, 0x7F);
    pub const TORQUE_POLICY: Register = both("Torque Policy", 9, 1, 0x35);
    pub const MAX_TEMPERATURE: Register = both("Max Temperature", 11, 1, 222);
    pub const MIN_VOLTAGE: Register = both("Min Voltage", 12, 1, 91);
    pub const MAX_VOLTAGE: Register = both("Max Voltage", 13, 1, 137);
    pub const ACCELERATION_RATIO: Register = both("Acceleration Ratio", 14, 1, 25);
    pub const MAX_ACCELERATION_TIME: Register = both("Max Acceleration Time", 15, 1, 45);
    pub const DEAD_ZONE: Register = both("Dead Zone", 16, 1, 0);
    pub const SATURATOR_OFFSET: Register = both("Saturator Offset", 17, 1, 0);
    pub const SATURATOR_SLOPE: Register = both("Saturator Slope", 18, 2, 0);
    pub const PWM_OFFSET: Register = both("PWM Offset", 20, 1, 0);
    pub const MIN_PWM: Register = both("Min PWM", 21, 1, 0);
    pub const MAX_PWM: Register = both("Max PWM", 22, 2, 1023);
    pub const OVERLOAD_PWM_THRESHOLD: Register = both("Overload PWM Threshold", 24, 2, 1023);
    pub const MIN_POSITION: Register = both("Min Position", 26, 2, 21);
    pub const MAX_POSITION: Register = both("Max Position", 28, 2, 1002);
    pub const POSITION_KP: Register = both("Position Kp", 30, 2, 440);
    pub const POSITION_KD: Register = both("Position Kd", 32, 2, 8000);
    pub const POSITION_KI: Register = both("Position Ki", 34, 2, 0);
    pub const POSITION_FF1: Register = both("Position Feedforward 1st Gain", 36, 2, 0);
    pub const POSITION_FF2: Register = both("Position Feedforward 2nd Gain", 38, 2, 0);
    pub const LED_BLINK_PERIOD: Register = both("LED Blink Period", 44, 1, 45);
    pub const ADC_FAULT_CHECK_PERIOD: Register = both("ADC Fault Check Period", 45, 1, 45);
    pub const PACKET_GARBAGE_CHECK_PERIOD: Register =
        both("Packet Garbage Check Period", 46, 1, 18);
    pub const STOP_DETECTION_PERIOD: Register = both("Stop Detection Period", 47, 1, 27);
    pub const OVERLOAD_DETECTION_PERIOD: Register = both("Overload Detection Period", 48, 1, 150);
    pub const STOP_THRESHOLD: Register = both("Stop Threshold", 49, 1, 3);
    pub const INPOSITION_MARGIN: Register = both("Inposition Margin", 50, 1, 3);
    pub const CALIBRATION_DIFFERENCE: Register = both("Calibration Difference", 53, 1, 0);
    pub const STATUS_ERROR: Register = ram("Status Error", 48, 1, RW);
    pub const STATUS_DETAIL: Register = ram("Status Detail", 49, 1, RW);
    pub const TORQUE_CONTROL: Register = ram("Torque Control", 52, 1, RW);
    pub const LED_CONTROL: Register = ram("LED Control", 53, 1, RW);
    pub const VOLTAGE: Register = ram("Voltage", 54, 1, RO);
    pub const TEMPERATURE: Register = ram("Temperature", 55, 1, RO);
    pub const CURRENT_CONTROL_MODE: Register = ram("Current Control Mode", 56, 1, RO);
    pub const TICK: Register = ram("Tick", 57, 1, RO);
    pub const CALIBRATED_POSITION: Register = ram("Calibrated Position", 58, 2, RO);
    pub const ABSOLUTE_POSITION: Register = ram("Absolute Position", 60, 2, RO);
    pub const DIFFERENTIAL_POSITION: Register = ram("Differential Position", 62, 2, RO);
    pub const PWM: Register = ram("PWM", 64, 2, RO);
    pub const ABSOLUTE_GOAL_POSITION: Register = ram("Absolute Goal Position", 68, 2, RO);
    pub const ABSOLUTE_DESIRED_TRAJECTORY_POSITION: Register =
        ram("Absolute Desired Trajectory Position", 70, 2, RO);
    pub const DESIRED_VELOCITY: Register = ram("Desired Velocity", 72, 2, RO);
}

/// Every register, in EEP then RAM address order.
pub const ALL: &[Register] = &[
    MODEL_NO1,
    MODEL_NO2,
    VERSION1,
    VERSION2,
    BAUD_RATE,
    ID,
    ACK_POLICY,
    ALARM_LED_POLICY,
    TORQUE_POLICY,
    MAX_TEMPERATURE,
    MIN_VOLTAGE,
    MAX_VOLTAGE,
    ACCELERATION_RATIO,
    MAX_ACCELERATION_TIME,
    DEAD_ZONE,
    SATURATOR_OFFSET,
    SATURATOR_SLOPE,
    PWM_OFFSET,
    MIN_PWM,
    MAX_PWM,
    OVERLOAD_PWM_THRESHOLD,
    MIN_POSITION,
    MAX_POSITION,
    POSITION_KP,
    POSITION_KD,
    POSITION_KI,
    POSITION_FF1,
    POSITION_FF2,
    LED_BLINK_PERIOD,
    ADC_FAULT_CHECK_PERIOD,
    PACKET_GARBAGE_CHECK_PERIOD,
    STOP_DETECTION_PERIOD,
    OVERLOAD_DETECTION_PERIOD,
    STOP_THRESHOLD,
    INPOSITION_MARGIN,
    CALIBRATION_DIFFERENCE,
    STATUS_ERROR,
    STATUS_DETAIL,
    TORQUE_CONTROL,
    LED_CONTROL,
    VOLTAGE,
    TEMPERATURE,
    CURRENT_CONTROL_MODE,
    TICK,
    CALIBRATED_POSITION,
    ABSOLUTE_POSITION,
    DIFFERENTIAL_POSITION,
    PWM,
    ABSOLUTE_GOAL_POSITION,
    ABSOLUTE_DESIRED_TRAJECTORY_POSITION,
    DESIRED_VELOCITY,
];

/// Torque Control values (RAM 52).
pub mod torque {
    /// Motor free (no torque).
    pub const FREE: u8 = 0x00;
    /// Motor windings shorted: the servo brakes.
    pub const BRAKE: u8 = 0x40;
    /// Torque on: the servo follows its goal.
    pub const ON: u8 = 0x60;
}

/// The register at address `addr` of `memory` (its first byte), if any.
pub fn at(memory: Memory, addr: u8) -> Option<&'static Register> {
    ALL.iter().find(|r| r.addr(memory) == Some(addr))
}

/// The register whose bytes cover address `addr` of `memory`, if any.
pub fn covering(memory: Memory, addr: u8) -> Option<&'static Register> {
    ALL.iter().find(|r| {
        r.addr(memory)
            .is_some_and(|a| (a..a + r.size).contains(&addr))
    })
}

/// Size of a memory in bytes.
pub fn size(memory: Memory) -> usize {
    match memory {
        Memory::Eep => EEP_SIZE,
        Memory::Ram => RAM_SIZE,
    }
}
