//! Unit conversions between the servo's raw values and SI units.
//!
//! Position: 0.325 deg per count, 512 = centre, 0..=1023 (about 333 deg in all; PROTOCOL.md's
//! "about 320 deg" and its 29.09 deg/s per velocity count assume 0.3258 deg per count, a 0.2 %
//! difference; the public drivers use 0.325).

use crate::error::EncodeError;

/// Degrees per position count.
pub const DEG_PER_COUNT: f64 = 0.325;
/// The centre position (0 rad).
pub const CENTRE_COUNTS: u16 = 512;
/// Largest calibrated position / JOG position.
pub const MAX_COUNTS: u16 = 1023;
/// Radians per position count.
pub const RAD_PER_COUNT: f64 = DEG_PER_COUNT * std::f64::consts::PI / 180.0;
/// One tick of the servo's clock (playtime unit, Differential Position period) \[s\].
pub const TICK_S: f64 = 0.0112;
/// Largest playtime \[ticks\].
pub const MAX_PLAYTIME: u8 = 254;
/// Largest PWM duty magnitude (the JOG value in continuous-rotation mode).
pub const MAX_PWM: u16 = 1023;
/// Volts per raw Voltage count.
pub const VOLTS_PER_COUNT: f64 = 0.074;

/// Angle of a calibrated position \[rad\] (0 at the centre).
pub fn rad_from_counts(counts: u16) -> f64 {
    (f64::from(counts) - f64::from(CENTRE_COUNTS)) * RAD_PER_COUNT
}

/// The nearest calibrated position of an angle, which must fall within 0..=1023 counts.
pub fn counts_from_rad(rad: f64) -> Result<u16, EncodeError> {
    let c = (rad / RAD_PER_COUNT + f64::from(CENTRE_COUNTS)).round();
    if c.is_finite() && (0.0..=f64::from(MAX_COUNTS)).contains(&c) {
        Ok(c as u16)
    } else {
        Err(EncodeError::Range {
            what: "position [rad]",
            value: rad,
            range: "-2.90..=2.90 (0..=1023 counts)",
        })
    }
}

/// Velocity of a Differential Position reading (counts per tick) [rad/s].
pub fn rad_per_s_from_differential(counts_per_tick: i16) -> f64 {
    f64::from(counts_per_tick) * RAD_PER_COUNT / TICK_S
}

/// Differential Position reading (counts per tick, nearest) of a velocity [rad/s], saturated to
/// the register's range.
pub fn differential_from_rad_per_s(rad_per_s: f64) -> i16 {
    (rad_per_s * TICK_S / RAD_PER_COUNT)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// Playtime of a duration, nearest tick, 0..=254 ticks (0..=2.845 s).
pub fn playtime_from_secs(s: f64) -> Result<u8, EncodeError> {
    let t = (s / TICK_S).round();
    if t.is_finite() && (0.0..=f64::from(MAX_PLAYTIME)).contains(&t) {
        Ok(t as u8)
    } else {
        Err(EncodeError::Range {
            what: "playtime [s]",
            value: s,
            range: "0..=2.845 (0..=254 ticks of 11.2 ms)",
        })
    }
}

/// Duration of a playtime \[s\].
pub fn secs_from_playtime(ticks: u8) -> f64 {
    f64::from(ticks) * TICK_S
}

/// Signed PWM value of a duty cycle in -1..=1.
pub fn pwm_from_duty(duty: f64) -> Result<i16, EncodeError> {
    if duty.is_finite() && (-1.0..=1.0).contains(&duty) {
        Ok((duty * f64::from(MAX_PWM)).round() as i16)
    } else {
        Err(EncodeError::Range {
            what: "PWM duty",
            value: duty,
            range: "-1..=1",
        })
    }
}

/// Duty cycle of a signed PWM value.
pub fn duty_from_pwm(pwm: i16) -> f64 {
    f64::from(pwm) / f64::from(MAX_PWM)
}

/// Supply voltage of a raw Voltage reading \[V\].
pub fn volts_from_raw(raw: u8) -> f64 {
    f64::from(raw) * VOLTS_PER_COUNT
}

/// Raw Voltage count of a supply voltage (nearest, saturated to 0..=255).
pub fn raw_from_volts(volts: f64) -> u8 {
    (volts / VOLTS_PER_COUNT).round().clamp(0.0, 255.0) as u8
}

/// Baud rate of an EEP Baud Rate code: 2 000 000 / (code + 1).
pub fn baud_from_code(code: u8) -> u32 {
    2_000_000 / (u32::from(code) + 1)
}

/// The Baud Rate code of a baud rate, if one is within 3 % (115 200 -> 0x10, 666 666 -> 0x02).
pub fn code_from_baud(baud: u32) -> Option<u8> {
    if baud == 0 {
        return None;
    }
    let code = (2_000_000.0 / f64::from(baud) - 1.0).round();
    if !(0.0..=255.0).contains(&code) {
        return None;
    }
    let code = code as u8;
    let actual = f64::from(baud_from_code(code));
    ((actual - f64::from(baud)).abs() <= 0.03 * f64::from(baud)).then_some(code)
}
