//! The experiment of the paper's section 3.2.2, planned and evaluated: the 3-DoF arm of Table 1
//! moves its gripper (the axis of the fixed joint 4) from A(233, -172) mm to B(269, 155) mm in
//! 2 s. Inverse kinematics resolves the redundancy by minimum feasible time under the joint
//! limits ([`crate::ik`]); the joints follow one synchronised trapezoid ([`crate::profile`])
//! under the model's velocity and acceleration limits. The graph-dynamics inverse dynamics gives
//! the drive torques and the joint reactions along the motion; the [`Evaluation`]'s report
//! compares the peaks with the paper's (0.4367, 0.0490, 0.0846 N m at t = 0.4 s) and checks
//! whether the paper's stated data can produce them. `tellegen case-study` prints it and draws
//! the figures; `tellegen up` sets its own run beside the paper with [`torque_table`].

use std::fmt;

use tellegen_dynamics::{Data, Model, Wrench, joint_reactions, power_balance};

use crate::PlanError;
use crate::ik::{Planar3R, Resolution, resolve_point_to_point};
use crate::profile::{JointLimits, Trapezoid};

/// The paper's reported peak torques \[N m\] and their time \[s\] (section 3.2.2).
pub const PAPER_PEAKS: [f64; 3] = [0.4367, 0.0490, 0.0846];
/// When the paper says the peaks come \[s\] (section 3.2.2).
pub const PAPER_PEAK_TIME: f64 = 0.4;

/// Why the case study could not be evaluated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaseStudyError {
    /// An evaluation rate out of its range \[Hz\].
    #[error("evaluation rate {0} Hz: must be between 10 and 1e6")]
    Rate(f64),
    /// A model that is not the paper's kind of arm.
    #[error("the case study needs the paper's planar 3R arm: {0}")]
    NotPlanar3R(#[source] PlanError),
    /// The task cannot be planned (out of reach, too short for the limits).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The dynamics along the motion failed.
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
}

/// The task: the gripper from `from_mm` to `to_mm` (plane of motion, relative to joint 1's axis)
/// in `time_s`, evaluated at `rate_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseStudy {
    /// Where the gripper starts \[mm\].
    pub from_mm: [f64; 2],
    /// Where it goes \[mm\].
    pub to_mm: [f64; 2],
    /// The motion's duration \[s\].
    pub time_s: f64,
    /// How often the motion is evaluated \[Hz\].
    pub rate_hz: f64,
}

impl Default for CaseStudy {
    /// The paper's: A(233, -172) mm to B(269, 155) mm in 2 s, at 1 kHz.
    fn default() -> CaseStudy {
        CaseStudy {
            from_mm: [233.0, -172.0],
            to_mm: [269.0, 155.0],
            time_s: 2.0,
            rate_hz: 1000.0,
        }
    }
}

/// One evaluated instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time from the motion's start \[s\].
    pub t: f64,
    /// Planned joint positions \[rad\].
    pub q: Vec<f64>,
    /// Planned joint velocities \[rad/s\].
    pub qd: Vec<f64>,
    /// Planned joint accelerations \[rad/s^2\].
    pub qdd: Vec<f64>,
    /// Drive torques of the graph dynamics \[N m\].
    pub tau: Vec<f64>,
    /// Joint reactions (`tellegen_dynamics::joint_reactions`'s frames).
    pub reactions: Vec<Wrench>,
    /// The orthogonality principle's residual over the magnitude of its terms.
    pub power_residual: f64,
}

/// Inverse dynamics along a trajectory given as a function of time.
pub fn evaluate(
    model: &Model,
    duration: f64,
    rate: f64,
    setpoint: impl Fn(f64) -> [Vec<f64>; 3],
) -> tellegen_dynamics::Result<Vec<Sample>> {
    let steps = (duration * rate).round() as usize;
    let mut data = Data::new(model);
    let mut out = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 / rate;
        let [q, qd, qdd] = setpoint(t);
        let reactions = joint_reactions(model, &mut data, &q, &qd, &qdd, None)?.to_vec();
        let tau = data.tau.as_slice().to_vec();
        let pb = power_balance(model, &mut data, &q, &qd, &qdd, &tau, None)?;
        out.push(Sample {
            t,
            q,
            qd,
            qdd,
            tau,
            reactions,
            power_residual: pb.relative,
        });
    }
    Ok(out)
}

