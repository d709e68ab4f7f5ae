//! `tellegen servos calibrate`: each joint's zero and direction from where a person puts the
//! arm. With torque off the arm is placed at its reference pose (every joint at 0) and each
//! servo's position read: its zero. Then every joint is moved by hand in its positive sense (the
//! model's, about 30 degrees): the sign of each servo's change is its direction. The mapping is
//! then checked on the servos' own position controllers, one joint at a time moving slowly from
//! 0 to a small angle and back while the person watches it go the right way.

use tellegen_drive::JointServo;
use tellegen_dynamics::Model;
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::RAD_PER_COUNT;
use tellegen_port::{BusError, Client, Port};

use crate::actuators::Servos;
use crate::moves::Mover;
use crate::{Error, Result};

/// Reads averaged per servo for a calibration's pose.
pub const POSE_READS: u32 = 10;

/// The least a joint must be moved by hand for its direction to be read \[rad\]: 10 degrees,
/// beyond any doubt of the readings' quantisation (0.33 degrees a count).
pub const LEAST_MOVE: f64 = 0.1745;

/// Servo `ids`' Calibrated Positions \[counts\], each the mean of [`POSE_READS`] reads.
pub fn mean_positions<P: Port>(c: &mut Client<P>, ids: &[u8]) -> Result<Vec<f64>, BusError> {
    let mut sum = vec![0.0; ids.len()];
    for _ in 0..POSE_READS {
        for (s, id) in sum.iter_mut().zip(ids) {
            let (counts, _) = c.read(*id, Memory::Ram, &reg::CALIBRATED_POSITION)?;
            *s += f64::from(counts & 0x03FF);
        }
    }
    Ok(sum.into_iter().map(|s| s / f64::from(POSE_READS)).collect())
}

/// Joint `i`'s mapping from its servo's positions \[counts\] at the reference pose (`zero`, the
/// joint at 0) and with the joint moved by hand in its positive sense (`moved`): its zero (to a
/// tenth of a count) and direction; the id and the gear of `table`.
pub fn calibrated(
    i: usize,
    table: &JointServo,
    zero: f64,
    moved: f64,
) -> std::result::Result<JointServo, String> {
    let by = (moved - zero) * RAD_PER_COUNT / table.gear;
    if by.abs() < LEAST_MOVE {
        return Err(format!(
            "joint {i} (servo {}) moved {:.1} degrees: move it about 30 degrees in its positive \
             sense",
            table.id,
            by.to_degrees()
        ));
    }
    Ok(JointServo {
        direction: by.signum(),
        zero_counts: (zero * 10.0).round() / 10.0,
        ..*table
    })
}

/// Check a calibration on the servos (started with it): from where the arm is to the reference
/// pose, then one joint at a time from 0 to `angle` (within its limits) and back, the others
/// held at 0, no joint faster than `speed`, at `rate_hz`. `watched(i, reached)` is asked after
/// joint i moved, `reached` its largest reading on the way: the person watching says whether it
/// went the right way; `false` ends the check with an error naming the joint. A joint whose
/// reading did not reach the angle within 0.03 rad ends it too. Ends at the reference pose, in
/// the safe state.
pub fn check_calibration<P: Port>(
    servos: &mut Servos<P>,
    model: &Model,
    angle: f64,
    speed: f64,
    rate_hz: f64,
    mut watched: impl FnMut(usize, f64) -> bool,
) -> Result<Vec<f64>> {
    let n = model.nv();
    // the reference pose (every joint at 0) and a step from it in each joint's positive sense
    // must lie within the joints' limits
    for (i, j) in model.joints.iter().enumerate() {
        if !(j.limits.lower <= 0.0 && j.limits.upper > 0.0) {
            return Err(Error::NoRoomToCalibrate {
                joint: i,
                lower: j.limits.lower,
                upper: j.limits.upper,
            });
        }
    }
    let mut m = Mover::new(servos, rate_hz, "the calibration check")?;
    let reference = vec![0.0; n];
    let here = m.reading().q.clone();
    m.travel(&here, &reference, model, speed)?;
    let mut reached = Vec::with_capacity(n);
    for (i, j) in model.joints.iter().enumerate() {
        let to = angle.min(0.5 * j.limits.upper);
        let mut out = reference.clone();
        out[i] = to;
        m.travel(&reference, &out, model, speed)?;
        m.hold(&out, 0.5)?;
        let peak = m.reading().q[i];
        m.travel(&out, &reference, model, speed)?;
        if (peak - to).abs() > 0.03 {
            return Err(Error::NotFollowing {
                joint: i,
                reached: peak,
                goal: to,
            });
        }
        if !watched(i, peak) {
            return Err(Error::WrongSense { joint: i });
        }
        reached.push(peak);
    }
    m.step(crate::actuators::Actuation::Safe)?;
    Ok(reached)
}
