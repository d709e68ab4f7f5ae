//! Synchronised trapezoidal velocity profiles.
//!
//! Every joint moves `q_i(t) = q0_i + dq_i s(t)` with the same normalised trapezoid `s(t)`: an
//! acceleration phase of length `t_a`, a cruise, and a deceleration phase of length `t_a`, over the
//! task time `T`. Joint i then peaks at `v_i = |dq_i| / (T - t_a)` and accelerates at
//! `a_i = |dq_i| / (t_a (T - t_a))`. The planner takes the shortest `t_a` that keeps every `a_i`
//! within its limit (which also gives the lowest peak velocities), checks the velocity limits, and
//! otherwise refuses with the minimum feasible time:
//! with `K = max_i |dq_i| / a_max,i` and `V = max_i |dq_i| / v_max,i`,
//! `T_min = V + K / V` if `V >= sqrt(K)` (trapezoid) else `2 sqrt(K)` (triangle).
//! The path is a straight segment in joint space between two admissible points, so the position
//! limits hold throughout when they hold at both ends.

use crate::PlanError;

/// Limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position \[rad or m\].
    pub lower: f64,
    /// Highest position \[rad or m\].
    pub upper: f64,
    /// Largest speed \[rad/s or m/s\].
    pub velocity: f64,
    /// Largest acceleration \[rad/s^2 or m/s^2\].
    pub acceleration: f64,
}

impl JointLimits {
    /// The limits of every joint of `model`; a joint without a velocity or acceleration limit
    /// cannot be planned and is refused.
    pub fn of_model(model: &tellegen_dynamics::Model) -> Result<Vec<JointLimits>, PlanError> {
        model
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let velocity = j.limits.velocity.ok_or(PlanError::MissingLimit {
                    joint: i,
                    what: "velocity",
                })?;
                let acceleration = j.limits.acceleration.ok_or(PlanError::MissingLimit {
                    joint: i,
                    what: "acceleration",
                })?;
                Ok(JointLimits {
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                    velocity,
                    acceleration,
                })
            })
            .collect()
    }
}

/// A planned synchronised trapezoid.
#[derive(Debug, Clone, PartialEq)]
pub struct Trapezoid {
    /// The start configuration.
    pub start: Vec<f64>,
    /// Each joint's displacement to the goal.
    pub delta: Vec<f64>,
    /// Task time `T` \[s\].
    pub duration: f64,
    /// Length of the acceleration (and deceleration) phase `t_a` \[s\].
    pub accel_time: f64,
}

/// `(q, q', q'')` at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Setpoint {
    /// Positions.
    pub q: Vec<f64>,
    /// Velocities.
    pub qd: Vec<f64>,
    /// Accelerations.
    pub qdd: Vec<f64>,
}

/// The constraint that sets a trapezoid's minimum time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// The cruise reaches joint `velocity`'s velocity limit; joint `acceleration`'s acceleration
    /// limit shapes the ramps.
    Velocity {
        /// The joint (0-based) at its velocity limit.
        velocity: usize,
        /// The joint (0-based) at its acceleration limit.
        acceleration: usize,
    },
    /// A triangular profile: joint `joint`'s acceleration limit alone.
    Acceleration {
        /// The joint (0-based).
        joint: usize,
    },
}

impl std::fmt::Display for Binding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Binding::Velocity {
                velocity,
                acceleration,
            } => write!(
                f,
                "velocity limit of joint {velocity}, acceleration limit of joint {acceleration}"
            ),
            Binding::Acceleration { joint } => write!(f, "acceleration limit of joint {joint}"),
        }
    }
}

