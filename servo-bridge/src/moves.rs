//! Slow moves of an arm on its servos' own position controllers, for the bring-up verbs that
//! move it (`tellegen servos check-model`, `calibrate`, `identify`): a cycle at a time on the
//! port's clock ([`Port::idle_until`]: a real port sleeps, a lockstep simulation advances), the
//! servos keeping the envelope [`Servos::start`] set, any fault ending the move.

use tellegen_dynamics::Model;
use tellegen_port::{BusError, Port};

use crate::actuators::{Actuation, Actuators, Reading, Servos};
use crate::{Error, Result};

/// `pose` holds one value per joint of `model`, each within the joint's limits: a pose a
/// bring-up verb may move the arm to.
pub fn check_pose(model: &Model, pose: &[f64]) -> Result<()> {
    let n = model.nv();
    if pose.len() != n {
        return Err(Error::PoseLength {
            pose: pose.to_vec(),
            joints: n,
        });
    }
    for (i, (x, j)) in pose.iter().zip(&model.joints).enumerate() {
        if !(j.limits.lower..=j.limits.upper).contains(x) {
            return Err(Error::PoseOutside {
                pose: pose.to_vec(),
                joint: i,
                value: *x,
                lower: j.limits.lower,
                upper: j.limits.upper,
            });
        }
    }
    Ok(())
}

/// Servos (started, in any state) driven a cycle at a time.
#[derive(Debug)]
pub struct Mover<'s, P: Port> {
    servos: &'s mut Servos<P>,
    reading: Reading,
    /// The port-clock time of the next cycle [s].
    t: f64,
    dt: f64,
    /// Names the verb in a fault's error.
    what: &'static str,
}

impl<'s, P: Port> Mover<'s, P> {
    /// At `rate_hz`, from now; reads the arm once, in the safe state (where it is).
    pub fn new(servos: &'s mut Servos<P>, rate_hz: f64, what: &'static str) -> Result<Self> {
        let t = servos.client().port().now();
        let n = servos.servos();
        let mut m = Mover {
            servos,
            reading: Reading::with_capacity(n, n),
            t,
            dt: 1.0 / rate_hz,
            what,
        };
        m.step(Actuation::Safe)?;
        Ok(m)
    }

    /// The last cycle's reading.
    pub fn reading(&self) -> &Reading {
        &self.reading
    }

    /// The servos it moves.
    pub fn servos(&mut self) -> &mut Servos<P> {
        self.servos
    }

    /// One cycle of `actuation`, at its time.
    pub fn step(&mut self, actuation: Actuation) -> Result<()> {
        let port = self.servos.client_mut().port_mut();
        port.idle_until(self.t).map_err(BusError::Io)?;
        self.servos.cycle(actuation, self.dt, &mut self.reading)?;
        self.t += self.dt;
        if let Some(fault) = self.reading.fault {
            return Err(Error::Stopped {
                what: self.what,
                fault,
            });
        }
        Ok(())
    }

    /// From `a` to `b` along a smooth step (`3 s^2 - 2 s^3`, peak speed 1.5 times the mean), no
    /// joint faster than `speed` or its velocity limit in `model`.
    pub fn travel(&mut self, a: &[f64], b: &[f64], model: &Model, speed: f64) -> Result<()> {
        let duration = a
            .iter()
            .zip(b)
            .zip(&model.joints)
            .map(|((a, b), j)| {
                let v = j.limits.velocity.map_or(speed, |v| speed.min(v));
                1.5 * (b - a).abs() / v
            })
            .fold(0.0, f64::max);
        let steps = (duration / self.dt).ceil() as u64;
        let (mut q, mut qd) = (a.to_vec(), vec![0.0; a.len()]);
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let (along, rate) = (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / duration);
            for i in 0..q.len() {
                q[i] = a[i] + (b[i] - a[i]) * along;
                qd[i] = (b[i] - a[i]) * rate;
            }
            self.step(Actuation::Position { q: &q, qd: &qd })?;
        }
        Ok(())
    }

    /// Hold `goal` for `seconds`.
    pub fn hold(&mut self, goal: &[f64], seconds: f64) -> Result<()> {
        let zeros = vec![0.0; goal.len()];
        for _ in 0..(seconds / self.dt).ceil() as u64 {
            self.step(Actuation::Position {
                q: goal,
                qd: &zeros,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_the_model_cannot_take_is_an_error_naming_the_joint_and_its_limits() {
        let model = tellegen_dynamics::load::builtin("paper-arm", Default::default()).unwrap();
        match check_pose(&model, &[0.0, 0.0]) {
            Err(Error::PoseLength { pose, joints: 3 }) if pose == [0.0, 0.0] => {}
            other => panic!("{other:?}"),
        }
        let e = check_pose(&model, &[0.0, 2.0, 0.0]).unwrap_err();
        match &e {
            Error::PoseOutside {
                joint: 1, value, ..
            } if *value == 2.0 => {}
            other => panic!("{other:?}"),
        }
        assert!(
            e.to_string()
                .starts_with("pose [0.0, 2.0, 0.0]: joint 1 at 2 is outside its limits -"),
            "{e}"
        );
        check_pose(&model, &[0.0, 0.5, 0.0]).unwrap();
    }
}
