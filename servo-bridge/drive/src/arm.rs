//! The simulated arm: the dynamics core's forward dynamics integrated by classical Runge-Kutta.

use tellegen_dynamics::{Data, JointValue, Model, forward_dynamics};

use crate::{Error, Result};

/// `q` is a pose of an arm of `n` joints: as many values, each finite.
fn check_pose(q: &[f64], n: usize) -> Result<()> {
    if q.len() != n {
        return Err(Error::Pose(format!(
            "{} joint values, the model has {n} joints",
            q.len()
        )));
    }
    if let Some(x) = q.iter().find(|x| !x.is_finite()) {
        return Err(Error::Pose(format!("{x} is not finite")));
    }
    Ok(())
}

/// `duration` cut into the fewest equal steps no longer than `max_step`: `(count, length)`.
fn substeps(duration: f64, max_step: f64) -> (usize, f64) {
    let steps = (duration / max_step).ceil().max(1.0) as usize;
    (steps, duration / steps as f64)
}

/// The arm's state `(q, q')` at simulated time `t`, advanced under drive torques held constant over
/// each step (zero-order hold, as a servo applies its last command).
#[derive(Debug, Clone)]
pub struct ArmSim {
    model: Model,
    data: Data,
    /// Joint coordinates [rad or m].
    q: Vec<f64>,
    /// Joint velocities [rad/s or m/s].
    qd: Vec<f64>,
    /// Simulated time [s].
    t: f64,
    /// RK4 stage buffers: the four accelerations, then positions and velocities of stages 2..4.
    scratch: [Vec<f64>; 10],
    /// The drive torques of the step [`ArmSim::advance`] is taking.
    tau: Vec<f64>,
}

impl ArmSim {
    /// At rest at `q0`.
    pub fn new(model: Model, q0: &[f64]) -> Result<Self> {
        let n = model.nv();
        check_pose(q0, n)?;
        let data = Data::new(&model);
        Ok(ArmSim {
            model,
            data,
            q: q0.to_vec(),
            qd: vec![0.0; n],
            t: 0.0,
            scratch: std::array::from_fn(|_| vec![0.0; n]),
            tau: vec![0.0; n],
        })
    }

    /// The arm's model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Put the arm at rest at `q`, as a hand placing its joints does (time goes on).
    pub fn place(&mut self, q: &[f64]) -> Result<()> {
        check_pose(q, self.q.len())?;
        self.q.copy_from_slice(q);
        self.qd.fill(0.0);
        Ok(())
    }

    /// Joint coordinates \[rad or m\].
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities \[rad/s or m/s\].
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Simulated time \[s\].
    pub fn t(&self) -> f64 {
        self.t
    }

    /// `out = FD(q, qd, tau)`.
    fn qdd(
        model: &Model,
        data: &mut Data,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        out.copy_from_slice(forward_dynamics(model, data, q, qd, tau, None)?.as_slice());
        Ok(())
    }

