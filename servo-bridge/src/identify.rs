//! `tellegen servos identify`: each joint's drive as it is, fitted from a recorded excitation.
//! One joint at a time is driven by PWM along two sines about a pose gravity loads (a PD law on
//! the model keeps it there), the others held by their servos' own position controllers. Each
//! cycle records the PWM sent, held until the next cycle's (a zero-order hold), and every
//! joint's position. Every signal is low-passed alike (a Hann window); velocities and
//! accelerations are central differences of the filtered positions. Joint i then obeys
//!
//! `I q'' + c sgn(q') + b_i(q, q', q'') = tau_s y - K q'`, `y = G u V / V_nominal`,
//!
//! (`b_i`: the model's inverse dynamics at joint i without its own inertia: gravity, and what
//! the other joints' motion and the velocities take there; `G`: the joint's direction times its gear; `K = tau_s G^2 / omega_0`: the back-EMF, with any
//! viscous friction folded in), linear in `(I, K, c, 1) / tau_s`, solved by least squares.
//! Without current sensing the stall torque `tau_s` and the inertia `I` are confounded (a drive
//! twice as strong moving a link twice as heavy reads the same): the model's gravity torque
//! in `b_i`, known from the links' masses (weighed, and checked by `servos check-model`), fixes the
//! scale. So the pose must load the joint; an inertia that differs from the model's is then
//! found, not assumed.

use nalgebra::{DMatrix, DVector};
use tellegen_drive::JointServo;
use tellegen_dynamics::{Data, Model, gravity_torque, inverse_dynamics, mass_matrix};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::{duty_from_pwm, rad_from_counts};
use tellegen_port::Port;

use crate::actuators::{Actuation, Servos};
use crate::moves::{Mover, check_pose};
use crate::{Error, Result};

/// How the joints are excited.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyConfig {
    /// The pose the excitation is about, one value per joint [rad or m]: one gravity loads.
    pub pose: Vec<f64>,
    /// The joints to identify (indices).
    pub joints: Vec<usize>,
    /// Amplitude of the slow sine [rad or m]; a sine `FAST` (1.7) times as fast with a third of it is
    /// added. Less where the joint's velocity limit asks for it.
    pub amplitude: f64,
    /// Period of the slow sine \[s\].
    pub period_s: f64,
    /// How long each joint is excited \[s\] (the first period is not fitted: the servo's start).
    pub duration_s: f64,
    /// Cycle rate \[Hz\]: the samples' rate.
    pub rate_hz: f64,
}

impl IdentifyConfig {
    /// Every joint of `model` about `pose`: 0.2 rad, 2 s, for 8 s, at 100 Hz.
    pub fn about(model: &Model, pose: Vec<f64>) -> IdentifyConfig {
        IdentifyConfig {
            pose,
            joints: (0..model.nv()).collect(),
            amplitude: 0.2,
            period_s: 2.0,
            duration_s: 8.0,
            rate_hz: 100.0,
        }
    }
}

/// One joint's drive as fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveFit {
    /// The joint (0-based).
    pub joint: usize,
    /// At the servo's output, at the nominal supply [N m], and its speed at full duty and no
    /// load [rad/s] (viscous friction, if any, counted in).
    pub stall_torque: f64,
    /// (see `stall_torque`).
    pub no_load_speed: f64,
    /// Coulomb friction at the joint [N m or N].
    pub friction: f64,
    /// The joint's inertia with the others where they were held [kg m^2 or kg], and the
    /// model's there.
    pub inertia: f64,
    /// (see `inertia`).
    pub model_inertia: f64,
    /// The fit's residual, RMS, as joint torque [N m or N], over this many samples.
    pub residual: f64,
    /// (see `residual`).
    pub samples: usize,
}

impl std::fmt::Display for DriveFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "joint {}: stall torque {:.3} N m, no-load speed {:.2} rad/s, friction {:.3}, \
             inertia {:.4} (the model says {:.4}, {:+.0} %), residual {:.3} RMS over {} samples",
            self.joint,
            self.stall_torque,
            self.no_load_speed,
            self.friction,
            self.inertia,
            self.model_inertia,
            (self.inertia / self.model_inertia - 1.0) * 100.0,
            self.residual,
            self.samples
        )
    }
}

/// Half-width of the low-pass window \[s\]. Noise in a regressor (here the accelerations
/// differentiated from quantised positions) shrinks its coefficient in a least-squares fit;
/// a window this long keeps that under a few per cent at any sample rate (at 0.05 s the inertia
/// came out 30 % low).
pub const WINDOW_S: f64 = 0.2;