/// Minimum feasible time of a synchronised trapezoid for the displacement `delta`, and the
/// binding constraint (cheap: the inverse kinematics' search calls it for every candidate pair).
pub fn minimum_time(delta: &[f64], limits: &[JointLimits]) -> (f64, Binding) {
    let (mut k, mut v) = (0.0f64, 0.0f64);
    let (mut ka, mut kv) = (0, 0);
    for (i, (d, l)) in delta.iter().zip(limits).enumerate() {
        let (ki, vi) = (d.abs() / l.acceleration, d.abs() / l.velocity);
        if ki > k {
            (k, ka) = (ki, i);
        }
        if vi > v {
            (v, kv) = (vi, i);
        }
    }
    if v >= k.sqrt() && v > 0.0 {
        (
            v + k / v,
            Binding::Velocity {
                velocity: kv,
                acceleration: ka,
            },
        )
    } else {
        (2.0 * k.sqrt(), Binding::Acceleration { joint: ka })
    }
}

impl Trapezoid {
    /// Plan from `start` to `goal` in `duration` seconds.
    pub fn plan(
        start: &[f64],
        goal: &[f64],
        duration: f64,
        limits: &[JointLimits],
    ) -> Result<Trapezoid, PlanError> {
        let n = start.len();
        if goal.len() != n || limits.len() != n {
            return Err(PlanError::Invalid(format!(
                "start has {n} joints, goal {}, limits {}",
                goal.len(),
                limits.len()
            )));
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(PlanError::Invalid(format!(
                "task time {duration} s must be positive and finite"
            )));
        }
        for (i, l) in limits.iter().enumerate() {
            if !(l.velocity.is_finite() && l.velocity > 0.0) {
                return Err(PlanError::MissingLimit {
                    joint: i,
                    what: "velocity",
                });
            }
            if !(l.acceleration.is_finite() && l.acceleration > 0.0) {
                return Err(PlanError::MissingLimit {
                    joint: i,
                    what: "acceleration",
                });
            }
            for value in [start[i], goal[i]] {
                if !(value.is_finite() && value >= l.lower && value <= l.upper) {
                    return Err(PlanError::PositionLimit {
                        joint: i,
                        value,
                        lower: l.lower,
                        upper: l.upper,
                    });
                }
            }
        }
        let delta: Vec<f64> = goal.iter().zip(start).map(|(g, s)| g - s).collect();
        let (minimum, binding) = minimum_time(&delta, limits);
        // a relative slack absorbs rounding when the task time equals the minimum
        if duration < minimum * (1.0 - 1e-12) {
            return Err(PlanError::TooShort {
                requested: duration,
                minimum,
                binding,
            });
        }
        let k = delta
            .iter()
            .zip(limits)
            .map(|(d, l)| d.abs() / l.acceleration)
            .fold(0.0, f64::max);
        let disc = (duration * duration - 4.0 * k).max(0.0);
        let accel_time = if k == 0.0 {
            duration / 2.0
        } else {
            0.5 * (duration - disc.sqrt())
        };
        Ok(Trapezoid {
            start: start.to_vec(),
            delta,
            duration,
            accel_time,
        })
    }

    /// Normalised profile `(s, s', s'')` at time `t`: at rest at 0 before the start, at rest at 1
    /// from the end `T` on.
    pub fn normalised(&self, t: f64) -> (f64, f64, f64) {
        let (tt, ta) = (self.duration, self.accel_time);
        let v = 1.0 / (tt - ta);
        let a = v / ta;
        // at rest before the start and from the end on (the acceleration is a step there)
        if t <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if t >= tt {
            return (1.0, 0.0, 0.0);
        }
        if t < ta {
            (0.5 * a * t * t, a * t, a)
        } else if t <= tt - ta {
            (0.5 * a * ta * ta + v * (t - ta), v, 0.0)
        } else {
            let r = tt - t;
            (1.0 - 0.5 * a * r * r, a * r, -a)
        }
    }