    /// One RK4 step of `dt` seconds under `tau` (no allocation).
    pub fn step(&mut self, tau: &[f64], dt: f64) -> Result<()> {
        let [a1, a2, a3, a4, q2, v2, q3, v3, q4, v4] = &mut self.scratch;
        let (q0, v0) = (&mut self.q, &mut self.qd);
        let axpy = |out: &mut [f64], x: &[f64], a: f64, y: &[f64]| {
            for ((o, x), y) in out.iter_mut().zip(x).zip(y) {
                *o = x + a * y;
            }
        };
        let (model, data) = (&self.model, &mut self.data);
        Self::qdd(model, data, q0, v0, tau, a1)?;
        axpy(q2, q0, dt / 2.0, v0);
        axpy(v2, v0, dt / 2.0, a1);
        Self::qdd(model, data, q2, v2, tau, a2)?;
        axpy(q3, q0, dt / 2.0, v2);
        axpy(v3, v0, dt / 2.0, a2);
        Self::qdd(model, data, q3, v3, tau, a3)?;
        axpy(q4, q0, dt, v3);
        axpy(v4, v0, dt, a3);
        Self::qdd(model, data, q4, v4, tau, a4)?;
        for i in 0..q0.len() {
            q0[i] += dt / 6.0 * (v0[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v0[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        self.t += dt;
        Ok(())
    }

    /// Advance by `duration` in steps no longer than `max_step`, re-evaluating the drive torques
    /// before each step: `tau(q, q', out)` writes them into `out` (a torque law such as the brake
    /// acts on the current velocity). No allocation.
    pub fn advance(
        &mut self,
        duration: f64,
        max_step: f64,
        mut tau: impl FnMut(&[f64], &[f64], &mut [f64]),
    ) -> Result<()> {
        if duration <= 0.0 {
            return Ok(());
        }
        let (steps, dt) = substeps(duration, max_step);
        // (taken out of `self` for the step; an empty Vec in its place does not allocate)
        let mut t = std::mem::take(&mut self.tau);
        let mut r = Ok(());
        for _ in 0..steps {
            tau(&self.q, &self.qd, &mut t);
            r = self.step(&t, dt);
            if r.is_err() {
                break;
            }
        }
        self.tau = t;
        r
    }
}

/// Brakes on every joint of an [`ArmSim`], each a damper `T = -b q'`, integrated so that no
/// damping makes the step unstable.
///
/// Held constant over an explicit step, a damper with `b dt / A_ii > 2` oscillates and diverges
/// (a UR5's last joint, `A_55` = 0.0171 kg m^2, behind a 100 N m s brake at 1 kHz: `b dt / A_55`
/// = 5.8, a factor of about 5 per step, then NaN). Here the damping is taken at the end of the step
/// (linearly implicit Euler): `(A + b dt 1) q''= -b q' - h`, which is the forward dynamics of the
/// same arm with `b dt` more rotor inertia on every joint. With `dt` the longest step, a shorter
/// step stays stable too (the velocity shrinks by a factor in `[0, 1)` per step).
#[derive(Debug, Clone)]
pub struct Brake {
    /// The arm with `b max_step` added to every joint's armature.
    model: Model,
    data: Data,
    damping: f64,
    max_step: f64,
    tau: Vec<f64>,
    qdd: Vec<f64>,
}

impl Brake {
    /// Brakes of damping `b` [N m s/rad] on `model`'s joints, stepped at most `max_step` apart.
    pub fn new(model: &Model, damping: f64, max_step: f64) -> Result<Brake> {
        let armature: Vec<f64> = model
            .joints
            .iter()
            .map(|j| j.drive.armature + damping * max_step)
            .collect();
        let braked = model
            .clone()
            .with_joint_values("brake", JointValue::Armature, &armature)?;
        let n = model.nv();
        Ok(Brake {
            data: Data::new(&braked),
            model: braked,
            damping,
            max_step,
            tau: vec![0.0; n],
            qdd: vec![0.0; n],
        })
    }

    /// Advance `arm` by `duration` with every joint braked (no allocation).
    pub fn advance(&mut self, arm: &mut ArmSim, duration: f64) -> Result<()> {
        if duration <= 0.0 {
            return Ok(());
        }
        let (steps, dt) = substeps(duration, self.max_step);
        for _ in 0..steps {
            for (t, v) in self.tau.iter_mut().zip(&arm.qd) {
                *t = -self.damping * v;
            }
            ArmSim::qdd(
                &self.model,
                &mut self.data,
                &arm.q,
                &arm.qd,
                &self.tau,
                &mut self.qdd,
            )?;
            // semi-implicit: the new velocity moves the joints
            for ((q, v), a) in arm.q.iter_mut().zip(arm.qd.iter_mut()).zip(&self.qdd) {
                *v += dt * a;
                *q += dt * *v;
            }
            arm.t += dt;
        }
        Ok(())
    }
}