/// Below this speed [rad/s or m/s] `sgn(q')` ramps linearly (no sign flips on the readings'
/// noise at rest).
const FRICTION_RAMP: f64 = 0.05;

/// Identify the drives of `config.joints` on the arm behind `servos` (started, in the safe
/// state), its joints mapped by `joints`: from where the arm is to the pose, each joint
/// excited in turn, then back. Ends in the safe state.
pub fn identify<P: Port>(
    servos: &mut Servos<P>,
    model: &Model,
    joints: &[JointServo],
    config: &IdentifyConfig,
) -> Result<Vec<DriveFit>> {
    let n = model.nv();
    check_pose(model, &config.pose)?;
    if let Some(i) = config.joints.iter().find(|i| **i >= n) {
        return Err(Error::NoSuchJoint {
            joint: *i,
            joints: n,
        });
    }
    let mut data = Data::new(model);
    let g = gravity_torque(model, &mut data, &config.pose)?;
    // every joint to identify loaded at the pose, before anything moves
    if let Some(&i) = config.joints.iter().find(|i| g[**i].abs() < 0.05) {
        return Err(Error::UnloadedJoint {
            joint: i,
            gravity: g[i],
        });
    }
    let m = mass_matrix(model, &mut data, &config.pose)?.clone();
    let speed = 0.3;
    let mut mover = Mover::new(servos, config.rate_hz, "identify")?;
    let start = mover.reading().q.clone();
    mover.travel(&start, &config.pose, model, speed)?;
    let mut fits = Vec::with_capacity(config.joints.len());
    for &i in &config.joints {
        let joint = &model.joints[i];
        // the excitation's peak speed within the joint's limit
        let (a, w) = (config.amplitude, std::f64::consts::TAU / config.period_s);
        let peak = a * w * (1.0 + FAST / 3.0);
        let a = match joint.limits.velocity {
            Some(v) if peak > 0.8 * v => a * 0.8 * v / peak,
            _ => a,
        };
        mover.hold(&config.pose, 1.0)?;
        let excitation = (a, w);
        let m_ii = m[(i, i)];
        let record = excite(
            &mut mover,
            (model, m_ii),
            &mut data,
            &config.pose,
            i,
            joints,
            excitation,
            config,
        )?;
        mover.hold(&config.pose, 0.5)?;
        fits.push(fit(model, &mut data, i, &joints[i], &record, m_ii)?);
    }
    let here = mover.reading().q.clone();
    mover.travel(&here, &start, model, speed)?;
    mover.step(Actuation::Safe)?;
    Ok(fits)
}

/// A joint's excitation as recorded, on the port's clock [s]: every joint's positions when
/// they were read (a cycle whose reply was lost has none), and each PWM jog's duty, as joint
/// torque per unit stall torque (`y`), held from when it was sent to the next.
struct Record {
    positions: Vec<Taken>,
    duties: Vec<(f64, f64)>,
}

/// Every joint's position, read at `t`.
struct Taken {
    t: f64,
    q: Vec<f64>,
}

/// The record on an even grid: positions and the duty held at `t`.
struct Sample {
    q: Vec<f64>,
    y: f64,
}

/// How much faster the second sine of the excitation is than the first.
const FAST: f64 = 1.7;

/// Closed-loop natural frequency of the law that drives the excited joint [rad/s].
const EXCITE_OMEGA: f64 = 8.0;

