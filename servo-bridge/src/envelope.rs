//! The envelope the bridge keeps whatever it is sent: every cycle the measured state is held
//! against the joints' position limits and the drives' speed, each with a stated margin. A
//! breach puts every servo in the safe state (within one cycle: the cycle after the reading that
//! shows it runs at once) and is held until the bridge is restarted, so that a joint that left
//! its range is not driven again on its way back.
//!
//! - Position: `lower - position_margin <= q <= upper + position_margin` per joint with finite
//!   limits (the model's; `bridge.position_margin`), where the joint is now and where it would
//!   come to rest if braked now. A braked DRS-0101 is a damper, `T = -b q'` with `b =
//!   gear^2 stall_torque / no_load_speed` at the joint (0.187 N m s/rad direct; the ideal bus:
//!   `bridge.brake_damping`), so a joint moving at `q'` coasts about `q' A_ii(q) / b` (the mass
//!   matrix's diagonal: the joint's inertia with the others held) before it stops: 0.6 rad for
//!   the paper arm's joint 2 at the drive's full speed. A freed joint (`safe_state = "free"`)
//!   has no such bound, and only its position is held.
//! - Speed: `|q'| <= no_load_speed / |gear| + speed_margin`: the drive cannot reach more on its
//!   own, so a reading beyond it is a runaway or a false reading (`bridge.speed_margin`). Not the
//!   planner's limits: the case study drives at them (joint 2: 0.0698 rad/s).
//!
//! Torque is not a breach: a command beyond what the drive can give at the joint's speed is
//! saturated along the motor's torque-speed line ([`Envelope::saturate`]), counted and reported,
//! and the arm goes on.

use tellegen_drive::{JointServo, Motor};
use tellegen_dynamics::{Data, Model, mass_matrix};
use tellegen_herkulex::units::MAX_PWM;

use crate::firmware::max_pwm;

/// How much further out than its closest a joint driven back inside its limits may stray
/// ([`Envelope::recovering`]): the readings' noise and the hold's sag [rad or m].
pub const RECOVERY_TOLERANCE: f64 = 0.05;

/// Per joint, the range of positions and the largest speed the bridge accepts as measured, and
/// what it needs to tell where a braked joint comes to rest.
#[derive(Debug, Clone)]
pub struct Envelope {
    /// `[lower, upper]` widened by the margin [rad or m]; infinite for an unlimited joint.
    range: Vec<(f64, f64)>,
    /// The joints' limits themselves.
    limits: Vec<(f64, f64)>,
    /// While a recovery drives joints back inside their limits ([`Envelope::recover_from`]),
    /// how much further out each may be [rad or m]: its distance outside when the recovery
    /// began, ratcheted down as it comes back ([`RECOVERY_TOLERANCE`] above its closest); 0 for
    /// the others and once inside.
    slack: Vec<f64>,
    /// [rad/s or m/s]
    speed: Vec<f64>,
    /// The safe state's damping at each joint [N m s/rad or N s/m]; `None`: the joints are
    /// freed, not braked.
    damping: Option<Vec<f64>>,
    /// How each joint is driven, for the torque it can be given.
    joints: Vec<JointServo>,
    /// The largest duty each joint's drive is given: its servo's Max PWM over 1023
    /// ([`crate::firmware::max_pwm`]).
    max_duty: Vec<f64>,
    motor: Motor,
    model: Model,
    data: Data,
}

/// How the measured state left the envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Breach {
    /// Joint `joint` at `q`, moving at `qd`, would come to rest at `rest` if braked now (`q`
    /// itself without a brake): outside `lower..=upper`.
    Position {
        /// The joint (0-based).
        joint: usize,
        /// Its position \[rad or m\].
        q: f64,
        /// Its velocity \[rad/s or m/s\].
        qd: f64,
        /// Where it would come to rest.
        rest: f64,
        /// Its lower limit less the margin.
        lower: f64,
        /// Its upper limit plus the margin.
        upper: f64,
    },
    /// Joint `joint` moving at `qd`, faster than `limit`.
    Speed {
        /// The joint (0-based).
        joint: usize,
        /// Its velocity \[rad/s or m/s\].
        qd: f64,
        /// Its drive's no-load speed plus the margin.
        limit: f64,
    },
}

impl std::fmt::Display for Breach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Breach::Position {
                joint,
                q,
                qd,
                rest,
                lower,
                upper,
            } => write!(
                f,
                "envelope: joint {joint} measured at {q:.4} moving at {qd:.3}/s would stop at \
                 {rest:.4}, outside {lower:.4}..={upper:.4} (its limits and \
                 bridge.position_margin)"
            ),
            Breach::Speed { joint, qd, limit } => write!(
                f,
                "envelope: joint {joint} measured at {qd:.3}/s, beyond {limit:.3}/s (its drive's \
                 no-load speed and bridge.speed_margin)"
            ),
        }
    }
}