    /// Setpoint at time `t`.
    pub fn sample(&self, t: f64) -> Setpoint {
        let (s, sd, sdd) = self.normalised(t);
        Setpoint {
            q: self
                .start
                .iter()
                .zip(&self.delta)
                .map(|(q0, d)| q0 + d * s)
                .collect(),
            qd: self.delta.iter().map(|d| d * sd).collect(),
            qdd: self.delta.iter().map(|d| d * sdd).collect(),
        }
    }

    /// Peak velocity and acceleration of each joint.
    pub fn peaks(&self) -> (Vec<f64>, Vec<f64>) {
        let v = 1.0 / (self.duration - self.accel_time);
        let a = v / self.accel_time;
        (
            self.delta.iter().map(|d| d * v).collect(),
            self.delta.iter().map(|d| d * a).collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lim(v: f64, a: f64) -> JointLimits {
        JointLimits {
            lower: -10.0,
            upper: 10.0,
            velocity: v,
            acceleration: a,
        }
    }

    #[test]
    fn too_short_tasks_are_refused_with_the_minimum_time() {
        let limits = [lim(1.0, 2.0), lim(1.0, 2.0)];
        let err = Trapezoid::plan(&[0.0, 0.0], &[3.0, 1.0], 2.0, &limits).unwrap_err();
        // V = 3, K = 1.5, V >= sqrt(K): T_min = 3 + 0.5
        match err {
            PlanError::TooShort { minimum, .. } => assert!((minimum - 3.5).abs() < 1e-12),
            e => panic!("{e}"),
        }
        let t = Trapezoid::plan(&[0.0, 0.0], &[3.0, 1.0], 3.5, &limits).unwrap();
        let (v, a) = t.peaks();
        assert!(
            (v[0] - 1.0).abs() < 1e-9 && (a[0] - 2.0).abs() < 1e-9,
            "{v:?} {a:?}"
        );
        let e = Trapezoid::plan(&[0.0], &[11.0], 100.0, &[lim(1.0, 1.0)]).unwrap_err();
        assert!(matches!(e, PlanError::PositionLimit { joint: 0, .. }));
    }

    proptest! {
        #[test]
        fn plans_respect_limits_and_reach_the_goal(
            d in proptest::collection::vec(-3.0f64..3.0, 1..7),
            slack in 1.0f64..3.0,
        ) {
            let limits: Vec<JointLimits> = d.iter().enumerate().map(|(i, _)| lim(0.5 + i as f64 * 0.3, 1.0 + i as f64)).collect();
            let start = vec![0.0; d.len()];
            let (tmin, _) = minimum_time(&d, &limits);
            let t = Trapezoid::plan(&start, &d, tmin.max(1e-3) * slack, &limits).unwrap();
            let (v, a) = t.peaks();
            for i in 0..d.len() {
                prop_assert!(v[i].abs() <= limits[i].velocity * (1.0 + 1e-9));
                prop_assert!(a[i].abs() <= limits[i].acceleration * (1.0 + 1e-9));
            }
            // at the end and after it the goal is held at rest: no acceleration either (a
            // held deceleration would leave a computed-torque loop off the goal by a / Kp)
            for tt in [t.duration, t.duration + 1.0] {
                let end = t.sample(tt);
                for i in 0..d.len() {
                    prop_assert!((end.q[i] - d[i]).abs() < 1e-9);
                    prop_assert!(end.qd[i].abs() < 1e-9);
                    prop_assert_eq!(end.qdd[i], 0.0);
                }
            }
            let before = t.sample(-0.1);
            prop_assert!(before.qd.iter().chain(&before.qdd).all(|x| *x == 0.0));
            // the velocity is the derivative of the position (mid-cruise and mid-acceleration)
            for tt in [0.5 * t.accel_time, 0.5 * t.duration] {
                let h = 1e-6;
                let (p, m) = (t.sample(tt + h), t.sample(tt - h));
                for i in 0..d.len() {
                    prop_assert!(((p.q[i] - m.q[i]) / (2.0 * h) - t.sample(tt).qd[i]).abs() < 1e-5);
                }
            }
        }
    }
}
