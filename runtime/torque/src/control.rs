//! The control law, free of IO.

use crate::{ControlLaw, Error, Result};
use tellegen_dynamics::{Data, Model, joint_reactions};

/// Diagonal PD gains of the computed-torque law [1/s^2, 1/s].
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Proportional gain per joint \[1/s^2\].
    pub kp: Vec<f64>,
    /// Derivative gain per joint \[1/s\].
    pub kd: Vec<f64>,
}

impl Gains {
    /// Critically damped gains for a closed-loop natural frequency `omega` [rad/s] on every joint.
    pub fn critically_damped(n: usize, omega: f64) -> Self {
        Gains {
            kp: vec![omega * omega; n],
            kd: vec![2.0 * omega; n],
        }
    }
}

/// Model, workspace and gains: one command per call, no allocation after construction.
#[derive(Debug)]
pub struct Controller {
    model: Model,
    data: Data,
    gains: Gains,
    law: ControlLaw,
    accel: Vec<f64>,
    tau: Vec<f64>,
    reactions: Vec<[f64; 6]>,
}

impl Controller {
    /// A controller of `model` with `gains` (one of each per joint, finite and non-negative)
    /// and `law`; its workspace is allocated here, once.
    pub fn new(model: Model, gains: Gains, law: ControlLaw) -> Result<Self> {
        let n = model.nv();
        if gains.kp.len() != n || gains.kd.len() != n {
            return Err(Error::GainCount {
                kp: gains.kp.len(),
                kd: gains.kd.len(),
                joints: n,
            });
        }
        if let Some(g) = gains
            .kp
            .iter()
            .chain(&gains.kd)
            .find(|g| !(g.is_finite() && **g >= 0.0))
        {
            return Err(Error::Gain(*g));
        }
        let data = Data::new(&model);
        Ok(Controller {
            model,
            data,
            gains,
            law,
            accel: vec![0.0; n],
            tau: vec![0.0; n],
            reactions: vec![[0.0; 6]; n],
        })
    }

    /// The model it commands.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The control law it computes.
    pub fn law(&self) -> ControlLaw {
        self.law
    }

    /// Torques for the measured `(q, qd)` and the desired `(q_d, qd_d, qdd_d)`; the joint reactions
    /// of the resulting motion are available from [`Controller::reactions`] afterwards.
    pub fn command(
        &mut self,
        q: &[f64],
        qd: &[f64],
        q_d: &[f64],
        qd_d: &[f64],
        qdd_d: &[f64],
    ) -> Result<&[f64]> {
        let (pq, pqd) = match self.law {
            ControlLaw::Feedforward => {
                self.accel.copy_from_slice(qdd_d);
                (q_d, qd_d)
            }
            ControlLaw::ComputedTorque => {
                for i in 0..self.model.nv() {
                    self.accel[i] = qdd_d[i]
                        + self.gains.kp[i] * (q_d[i] - q[i])
                        + self.gains.kd[i] * (qd_d[i] - qd[i]);
                }
                (q, qd)
            }
        };
        let r = joint_reactions(&self.model, &mut self.data, pq, pqd, &self.accel, None)?;
        for (dst, w) in self.reactions.iter_mut().zip(r) {
            *dst = w.to_array();
        }
        self.tau.copy_from_slice(self.data.tau.as_slice());
        Ok(&self.tau)
    }

    /// Joint reactions of the last command.
    pub fn reactions(&self) -> &[[f64; 6]] {
        &self.reactions
    }
}