/// Drive joint `i` by PWM along `pose[i] + a (sin wt + sin(FAST wt) / 3)` for the config's
/// duration, the others held at `pose` by their servos, recording the PWM sent and every
/// joint's position each cycle. The PWM comes from a PD law on the model (gravity, the joint's
/// inertia `m_ii` at the pose), so that a wrong model only tracks worse; each cycle's PWM is
/// held until the next (a zero-order hold), which is what the fit needs.
#[allow(clippy::too_many_arguments)]
fn excite<P: Port>(
    mover: &mut Mover<P>,
    (model, m_ii): (&Model, f64),
    data: &mut Data,
    pose: &[f64],
    i: usize,
    all: &[JointServo],
    (a, w): (f64, f64),
    config: &IdentifyConfig,
) -> Result<Record> {
    let servo = &all[i];
    let (volts, _) = mover
        .servos()
        .client_mut()
        .read(servo.id, Memory::Ram, &reg::VOLTAGE)?;
    let volts = tellegen_herkulex::units::volts_from_raw(volts as u8);
    let nominal = mover.servos().settings().motor.nominal_voltage;
    let (kp, kd) = (EXCITE_OMEGA * EXCITE_OMEGA, 2.0 * EXCITE_OMEGA);
    let dt = 1.0 / config.rate_hz;
    let steps = (config.duration_s / dt).ceil() as usize;
    let mut tau = vec![0.0; pose.len()];
    let zeros = vec![0.0; pose.len()];
    let mut record = Record {
        positions: Vec::with_capacity(steps),
        duties: Vec::with_capacity(steps),
    };
    // joint i by PWM, every other held by its servo (whatever the set's modes), until the end
    let modes = mover.servos().settings().modes.clone();
    for k in 0..modes.len() {
        let mode = match k == i {
            true => crate::Mode::Torque,
            false => crate::Mode::Position,
        };
        mover.servos().set_mode(k, mode);
    }
    let restore = |mover: &mut Mover<P>| {
        for (k, m) in modes.iter().enumerate() {
            mover.servos().set_mode(k, *m);
        }
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        let (s1, c1) = (w * t).sin_cos();
        let (s2, c2) = (FAST * w * t).sin_cos();
        let q_d = pose[i] + a * (s1 + s2 / 3.0);
        let qd_d = a * w * (c1 + FAST / 3.0 * c2);
        let qdd_d = -a * w * w * (s1 + FAST * FAST / 3.0 * s2);
        let (q, qd) = (mover.reading().q.clone(), mover.reading().qd[i]);
        // the held joints are expected to take their gravity torques (the tracker's prediction)
        tau.copy_from_slice(gravity_torque(model, data, &q)?.as_slice());
        tau[i] += m_ii * (qdd_d + kp * (q_d - q[i]) + kd * (qd_d - qd));
        let act = Actuation::Torque {
            tau: &tau,
            q: pose,
            qd: &zeros,
        };
        if let Err(e) = mover.step(act) {
            restore(mover);
            return Err(e);
        }
        // the PWM just sent, held until the next cycle's, and every joint's position as it
        // starts (the held joints give way: a servo's position controller is a spring, and
        // their motion couples into joint i's)
        let pwm = mover.servos().jogged_pwm(i);
        let jogged_at = mover.servos().client().port().now();
        let mut pose_now = vec![0.0; pose.len()];
        let mut lost = false;
        for (k, s) in all.iter().enumerate() {
            let c = mover.servos().client_mut();
            match c.without_retries(|c| c.read(s.id, Memory::Ram, &reg::CALIBRATED_POSITION)) {
                Ok((counts, _)) => pose_now[k] = s.joint_angle(rad_from_counts(counts & 0x03FF)),
                Err(_) => lost = true,
            }
        }
        // a lost reply loses the sample, not the duty: the grid fills the gap
        record.duties.push((
            jogged_at,
            servo.joint_torque(duty_from_pwm(pwm) * volts / nominal),
        ));
        if lost {
            continue;
        }
        record.positions.push(Taken {
            t: mover.servos().client().port().now(),
            q: pose_now,
        });
    }
    restore(mover);
    Ok(record)
}