/// The table of peak drive torques beside the paper's: `peaks[i] = (|T_i|max, t)`.
pub fn torque_table(
    r: &mut impl std::fmt::Write,
    ours: &str,
    peaks: &[(f64, f64)],
) -> std::fmt::Result {
    writeln!(r, "\npeak drive torques      {ours:<25}paper (Figure 10b)")?;
    writeln!(
        r,
        "joint   |T|max [N m]  at t [s]        |T|max [N m]  at t [s]   ours/paper"
    )?;
    for (i, (peak, at)) in peaks.iter().enumerate().take(3) {
        writeln!(
            r,
            "  {}     {:10.4}  {:8.3}          {:10.4}  {:8.3}   {:8.3}",
            i + 1,
            peak,
            at,
            PAPER_PEAKS[i],
            PAPER_PEAK_TIME,
            peak / PAPER_PEAKS[i]
        )?;
    }
    Ok(())
}

/// `(max |x_i|, time)` per joint.
fn peaks(samples: &[Sample], f: impl Fn(&Sample, usize) -> f64, n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            samples
                .iter()
                .map(|s| (f(s, i).abs(), s.t))
                .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
        })
        .collect()
}

/// The paper's data read as independent per-joint trapezoids (cruise velocity `v_i`, acceleration
/// `a_i`, so `t_a,i = v_i / a_i` and `dq_i = v_i (T - t_a,i)`): the displacement this implies and
/// the closest that any start configuration at A brings the gripper to B with it.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperHypothesis {
    /// `t_a,i = v_i / a_i` per joint \[s\].
    pub accel_time: [f64; 3],
    /// The displacement per joint the profiles imply \[rad\].
    pub delta: [f64; 3],
    /// The start configuration at A that ends closest to B \[rad\].
    pub best_start: [f64; 3],
    /// How far from B that ends \[mm\].
    pub miss_mm: f64,
}

/// The paper's per-joint profiles (velocity and acceleration limits in `limits`, over
/// `duration`) tried from every start configuration of `arm` at `a` (last-link direction in
/// 0.01 deg steps): how close to `b` they can bring the gripper.
pub fn paper_hypothesis(
    arm: &Planar3R,
    limits: &[JointLimits; 3],
    a: [f64; 2],
    b: [f64; 2],
    duration: f64,
) -> PaperHypothesis {
    // the paper gives joint 2's velocity as negative
    let sign = [1.0, -1.0, 1.0];
    let accel_time = [0, 1, 2].map(|i| limits[i].velocity / limits[i].acceleration);
    let delta = [0, 1, 2].map(|i| sign[i] * limits[i].velocity * (duration - accel_time[i]));
    let (mut miss, mut best) = (f64::MAX, [0.0; 3]);
    for k in 0..36_000 {
        let phi = k as f64 * 0.01_f64.to_radians();
        let mut free = arm.clone();
        free.limits = [(-10.0, 10.0); 3];
        for qa in free.solve(a, phi) {
            let qb = [qa[0] + delta[0], qa[1] + delta[1], qa[2] + delta[2]];
            let p = arm.forward(qb);
            let d = ((p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2)).sqrt();
            if d < miss {
                (miss, best) = (d, qa);
            }
        }
    }
    PaperHypothesis {
        accel_time,
        delta,
        best_start: best,
        miss_mm: miss * 1e3,
    }
}

