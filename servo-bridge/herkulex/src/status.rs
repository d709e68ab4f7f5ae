//! The two status bytes that end every ACK (RAM 48 and 49).

use bitflags::bitflags;

bitflags! {
    /// Status Error (RAM 48). Written 0 to clear. A bit set in the Torque Policy register
    /// releases torque when it occurs; one set in the Alarm LED Policy blinks the red LED.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct StatusError: u8 {
        /// The supply voltage outside Min Voltage..=Max Voltage.
        const INPUT_VOLTAGE = 0x01;
        /// The position outside Min Position..=Max Position.
        const POSITION_LIMIT = 0x02;
        /// The temperature above Max Temperature.
        const TEMPERATURE = 0x04;
        /// A packet the servo could not take (its detail in Status Detail).
        const INVALID_PACKET = 0x08;
        /// The PWM above Overload PWM Threshold for Overload Detection Period.
        const OVERLOAD = 0x10;
        /// A fault of the motor driver.
        const DRIVER_FAULT = 0x20;
        /// The EEP's contents damaged.
        const EEP_DISTORTED = 0x40;
    }
}

bitflags! {
    /// Status Detail (RAM 49).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct StatusDetail: u8 {
        /// The servo is moving.
        const MOVING = 0x01;
        /// The position within Inposition Margin of the goal.
        const INPOSITION = 0x02;
        /// A packet with a checksum mismatch (with INVALID_PACKET).
        const CHECKSUM_ERROR = 0x04;
        /// A packet with an unknown command (with INVALID_PACKET).
        const UNKNOWN_COMMAND = 0x08;
        /// A request beyond the register map (with INVALID_PACKET).
        const REGISTER_RANGE = 0x10;
        /// Bytes the decoder dropped (with INVALID_PACKET).
        const GARBAGE = 0x20;
        /// Torque is on.
        const MOTOR_ON = 0x40;
    }
}

/// Both status bytes, as an ACK carries them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Status {
    /// Status Error.
    pub error: StatusError,
    /// Status Detail.
    pub detail: StatusDetail,
}

impl Status {
    /// From the two bytes; bits with no meaning (bit 7) are dropped.
    pub fn from_bytes(error: u8, detail: u8) -> Status {
        Status {
            error: StatusError::from_bits_truncate(error),
            detail: StatusDetail::from_bits_truncate(detail),
        }
    }

    /// The two bytes, error first.
    pub fn to_bytes(self) -> [u8; 2] {
        [self.error.bits(), self.detail.bits()]
    }
}

macro_rules! display_flags {
    ($t:ty) => {
        /// The flag names joined by ` | ` (`none` when empty).
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                if self.is_empty() {
                    f.write_str("none")
                } else {
                    bitflags::parser::to_writer(self, f)
                }
            }
        }
    };
}

display_flags!(StatusError);
display_flags!(StatusDetail);
