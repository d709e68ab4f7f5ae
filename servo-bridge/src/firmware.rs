//! The envelope the servos keep themselves: what the bridge writes into each servo's RAM right
//! after it has braked them at start, and reads back (a RAM write is not acknowledged under the
//! default ACK policy, so only the read-back says it took).
//!
//! - **Min / Max Position** (RAM 20, 22): the joint's limits widened by `bridge.servo_margin`
//!   (wider than the bridge's own `bridge.position_margin`, so that the bridge's brake acts
//!   first while it lives), within the factory range 21..=1002 counts. The servo flags
//!   `POSITION_LIMIT` beyond them and clamps goal positions to them.
//! - **Max PWM** (RAM 16): the duty at which the drive gives the joint's effort limit at rest
//!   (the model's `effort`; 1023 without one): `tau_stall u` caps what the drive pushes with.
//! - **Torque Policy** (RAM 3): the factory policy (0x35: voltage, temperature, overload, driver
//!   fault release the torque), and `POSITION_LIMIT` too for a joint gravity does no work on
//!   ([`gravity_free`]): for it, a servo beyond its position limits stops driving (the drive is
//!   freed) even when the bridge is gone. Not for a joint that would fall when freed: there a
//!   freed drive is worse than a flagged one, and the relay behind the bridge's watchdog
//!   (docs/hardware.md) is the backstop. `bridge.release_at_position_limit` overrides the choice
//!   per joint.
//!
//! What the HerkuleX manual (v1.10) promises: Min / Max Position are "minimum / maximum
//! position value (0~1023)", status error 0x02 "exceed allowed POT limit range", Max PWM "sets
//! maximum PWM value", the Torque Policy "releases torque according to policy". It does not say
//! whether a servo in continuous-rotation (PWM) mode, the mode torque control runs in, checks
//! Min / Max Position: the simulated servos do in every mode; on a real DRS-0101 it must be
//! checked on the bench (docs/hardware.md) before the position backstop is counted on.

use tellegen_drive::{JointServo, Motor};
use tellegen_dynamics::{Data, Joint, JointKind, Model, gravity_torque};
use tellegen_herkulex::StatusError;
use tellegen_herkulex::registers as reg;
use tellegen_herkulex::units::{CENTRE_COUNTS, MAX_PWM, RAD_PER_COUNT};

/// What one servo is set to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoEnvelope {
    /// Min / Max Position [calibrated counts].
    pub min_position: u16,
    /// Max Position \[calibrated counts\].
    pub max_position: u16,
    /// Max PWM (0..=1023).
    pub max_pwm: u16,
    /// The errors that release its torque (Torque Policy).
    pub torque_policy: u8,
}

/// The factory range of Min / Max Position: the potentiometer's usable span \[counts\].
pub const FACTORY_RANGE: (u16, u16) = (reg::MIN_POSITION.default, reg::MAX_POSITION.default);

impl ServoEnvelope {
    /// The envelope of `joint` driven through `servo` by `motor`: its limits widened by
    /// `margin` [rad or m at the joint], its effort limit, and `factory_policy` (the servo's
    /// Torque Policy as found) with `POSITION_LIMIT` added when `release_at_limit`. An error
    /// names what does not fit the servo.
    pub fn new(
        joint: &Joint,
        servo: &JointServo,
        motor: &Motor,
        margin: f64,
        factory_policy: u8,
        release_at_limit: bool,
    ) -> Result<ServoEnvelope, String> {
        let (lo, hi) = FACTORY_RANGE;
        let counts = |q: f64| servo.servo_angle(q) / RAD_PER_COUNT + f64::from(CENTRE_COUNTS);
        let (min_position, max_position) = if joint.limits.lower.is_finite()
            && joint.limits.upper.is_finite()
        {
            let (a, b) = (counts(joint.limits.lower), counts(joint.limits.upper));
            let (a, b) = (a.min(b), a.max(b));
            if a < f64::from(lo) || b > f64::from(hi) {
                return Err(format!(
                    "limits {:.3}..={:.3} reach {a:.0}..={b:.0} counts, beyond the servo's position range {lo}..={hi}",
                    joint.limits.lower, joint.limits.upper
                ));
            }
            let widen = (counts(margin) - counts(0.0)).abs();
            let clamp = |c: f64| c.round().clamp(f64::from(lo), f64::from(hi)) as u16;
            (clamp(a - widen), clamp(b + widen))
        } else {
            (lo, hi)
        };
        let max_pwm = max_pwm(joint, servo, motor);
        let torque_policy = if release_at_limit {
            factory_policy | StatusError::POSITION_LIMIT.bits()
        } else {
            factory_policy & !StatusError::POSITION_LIMIT.bits()
        };
        Ok(ServoEnvelope {
            min_position,
            max_position,
            max_pwm,
            torque_policy,
        })
    }
}

