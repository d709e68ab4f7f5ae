//! The simulated arm: the dynamics core's forward dynamics integrated by classical Runge-Kutta.

use tellegen_dynamics::{Data, Model, forward_dynamics};

use crate::{Error, Result};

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
}

impl ArmSim {
    /// At rest at `q0`.
    pub fn new(model: Model, q0: &[f64]) -> Result<Self> {
        let n = model.nv();
        if q0.len() != n {
            return Err(Error::Config(format!(
                "initial pose has {} joint values, the model {n} joints",
                q0.len()
            )));
        }
        if let Some(x) = q0.iter().find(|x| !x.is_finite()) {
            return Err(Error::Config(format!(
                "initial pose value {x} is not finite"
            )));
        }
        let data = Data::new(&model);
        Ok(ArmSim {
            model,
            data,
            q: q0.to_vec(),
            qd: vec![0.0; n],
            t: 0.0,
        })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    pub fn t(&self) -> f64 {
        self.t
    }

    fn qdd(&mut self, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<Vec<f64>> {
        Ok(
            forward_dynamics(&self.model, &mut self.data, q, qd, tau, None)?
                .as_slice()
                .to_vec(),
        )
    }

    /// One RK4 step of `dt` seconds under `tau`.
    pub fn step(&mut self, tau: &[f64], dt: f64) -> Result<()> {
        let n = self.q.len();
        let axpy = |x: &[f64], a: f64, y: &[f64]| -> Vec<f64> {
            x.iter().zip(y).map(|(x, y)| x + a * y).collect()
        };
        let (q0, v0) = (self.q.clone(), self.qd.clone());
        let a1 = self.qdd(&q0, &v0, tau)?;
        let (q2, v2) = (axpy(&q0, dt / 2.0, &v0), axpy(&v0, dt / 2.0, &a1));
        let a2 = self.qdd(&q2, &v2, tau)?;
        let (q3, v3) = (axpy(&q0, dt / 2.0, &v2), axpy(&v0, dt / 2.0, &a2));
        let a3 = self.qdd(&q3, &v3, tau)?;
        let (q4, v4) = (axpy(&q0, dt, &v3), axpy(&v0, dt, &a3));
        let a4 = self.qdd(&q4, &v4, tau)?;
        for i in 0..n {
            self.q[i] = q0[i] + dt / 6.0 * (v0[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            self.qd[i] = v0[i] + dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        self.t += dt;
        Ok(())
    }

    /// Advance by `duration` in steps no longer than `max_step`, re-evaluating `tau(q, q')` before
    /// each step (a torque law such as the brake acts on the current velocity).
    pub fn advance(
        &mut self,
        duration: f64,
        max_step: f64,
        mut tau: impl FnMut(&[f64], &[f64]) -> Vec<f64>,
    ) -> Result<()> {
        if duration <= 0.0 {
            return Ok(());
        }
        let steps = (duration / max_step).ceil().max(1.0) as usize;
        let dt = duration / steps as f64;
        for _ in 0..steps {
            let t = tau(&self.q, &self.qd);
            self.step(&t, dt)?;
        }
        Ok(())
    }
}