impl Envelope {
    /// The envelope of `model`'s joints driven through `joints` by `motor`, braked with
    /// `damping` at each joint (`None`: freed).
    pub fn new(
        model: &Model,
        joints: &[JointServo],
        motor: Motor,
        damping: Option<Vec<f64>>,
        position_margin: f64,
        speed_margin: f64,
    ) -> Envelope {
        let range = model
            .joints
            .iter()
            .map(|j| {
                (
                    j.limits.lower - position_margin,
                    j.limits.upper + position_margin,
                )
            })
            .collect();
        let speed = joints
            .iter()
            .map(|s| motor.no_load_speed / s.gear.abs() + speed_margin)
            .collect();
        let max_duty = model
            .joints
            .iter()
            .zip(joints)
            .map(|(j, s)| f64::from(max_pwm(j, s, &motor)) / f64::from(MAX_PWM))
            .collect();
        let limits: Vec<(f64, f64)> = model
            .joints
            .iter()
            .map(|j| (j.limits.lower, j.limits.upper))
            .collect();
        Envelope {
            slack: vec![0.0; limits.len()],
            limits,
            range,
            speed,
            damping,
            max_duty,
            joints: joints.to_vec(),
            motor,
            data: Data::new(model),
            model: model.clone(),
        }
    }

    /// Saturate the joint torques `tau` to what the drives can give at the joint speeds `qd`
    /// (the torque-speed line at the servo's Max PWM, either sense); whether any was beyond it.
    /// A joint whose speed is not finite is left as it is: its reading breaches the envelope.
    pub fn saturate(&self, tau: &mut [f64], qd: &[f64]) -> bool {
        let mut saturated = false;
        for (((t, v), s), duty) in tau.iter_mut().zip(qd).zip(&self.joints).zip(&self.max_duty) {
            let omega = s.servo_speed(*v);
            if !omega.is_finite() {
                continue;
            }
            let (lo, hi) = self.motor.torque_range(omega, *duty);
            let at_servo = s.servo_torque(*t);
            if !(lo..=hi).contains(&at_servo) {
                *t = s.joint_torque(at_servo.clamp(lo, hi));
                saturated = true;
            }
        }
        saturated
    }

    /// Begin a recovery from the measured `q`: each joint outside its limits may be driven back
    /// inside, never further out (see `slack`). Which joints are outside.
    pub fn recover_from(&mut self, q: &[f64]) -> Vec<bool> {
        // the ratchet from no bound at all
        self.slack.fill(f64::INFINITY);
        self.recovering(q);
        self.slack.iter().map(|s| *s > 0.0).collect()
    }

    /// Follow a recovery at `q`: the slack ratcheted down; whether every joint is back inside
    /// its limits (the recovery is over).
    pub fn recovering(&mut self, q: &[f64]) -> bool {
        for (k, &q) in q.iter().enumerate() {
            let d = self.outside(k, q);
            self.slack[k] = match d > 0.0 {
                true => self.slack[k].min(d + RECOVERY_TOLERANCE),
                false => 0.0,
            };
        }
        self.slack.iter().all(|s| *s == 0.0)
    }

    /// End a recovery: the joints' limits and margin alone again.
    pub fn end_recovery(&mut self) {
        self.slack.fill(0.0);
    }

    /// How far `q` is outside joint `k`'s limits (0 inside, NaN for NaN).
    fn outside(&self, k: usize, q: f64) -> f64 {
        let (lower, upper) = self.limits[k];
        (lower - q).max(q - upper).max(0.0)
    }

    /// The damping of a braked servo at each joint: `gear^2 stall_torque / no_load_speed`.
    pub fn servo_damping(joints: &[JointServo], motor: Motor) -> Vec<f64> {
        joints
            .iter()
            .map(|s| s.gear * s.gear * motor.stall_torque / motor.no_load_speed)
            .collect()
    }