/// The Max PWM of a servo driving `joint` through `servo`: the duty at which `motor` gives the
/// joint's effort limit at rest, rounded up (1023 without an effort limit).
pub fn max_pwm(joint: &Joint, servo: &JointServo, motor: &Motor) -> u16 {
    match joint.limits.effort {
        Some(effort) => {
            let duty = (servo.servo_torque(effort).abs() / motor.stall_torque).min(1.0);
            (duty * f64::from(MAX_PWM)).ceil().max(1.0) as u16
        }
        None => MAX_PWM,
    }
}

/// Configurations [`gravity_free`] checks, spread over the joints' ranges (a Halton sequence).
const SAMPLES: usize = 64;

/// Per joint, whether gravity does no work on it anywhere in its range (a revolute joint whose
/// axis stays along gravity, a prismatic one moving across it): freed, it does not fall. Checked
/// on the model's gravity torques at configurations spread over the joints' limits (+-pi, or
/// +-1 m, where a joint has none).
pub fn gravity_free(model: &Model) -> tellegen_dynamics::Result<Vec<bool>> {
    let n = model.nv();
    let mut data = Data::new(model);
    let mut free = vec![true; n];
    let mut q = vec![0.0; n];
    let span = |j: &Joint| {
        if j.limits.lower.is_finite() && j.limits.upper.is_finite() {
            (j.limits.lower, j.limits.upper)
        } else if j.kind == JointKind::Revolute {
            (-std::f64::consts::PI, std::f64::consts::PI)
        } else {
            (-1.0, 1.0)
        }
    };
    for s in 1..=SAMPLES {
        for (k, (qk, j)) in q.iter_mut().zip(&model.joints).enumerate() {
            let (lo, hi) = span(j);
            *qk = lo + (hi - lo) * radical_inverse(s, PRIMES[k % PRIMES.len()]);
        }
        let g = gravity_torque(model, &mut data, &q)?;
        let scale = 1.0 + g.amax();
        for (f, gk) in free.iter_mut().zip(g.iter()) {
            *f &= gk.abs() <= 1e-9 * scale;
        }
    }
    Ok(free)
}

const PRIMES: [usize; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The van der Corput radical inverse of `i` in `base`: the `i`-th point of a Halton sequence's
/// coordinate, in 0..1.
fn radical_inverse(mut i: usize, base: usize) -> f64 {
    let (mut x, mut f) = (0.0, 1.0 / base as f64);
    while i > 0 {
        x += (i % base) as f64 * f;
        i /= base;
        f /= base as f64;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_arm() -> Model {
        tellegen_dynamics::load::builtin("paper-arm", tellegen_dynamics::Validation::default())
            .unwrap()
    }

    fn model(file: &str) -> Model {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models")
            .join(file);
        let v = tellegen_dynamics::Validation::default();
        tellegen_dynamics::load_model(&path, v).unwrap()
    }

    #[test]
    fn a_joint_is_free_of_gravity_where_its_axis_stays_along_it() {
        // the paper arm turns in the horizontal plane: freed, no joint falls
        assert_eq!(gravity_free(&paper_arm()).unwrap(), [true; 3]);
        // the PUMA's waist turns about the vertical; its shoulder and elbow lift the arm
        let puma = gravity_free(&model("puma560.toml")).unwrap();
        assert_eq!(puma[..3], [true, false, false], "{puma:?}");
        // a SCARA's vertical prismatic joint carries the load
        let scara = model("scara.toml");
        let free = gravity_free(&scara).unwrap();
        for (j, f) in scara.joints.iter().zip(&free) {
            assert_eq!(*f, j.kind == JointKind::Revolute, "{}: {free:?}", j.name);
        }
    }

    #[test]
    fn a_joints_limits_its_effort_and_its_policy_become_its_servos_registers() {
        let model = paper_arm();
        let j = &model.joints[0];
        let e = ServoEnvelope::new(j, &JointServo::direct(1), &Motor::DRS_0101, 0.2, 0x35, true)
            .unwrap();
        // its limits (+-pi/2) widened by 0.2 rad, at 0.325 deg per count around 512
        let counts = |q: f64| (q / RAD_PER_COUNT + 512.0).round() as u16;
        assert_eq!(
            (e.min_position, e.max_position),
            (counts(j.limits.lower - 0.2), counts(j.limits.upper + 0.2))
        );
        assert_eq!(e.torque_policy, 0x37);
        // the paper arm's effort is the DRS-0101's stall torque: full duty
        assert_eq!(e.max_pwm, 1023);
        let half = Joint {
            limits: tellegen_dynamics::Limits {
                effort: Some(0.59),
                ..j.limits
            },
            ..j.clone()
        };
        let e = ServoEnvelope::new(
            &half,
            &JointServo::direct(1),
            &Motor::DRS_0101,
            0.2,
            0x37,
            false,
        )
        .unwrap();
        assert_eq!((e.max_pwm, e.torque_policy), (512, 0x35));
        // a gear of 2 takes +-pi/2 beyond the pot's range: refused, naming the counts
        let geared = JointServo {
            gear: 2.0,
            ..JointServo::direct(1)
        };
        let err = ServoEnvelope::new(j, &geared, &Motor::DRS_0101, 0.2, 0x35, true).unwrap_err();
        assert!(
            err.contains("beyond the servo's position range 21..=1002"),
            "{err}"
        );
    }
}
