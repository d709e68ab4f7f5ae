//! `tellegen servos check-model`: before an arm is driven in torque mode, whether its model's
//! gravity torques are the torques its servos take to hold it. The servos' own position
//! controllers move the arm slowly to each of a few poses and hold it there; at rest the PWM a
//! servo applies is the duty that holds its joint against gravity (no speed, so no back-EMF:
//! `tau = tau_stall u V / V_nominal`, [`Motor`]), which is compared with the model's `g(q)` at
//! the measured pose. A model whose masses, centres of mass or joint senses are wrong drives the
//! arm wrong under computed torque; here it is caught while the arm is held by its servos.
//!
//! The comparison is as good as the motor model: the stall torque is the commonly quoted figure,
//! not a calibration (`tellegen_drive::motor`), and friction in the gears lets a servo hold with
//! somewhat less or more than gravity takes. The tolerance says how much.

use tellegen_drive::{JointServo, Motor};
use tellegen_dynamics::{Data, Model, gravity_torque};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::duty_from_pwm;
use tellegen_port::Port;

use crate::actuators::{Actuation, Servos};
use crate::moves::{Mover, check_pose};
use crate::{Error, Result};

/// How the check moves and judges.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckConfig {
    /// The poses to hold, one value per joint each [rad or m].
    pub poses: Vec<Vec<f64>>,
    /// The fastest a joint is moved between poses [rad/s or m/s] (less where the model's
    /// velocity limit is lower).
    pub speed: f64,
    /// How long a pose is held before the servos' PWM is read \[s\].
    pub settle_s: f64,
    /// Cycles the PWM and position are averaged over, one read of each servo per cycle.
    pub samples: u32,
    /// Cycle rate of the moves and holds \[Hz\].
    pub rate_hz: f64,
    /// A joint passes when its held torque is within `floor + share |g|` of the model's
    /// gravity torque `g` [N m or N; share: 0..1].
    pub floor: f64,
    /// (see `floor`).
    pub share: f64,
}

impl CheckConfig {
    /// The default check of `model`: its zero pose (an arm with horizontal links, the most
    /// loaded) and two poses with every joint at 30 % of its range from zero, each way.
    pub fn of(model: &Model) -> CheckConfig {
        // a share `f` of the range towards the upper limit (towards the lower for f < 0)
        let at = |f: f64| -> Vec<f64> {
            let pi = std::f64::consts::PI;
            model
                .joints
                .iter()
                .map(|j| match f >= 0.0 {
                    true => f * j.limits.upper.min(pi),
                    false => -f * j.limits.lower.max(-pi),
                })
                .collect()
        };
        CheckConfig {
            poses: vec![at(0.0), at(0.3), at(-0.3)],
            speed: 0.3,
            settle_s: 1.0,
            samples: 20,
            rate_hz: 100.0,
            floor: 0.05,
            share: 0.15,
        }
    }
}

/// One pose as held.
/// One pose held, joint by joint against the model.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldPose {
    /// The pose asked for and the one measured, the mean over the samples [rad or m].
    pub goal: Vec<f64>,
    /// (see `goal`).
    pub q: Vec<f64>,
    /// Per joint: the mean PWM its servo applied [-1023..=1023], the torque that is at the
    /// joint, and the model's gravity torque at `q` [N m or N].
    pub pwm: Vec<f64>,
    /// (see `pwm`).
    pub held: Vec<f64>,
    /// (see `pwm`).
    pub model: Vec<f64>,
    /// Per joint, whether `held` is within the tolerance of `model`.
    pub pass: Vec<bool>,
}

impl std::fmt::Display for HeldPose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pose {:.3?} (measured {:.3?}):", self.goal, self.q)?;
        for i in 0..self.q.len() {
            write!(
                f,
                " joint {i} holds {:+.3} (PWM {:+.0}), the model says {:+.3}{};",
                self.held[i],
                self.pwm[i],
                self.model[i],
                if self.pass[i] { "" } else { " MISMATCH" }
            )?;
        }
        Ok(())
    }
}

/// The check's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelCheck {
    /// Every pose held.
    pub poses: Vec<HeldPose>,
}

impl ModelCheck {
    /// Every joint at every pose passed.
    pub fn passed(&self) -> bool {
        self.poses.iter().all(|p| p.pass.iter().all(|x| *x))
    }
}

/// Check `model` against the arm behind `servos` (started, in the safe state): from where the
/// arm is, move to each pose of `config` and back, in position mode, holding each. Ends in the
/// safe state; a fault on the way ends the check with an error.
pub fn check_model<P: Port>(
    servos: &mut Servos<P>,
    model: &Model,
    joints: &[JointServo],
    motor: &Motor,
    config: &CheckConfig,
) -> Result<ModelCheck> {
    let n = model.nv();
    for p in &config.poses {
        check_pose(model, p)?;
    }
    // a model whose gravity does no work on the joints at these poses has nothing to show
    let mut data = Data::new(model);
    let mut loaded = 0.0f64;
    for p in &config.poses {
        let g = gravity_torque(model, &mut data, p)?;
        loaded = g.iter().fold(loaded, |m, x| m.max(x.abs()));
    }
    if loaded <= config.floor {
        return Err(Error::UnloadedPoses {
            loaded,
            floor: config.floor,
        });
    }
    let mut m = Mover::new(servos, config.rate_hz, "check-model")?;
    let start = m.reading().q.clone();
    let mut poses = Vec::with_capacity(config.poses.len());
    let mut from = start.clone();
    for goal in &config.poses {
        m.travel(&from, goal, model, config.speed)?;
        m.hold(goal, config.settle_s)?;
        let (q, pwm, volts) = sample(&mut m, goal, joints, config.samples)?;
        let g = gravity_torque(model, &mut data, &q)?;
        let held: Vec<f64> = (0..n)
            .map(|i| {
                let u = duty_from_pwm(pwm[i].round() as i16);
                joints[i].joint_torque(motor.torque_at(u, 0.0, volts[i]))
            })
            .collect();
        let pass = (0..n)
            .map(|i| (held[i] - g[i]).abs() <= config.floor + config.share * g[i].abs())
            .collect();
        poses.push(HeldPose {
            goal: goal.clone(),
            q,
            pwm,
            held,
            model: g.iter().copied().collect(),
            pass,
        });
        from.clone_from(goal);
    }
    m.travel(&from, &start, model, config.speed)?;
    m.step(Actuation::Safe)?;
    Ok(ModelCheck { poses })
}

/// Hold `goal` for `samples` more cycles, averaging each joint's position and its servo's PWM
/// and supply (one read of each per servo and cycle).
fn sample<P: Port>(
    m: &mut Mover<P>,
    goal: &[f64],
    joints: &[JointServo],
    samples: u32,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let n = goal.len();
    let (mut q, mut pwm, mut volts) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let zeros = vec![0.0; n];
    for _ in 0..samples {
        m.step(Actuation::Position {
            q: goal,
            qd: &zeros,
        })?;
        for (i, j) in joints.iter().enumerate() {
            q[i] += m.reading().q[i];
            let c = m.servos().client_mut();
            let (raw, _) = c.read(j.id, Memory::Ram, &reg::PWM)?;
            let (v, _) = c.read(j.id, Memory::Ram, &reg::VOLTAGE)?;
            pwm[i] += f64::from(raw as i16);
            volts[i] += tellegen_herkulex::units::volts_from_raw(v as u8);
        }
    }
    for v in [&mut q, &mut pwm, &mut volts] {
        v.iter_mut().for_each(|x| *x /= f64::from(samples));
    }
    Ok((q, pwm, volts))
}