fn fmt3(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| format!("{x:+.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The case study planned and evaluated on a model; its `Display` is the report.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The task evaluated.
    pub task: CaseStudy,
    /// The model's name.
    pub model_name: String,
    /// The model's gravity \[m/s^2\].
    pub gravity: [f64; 3],
    /// Per joint, its axis (in its frame), for the bearing moment.
    axes: Vec<nalgebra::Vector3<f64>>,
    /// The start and goal configurations chosen.
    pub resolution: Resolution,
    /// The planned motion.
    pub plan: Trapezoid,
    /// The joints' limits the plan kept.
    pub limits: [JointLimits; 3],
    /// Where the gripper ends \[mm\].
    pub end_mm: [f64; 2],
    /// The motion, evaluated at `task.rate_hz`.
    pub samples: Vec<Sample>,
    /// The paper's data read literally.
    pub hypothesis: PaperHypothesis,
    /// Peak drive torques (and when) along the paper's per-joint profiles read literally.
    pub paper_profile_peaks: Vec<(f64, f64)>,
}

/// Plan and evaluate `task` on `model` (the paper's planar 3R arm).
pub fn run(model: &Model, task: CaseStudy) -> Result<Evaluation, CaseStudyError> {
    if !(task.rate_hz.is_finite() && task.rate_hz >= 10.0 && task.rate_hz <= 1e6) {
        return Err(CaseStudyError::Rate(task.rate_hz));
    }
    let arm = Planar3R::from_model(model).map_err(CaseStudyError::NotPlanar3R)?;
    // the planar 3R check above guarantees three joints
    let l = JointLimits::of_model(model)?;
    let limits = [l[0], l[1], l[2]];
    let (a, b) = (
        [task.from_mm[0] / 1e3, task.from_mm[1] / 1e3],
        [task.to_mm[0] / 1e3, task.to_mm[1] / 1e3],
    );
    let resolution = resolve_point_to_point(&arm, a, b, &limits)?;
    let plan = Trapezoid::plan(&resolution.start, &resolution.goal, task.time_s, &limits)?;
    let samples = evaluate(model, task.time_s, task.rate_hz, |t| {
        let s = plan.sample(t);
        [s.q, s.qd, s.qdd]
    })?;
    let q_end = plan.sample(task.time_s).q;
    let end = arm.forward([q_end[0], q_end[1], q_end[2]]);
    let hypothesis = paper_hypothesis(&arm, &limits, a, b, task.time_s);
    let paper_profile = evaluate(model, task.time_s, task.rate_hz, |t| {
        let mut out = [vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]];
        for i in 0..3 {
            let one = Trapezoid {
                start: vec![hypothesis.best_start[i]],
                delta: vec![hypothesis.delta[i]],
                duration: task.time_s,
                accel_time: hypothesis.accel_time[i],
            };
            let s = one.sample(t);
            (out[0][i], out[1][i], out[2][i]) = (s.q[0], s.qd[0], s.qdd[0]);
        }
        out
    })?;
    let g = model.gravity;
    Ok(Evaluation {
        task,
        model_name: model.name.clone(),
        gravity: [g.x, g.y, g.z],
        axes: model.joints.iter().map(|j| j.axis.into_inner()).collect(),
        resolution,
        plan,
        limits,
        end_mm: [end[0] * 1e3, end[1] * 1e3],
        paper_profile_peaks: peaks(&paper_profile, |s, i| s.tau[i], 3),
        samples,
        hypothesis,
    })
}