    /// The first joint outside the envelope at `q`, `qd` (or whose rest when braked would be);
    /// `None` inside (NaN is outside).
    pub fn check(&mut self, q: &[f64], qd: &[f64]) -> Option<Breach> {
        let inertia = match (&self.damping, q.iter().all(|v| v.is_finite())) {
            (Some(_), true) => mass_matrix(&self.model, &mut self.data, q).ok(),
            _ => None,
        };
        for (joint, (&q, &qd)) in q.iter().zip(qd).enumerate() {
            let (lower, upper) = self.range[joint];
            let (lower, upper) = (lower - self.slack[joint], upper + self.slack[joint]);
            let limit = self.speed[joint];
            if qd.is_nan() || qd.abs() > limit {
                return Some(Breach::Speed { joint, qd, limit });
            }
            let coast = match (&self.damping, inertia) {
                (Some(b), Some(m)) => qd * m[(joint, joint)] / b[joint],
                _ => 0.0,
            };
            let rest = q + coast;
            if !((lower..=upper).contains(&q) && (lower..=upper).contains(&rest)) {
                return Some(Breach::Position {
                    joint,
                    q,
                    qd,
                    rest,
                    lower,
                    upper,
                });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Model {
        tellegen_dynamics::load::builtin("paper-arm", tellegen_dynamics::Validation::default())
            .unwrap()
    }

    #[test]
    fn a_state_outside_the_limits_beyond_the_drive_or_unable_to_stop_is_a_breach() {
        let model = paper();
        let motor = Motor::DRS_0101;
        let joints: Vec<_> = (1..=3).map(JointServo::direct).collect();
        let freed = |gear: f64| {
            let joints = [JointServo {
                gear,
                ..JointServo::direct(1)
            }; 3];
            Envelope::new(&model, &joints, motor, None, 0.1, 1.0)
        };
        let mut e = freed(1.0);
        let half_pi = std::f64::consts::FRAC_PI_2;
        let near = [0.0, half_pi + 0.09, -half_pi - 0.09];
        assert_eq!(e.check(&near, &[6.0, -7.0, 0.0]), None);
        match e.check(&[0.0, half_pi + 0.11, 0.0], &[0.0; 3]) {
            Some(Breach::Position { joint: 1, .. }) => {}
            other => panic!("{other:?}"),
        }
        match e.check(&[0.0; 3], &[0.0, 0.0, -7.4]) {
            Some(Breach::Speed {
                joint: 2, limit, ..
            }) => {
                assert!((limit - (std::f64::consts::FRAC_PI_3 / 0.166 + 1.0)).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        assert!(e.check(&[f64::NAN, 0.0, 0.0], &[0.0; 3]).is_some());
        assert!(e.check(&[0.0; 3], &[f64::NAN, 0.0, 0.0]).is_some());
        // a gear of 2 halves the joint's reach of the drive's speed
        assert!(freed(2.0).check(&[0.0; 3], &[4.5, 0.0, 0.0]).is_some());
        let text = e.check(&[2.0, 0.0, 0.0], &[0.0; 3]).unwrap().to_string();
        assert!(
            text.contains("joint 0 measured at 2.0000 moving at 0.000/s would stop at 2.0000, outside -1.6708..=1.6708"),
            "{text}"
        );
        // braked: a joint inside its range that cannot stop inside it is a breach, as soon as
        // the coast A_ii q' / b reaches beyond; at rest it is not
        let b = Envelope::servo_damping(&joints, motor);
        assert!((b[0] - 1.18 / (std::f64::consts::FRAC_PI_3 / 0.166)).abs() < 1e-12);
        let mut braked = Envelope::new(&model, &joints, motor, Some(b.clone()), 0.1, 1.0);
        let q = [0.0, 1.0, 0.0];
        let m = mass_matrix(&model, &mut Data::new(&model), &q).unwrap()[(1, 1)];
        let coast = |qd: f64| qd * m / b[1];
        let fast = (half_pi + 0.1 - 1.0) / coast(1.0) * 1.01;
        let slow = fast / 1.02;
        assert_eq!(braked.check(&q, &[0.0, slow, 0.0]), None);
        match braked.check(&q, &[0.0, fast, 0.0]) {
            Some(Breach::Position { joint: 1, rest, .. }) => {
                assert!((rest - (1.0 + coast(fast))).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        // moving away from the limit is not a breach
        assert_eq!(braked.check(&q, &[0.0, -slow, 0.0]), None);
    }

    #[test]
    fn torques_beyond_the_drive_are_saturated_along_its_torque_speed_line() {
        let mut model = paper();
        // joint 2 without an effort limit: its drive's full duty
        model.joints[2].limits.effort = None;
        let motor = Motor::DRS_0101;
        let w0 = motor.no_load_speed;
        let mut joints: Vec<_> = (1..=3).map(JointServo::direct).collect();
        // joint 2 through a 2:1 reduction, servo reversed: twice the torque at half the speed
        joints[2].gear = 2.0;
        joints[2].direction = -1.0;
        let e = Envelope::new(&model, &joints, motor, None, 0.1, 1.0);
        // within reach: untouched
        let mut tau = [1.0, -1.1, 2.0];
        assert!(!e.saturate(&mut tau, &[0.0; 3]));
        assert_eq!(tau, [1.0, -1.1, 2.0]);
        // at rest the stall torque; moving at half the no-load speed, half of it ahead and
        // one and a half behind; the geared joint at twice those
        let mut tau = [5.0, -5.0, 5.0];
        assert!(e.saturate(&mut tau, &[0.0, w0 / 2.0, w0 / 4.0]));
        let want = [1.18, -1.18 * 1.5, 2.0 * 1.18 * 0.5];
        for (t, w) in tau.iter().zip(want) {
            assert!((t - w).abs() < 1e-12, "{tau:?} vs {want:?}");
        }
        // a speed that is not finite leaves the torque to the envelope's check
        let mut tau = [5.0, 0.0, 0.0];
        assert!(!e.saturate(&mut tau, &[f64::NAN, 0.0, 0.0]));
        // with its effort limit (the stall torque) the geared joint's servo is capped at half
        // duty (Max PWM 512): the limit at rest, the line through it moving
        let e = Envelope::new(&paper(), &joints, motor, None, 0.1, 1.0);
        let mut tau = [0.0, 0.0, 5.0];
        assert!(e.saturate(&mut tau, &[0.0; 3]));
        assert!(
            (tau[2] - 2.0 * 1.18 * 512.0 / 1023.0).abs() < 1e-12,
            "{tau:?}"
        );
    }
}