/// The least-squares fit of joint `i`'s drive to `record`.
fn fit(
    model: &Model,
    data: &mut Data,
    i: usize,
    servo: &JointServo,
    taken: &Record,
    model_inertia: f64,
) -> Result<DriveFit> {
    let n = model.nv();
    let too_few = |samples: usize| Error::FewSamples { joint: i, samples };
    let positions = &taken.positions;
    let [first, .., last] = positions.as_slice() else {
        return Err(too_few(positions.len()));
    };
    // the samples' spacing as it was: a cycle longer than its period stretches it, a late one
    // (a busy host) makes it uneven, so the samples go on an even grid at their mean spacing
    let dt = (last.t - first.t) / (positions.len() - 1) as f64;
    if let Some(w) = positions.windows(2).find(|w| w[1].t - w[0].t > 5.0 * dt) {
        return Err(Error::CycleStalled {
            joint: i,
            gap_ms: (w[1].t - w[0].t) * 1e3,
            mean_ms: dt * 1e3,
        });
    }
    let grid = on_a_grid(taken, dt);
    let record = grid.as_slice();
    let window = (WINDOW_S / dt).round().max(1.0) as usize;
    // one low-pass filter (a Hann window of 2 window + 1 samples) on every signal, positions and
    // duty alike, then central differences: the equation is linear in them, so filtering both
    // sides alike keeps it (a derivative filter on the positions alone would attenuate q'' and
    // q' by frequency, the duty not, and bias the fit)
    let h: Vec<f64> = {
        let raw: Vec<f64> = (-(window as i64)..=window as i64)
            .map(|k| {
                (std::f64::consts::FRAC_PI_2 * k as f64 / (window as f64 + 1.0))
                    .cos()
                    .powi(2)
            })
            .collect();
        let sum: f64 = raw.iter().sum();
        raw.into_iter().map(|x| x / sum).collect()
    };
    // each signal filtered once, where the window fits: index j is sample j + window
    let filtered = |value: &dyn Fn(usize) -> f64| -> Vec<f64> {
        (window..record.len().saturating_sub(window))
            .map(|j| {
                h.iter()
                    .enumerate()
                    .map(|(k, w)| w * value(j + k - window))
                    .sum()
            })
            .collect()
    };
    let positions: Vec<Vec<f64>> = (0..n).map(|m| filtered(&|j| record[j].q[m])).collect();
    // the duty of the cycles either side of a sample (each is held from its sample on)
    let duties = filtered(&|j| 0.5 * (record[j.max(1) - 1].y + record[j].y));
    let skip = (1.0 / dt) as usize; // the servo's start: 1 s
    let first = skip.max(window + 2);
    let rows: Vec<usize> = (first..record.len().saturating_sub(window + 1)).collect();
    if rows.len() < 50 {
        return Err(too_few(rows.len()));
    }
    let mut x = DMatrix::zeros(rows.len(), 4);
    let mut y = DVector::zeros(rows.len());
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for (r, &j) in rows.iter().enumerate() {
        for m in 0..n {
            let at = |j: usize| positions[m][j - window];
            let (before, now, after) = (at(j - 1), at(j), at(j + 1));
            q[m] = now;
            qd[m] = (after - before) / (2.0 * dt);
            qdd[m] = (after - 2.0 * now + before) / (dt * dt);
        }
        let (qd_i, qdd_i) = (qd[i], qdd[i]);
        // what the model is trusted for: gravity, and the torque the other joints' motion and
        // the velocities take at joint i (its own inertia left out: that is fitted)
        qdd[i] = 0.0;
        let known = inverse_dynamics(model, data, &q, &qd, &qdd, None)?[i];
        x[(r, 0)] = qdd_i;
        x[(r, 1)] = qd_i;
        x[(r, 2)] = (qd_i / FRICTION_RAMP).clamp(-1.0, 1.0);
        x[(r, 3)] = known;
        y[r] = duties[j - window];
    }
    let theta = x
        .clone()
        .svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|reason| Error::FitFailed { joint: i, reason })?;
    let tau_s = 1.0 / theta[3];
    if !(tau_s.is_finite() && tau_s > 0.0) {
        return Err(Error::NotADrive {
            joint: i,
            stall_torque: tau_s,
        });
    }
    let k = theta[1] * tau_s;
    let residual = (&y - &x * &theta).norm() / (rows.len() as f64).sqrt() * tau_s;
    Ok(DriveFit {
        joint: i,
        stall_torque: tau_s,
        no_load_speed: tau_s * servo.gear * servo.gear / k,
        friction: theta[2] * tau_s,
        inertia: theta[0] * tau_s,
        model_inertia,
        residual,
        samples: rows.len(),
    })
}

/// `record` at times `dt` apart from its first position: positions interpolated linearly,
/// the duty as it was held at each time.
fn on_a_grid(record: &Record, dt: f64) -> Vec<Sample> {
    let p = &record.positions;
    let (t0, t1) = (p[0].t, p[p.len() - 1].t);
    let m = ((t1 - t0) / dt + 1e-9).floor() as usize + 1;
    let (mut j, mut d) = (0, 0);
    let duties = &record.duties;
    (0..m)
        .map(|k| {
            let t = t0 + k as f64 * dt;
            while j + 2 < p.len() && p[j + 1].t <= t {
                j += 1;
            }
            while d + 1 < duties.len() && duties[d + 1].0 <= t {
                d += 1;
            }
            let (a, b) = (&p[j], &p[j + 1]);
            let f = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
            Sample {
                q: a.q.iter().zip(&b.q).map(|(x, y)| x + f * (y - x)).collect(),
                y: duties.get(d).map_or(0.0, |(_, y)| *y),
            }
        })
        .collect()
}