impl fmt::Display for Evaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (r, task, res, plan, limits, samples) = (
            f,
            &self.task,
            &self.resolution,
            &self.plan,
            &self.limits,
            &self.samples,
        );
        writeln!(
            r,
            "Case study (paper section 3.2.2): gripper A({:.0}, {:.0}) mm -> B({:.0}, {:.0}) mm in {:.3} s",
            task.from_mm[0], task.from_mm[1], task.to_mm[0], task.to_mm[1], task.time_s
        )?;
        writeln!(
            r,
            "model `{}`: {} joints, gravity [{}, {}, {}] m/s^2",
            self.model_name,
            self.axes.len(),
            self.gravity[0],
            self.gravity[1],
            self.gravity[2]
        )?;
        writeln!(
            r,
            "inverse kinematics (minimum-time redundancy resolution under the joint limits):"
        )?;
        writeln!(
            r,
            "  start q = {} rad, last link at {:+.2} deg",
            fmt3(&res.start),
            res.phi[0].to_degrees()
        )?;
        writeln!(
            r,
            "  goal  q = {} rad, last link at {:+.2} deg",
            fmt3(&res.goal),
            res.phi[1].to_degrees()
        )?;
        writeln!(
            r,
            "  minimum feasible time of this motion under the limits: {:.4} s",
            res.minimum_time
        )?;
        let (vpk, apk) = plan.peaks();
        writeln!(
            r,
            "profile: synchronised trapezoid, acceleration phase {:.4} s",
            plan.accel_time
        )?;
        writeln!(
            r,
            "  peak q'  = {} rad/s   (limits {})",
            fmt3(&vpk),
            fmt3(&limits.map(|l| l.velocity))
        )?;
        writeln!(
            r,
            "  peak q'' = {} rad/s^2 (limits {})",
            fmt3(&apk),
            fmt3(&limits.map(|l| l.acceleration))
        )?;
        writeln!(
            r,
            "  gripper at the end: ({:.3}, {:.3}) mm",
            self.end_mm[0], self.end_mm[1]
        )?;
        let tau_pk = peaks(samples, |s, i| s.tau[i], 3);
        torque_table(r, "ours", &tau_pk)?;
        let at = samples
            .iter()
            .min_by(|x, y| {
                (x.t - PAPER_PEAK_TIME)
                    .abs()
                    .total_cmp(&(y.t - PAPER_PEAK_TIME).abs())
            })
            .expect("samples");
        writeln!(r, "ours at t = {:.3} s: T = {} N m", at.t, fmt3(&at.tau))?;
        writeln!(
            r,
            "\njoint reactions: wrench from link i-1 (or the base) onto link i at the joint, joint frame;"
        )?;
        writeln!(
            r,
            "the bearing moment is the moment component normal to the joint axis"
        )?;
        writeln!(
            r,
            "joint   |F|max [N]  at t [s]   |M_bearing|max [N m]  at t [s]   F at the peak (x, y, z) [N]"
        )?;
        let force_pk = peaks(samples, |s, i| s.reactions[i].force.norm(), 3);
        let bearing = |s: &Sample, i: usize| {
            let axis = self.axes[i];
            let m = s.reactions[i].moment;
            (m - axis * axis.dot(&m)).norm()
        };
        let moment_pk = peaks(samples, bearing, 3);
        for i in 0..3 {
            let s = samples
                .iter()
                .find(|s| s.t == force_pk[i].1)
                .expect("peak sample");
            let f = s.reactions[i].force;
            writeln!(
                r,
                "  {}     {:9.4}  {:8.3}   {:19.5}  {:8.3}   ({:+.4}, {:+.4}, {:+.4})",
                i + 1,
                force_pk[i].0,
                force_pk[i].1,
                moment_pk[i].0,
                moment_pk[i].1,
                f.x,
                f.y,
                f.z
            )?;
        }
        let worst_power = samples.iter().map(|s| s.power_residual).fold(0.0, f64::max);
        writeln!(
            r,
            "orthogonality (power balance) residual along the motion: max {worst_power:.2e} (relative)"
        )?;
        // Can the paper's numbers be reproduced from its stated data?
        let h = &self.hypothesis;
        writeln!(
            r,
            "\nreproducing the paper: its limits read as per-joint trapezoids (cruise v_i, acceleration a_i)"
        )?;
        writeln!(
            r,
            "  give acceleration phases {} s and displacements dq = {} rad;",
            fmt3(&h.accel_time),
            fmt3(&h.delta)
        )?;
        writeln!(
            r,
            "  no configuration at A moves the gripper to B with that dq: the closest misses B by {:.1} mm",
            h.miss_mm
        )?;
        writeln!(
            r,
            "  (start {} rad). The joint-2 limit of 0.0698 rad/s allows |dq_2| <= {:.4} rad in {:.1} s.",
            fmt3(&h.best_start),
            h.delta[1].abs(),
            task.time_s
        )?;
        writeln!(
            r,
            "  Under those profiles joints 1 and 3 stop accelerating at {:.4} s, so q'' = 0 at t = 0.4 s, where the",
            h.accel_time[0]
        )?;
        writeln!(
            r,
            "  paper reports the accelerations and torques at their maximum: its profile is not the stated one."
        )?;
        let pp = &self.paper_profile_peaks;
        writeln!(
            r,
            "  Driving our model along those per-joint profiles anyway gives peak torques {} N m at t = {} s",
            fmt3(&pp.iter().map(|p| p.0).collect::<Vec<_>>()),
            fmt3(&pp.iter().map(|p| p.1).collect::<Vec<_>>())
        )?;
        writeln!(
            r,
            "  (paper {} N m at 0.4 s). The printed closed form (section 3.2.1) is itself inconsistent: see docs/dynamics.md.",
            fmt3(&PAPER_PEAKS)
        )?;
        Ok(())
    }
}
