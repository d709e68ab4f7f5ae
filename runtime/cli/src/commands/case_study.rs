//! `tellegen case-study`: the experiment of the paper's section 3.2.2.
//!
//! The 3-DoF arm of Table 1 moves its gripper (the axis of the fixed joint 4) from A(233, -172) mm
//! to B(269, 155) mm in 2 s. Inverse kinematics resolves the redundancy by minimum feasible time
//! under the joint limits ([`tellegen_planner::ik`]); the joints follow one synchronised trapezoid
//! ([`tellegen_planner::profile`]) under the paper's velocity and acceleration limits (in the model
//! file) and the +-pi/2 joint limits. The graph-dynamics inverse dynamics gives the drive torques
//! and the joint reactions along the motion; the output compares the peaks with the paper's
//! (0.4367, 0.0490, 0.0846 N m at t = 0.4 s), checks whether the paper's stated data can produce
//! them, and writes Figures 9 and 10 (PNG and SVG) and the whole trajectory as CSV.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use tellegen_dynamics::{Data, Model, Wrench, joint_reactions, power_balance};
use tellegen_planner::ik::{Planar3R, Resolution, resolve_point_to_point};
use tellegen_planner::profile::{JointLimits, Trapezoid};

use tellegen_dashboards::figure::{Panel, figure};

/// The paper's reported peak torques \[N m\] and their time \[s\] (section 3.2.2).
pub const PAPER_PEAKS: [f64; 3] = [0.4367, 0.0490, 0.0846];
pub const PAPER_PEAK_TIME: f64 = 0.4;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    model: super::ModelArgs,
    /// Start point of the gripper, `x,y` in mm (plane of motion, relative to joint 1's axis).
    #[arg(long, default_value = "233,-172", value_parser = super::parse_list::<2>, allow_hyphen_values = true)]
    from: [f64; 2],
    /// Goal point of the gripper, `x,y` in mm.
    #[arg(long, default_value = "269,155", value_parser = super::parse_list::<2>, allow_hyphen_values = true)]
    to: [f64; 2],
    /// Task time \[s\].
    #[arg(long, default_value_t = 2.0)]
    time: f64,
    /// Gravity `gx,gy,gz` in m/s^2 (default: the model's; the paper arm's joint axes are vertical,
    /// so gravity gives no drive torque). E.g. `0,-9.81,0` moves the arm in a vertical plane.
    #[arg(long, value_parser = super::parse_list::<3>, allow_hyphen_values = true)]
    gravity: Option<[f64; 3]>,
    /// Sampling rate of the evaluation \[Hz\].
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Output directory for the figures and the CSV.
    #[arg(long, default_value = "out/case-study")]
    out: PathBuf,
    /// Skip the figures and the CSV.
    #[arg(long)]
    no_files: bool,
}

/// One evaluated instant.
pub struct Sample {
    pub t: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
    pub reactions: Vec<Wrench>,
    pub power_residual: f64,
}

/// Inverse dynamics along a trajectory given as a function of time.
pub fn evaluate(
    model: &Model,
    duration: f64,
    rate: f64,
    setpoint: impl Fn(f64) -> [Vec<f64>; 3],
) -> Result<Vec<Sample>> {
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

/// `(max |x_i|, time)` per joint.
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
pub struct PaperHypothesis {
    pub accel_time: [f64; 3],
    pub delta: [f64; 3],
    pub best_start: [f64; 3],
    pub miss_mm: f64,
}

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

pub fn run(args: Args) -> Result<()> {
    if !(args.rate.is_finite() && args.rate >= 10.0 && args.rate <= 1e6) {
        bail!("--rate {} Hz: must be between 10 and 1e6", args.rate);
    }
    let mut model = args.model.load_or_paper_arm()?;
    if let Some(g) = args.gravity {
        model = model.with_gravity(Vector3::from(g));
    }
    let arm =
        Planar3R::from_model(&model).context("the case study needs the paper's planar 3R arm")?;
    // the planar 3R check above guarantees three joints
    let l = JointLimits::of_model(&model)?;
    let limits = [l[0], l[1], l[2]];
    let (a, b) = (
        [args.from[0] / 1e3, args.from[1] / 1e3],
        [args.to[0] / 1e3, args.to[1] / 1e3],
    );
    let res: Resolution = resolve_point_to_point(&arm, a, b, &limits)?;
    let plan = Trapezoid::plan(&res.start, &res.goal, args.time, &limits)?;
    let samples = evaluate(&model, args.time, args.rate, |t| {
        let s = plan.sample(t);
        [s.q, s.qd, s.qdd]
    })?;
    let mut report = String::new();
    let r = &mut report;
    let g = model.gravity;
    writeln!(
        r,
        "Case study (paper section 3.2.2): gripper A({:.0}, {:.0}) mm -> B({:.0}, {:.0}) mm in {:.3} s",
        args.from[0], args.from[1], args.to[0], args.to[1], args.time
    )?;
    writeln!(
        r,
        "model `{}`: {} joints, gravity [{}, {}, {}] m/s^2",
        model.name,
        model.nv(),
        g.x,
        g.y,
        g.z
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
    let q_end = plan.sample(args.time).q;
    let end = arm.forward([q_end[0], q_end[1], q_end[2]]);
    writeln!(
        r,
        "  gripper at the end: ({:.3}, {:.3}) mm",
        end[0] * 1e3,
        end[1] * 1e3
    )?;
    let tau_pk = peaks(&samples, |s, i| s.tau[i], 3);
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
    let force_pk = peaks(&samples, |s, i| s.reactions[i].force.norm(), 3);
    let bearing = |s: &Sample, i: usize| {
        let axis = model.joints[i].axis.into_inner();
        let m = s.reactions[i].moment;
        (m - axis * axis.dot(&m)).norm()
    };
    let moment_pk = peaks(&samples, bearing, 3);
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
    let h = paper_hypothesis(&arm, &limits, a, b, args.time);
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
        args.time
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
    let paper_profile = evaluate(&model, args.time, args.rate, |t| {
        let mut out = [vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]];
        for i in 0..3 {
            let one = Trapezoid {
                start: vec![h.best_start[i]],
                delta: vec![h.delta[i]],
                duration: args.time,
                accel_time: h.accel_time[i],
            };
            let s = one.sample(t);
            (out[0][i], out[1][i], out[2][i]) = (s.q[0], s.qd[0], s.qdd[0]);
        }
        out
    })?;
    let pp = peaks(&paper_profile, |s, i| s.tau[i], 3);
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
    print!("{report}");
    if !args.no_files {
        write_outputs(&args.out, &samples, &report)?;
    }
    Ok(())
}

fn write_outputs(dir: &std::path::Path, samples: &[Sample], report: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let series =
        |f: &dyn Fn(&Sample, usize) -> f64, unit: &str| -> Vec<(String, Vec<(f64, f64)>)> {
            (0..3)
                .map(|i| {
                    (
                        format!("joint {}{unit}", i + 1),
                        samples.iter().map(|s| (s.t, f(s, i))).collect(),
                    )
                })
                .collect()
        };
    figure(
        &dir.join("figure9"),
        "Figure 9: joint positions (a) and velocities (b)",
        &[
            Panel {
                title: "(a) q",
                y_label: "q [rad]",
                series: series(&|s, i| s.q[i], ""),
            },
            Panel {
                title: "(b) q'",
                y_label: "q' [rad/s]",
                series: series(&|s, i| s.qd[i], ""),
            },
        ],
    )?;
    figure(
        &dir.join("figure10"),
        "Figure 10: joint accelerations (a) and drive torques (b)",
        &[
            Panel {
                title: "(a) q''",
                y_label: "q'' [rad/s^2]",
                series: series(&|s, i| s.qdd[i], ""),
            },
            Panel {
                title: "(b) T",
                y_label: "T [N m]",
                series: series(&|s, i| s.tau[i], ""),
            },
        ],
    )?;
    figure(
        &dir.join("reactions"),
        "Joint reactions: force magnitude (a) and bearing moment magnitude (b)",
        &[
            Panel {
                title: "(a) |F|",
                y_label: "|F| [N]",
                series: series(&|s, i| s.reactions[i].force.norm(), ""),
            },
            Panel {
                title: "(b) |M| (all components)",
                y_label: "|M| [N m]",
                series: series(&|s, i| s.reactions[i].moment.norm(), ""),
            },
        ],
    )?;
    let mut csv = String::from("t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3,T1,T2,T3");
    for i in 1..=3 {
        for c in ["fx", "fy", "fz", "nx", "ny", "nz"] {
            let _ = write!(csv, ",{c}{i}");
        }
    }
    csv.push('\n');
    for s in samples {
        let mut row = vec![s.t];
        row.extend(s.q.iter().chain(&s.qd).chain(&s.qdd).chain(&s.tau));
        for w in &s.reactions {
            row.extend(w.to_array());
        }
        let _ = writeln!(
            csv,
            "{}",
            row.iter()
                .map(|x| format!("{x:.9e}"))
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    std::fs::write(dir.join("trajectory.csv"), csv)?;
    std::fs::write(dir.join("report.txt"), report)?;
    println!(
        "\nwrote {}/{{figure9,figure10,reactions}}.{{png,svg}}, trajectory.csv, report.txt",
        dir.display()
    );
    Ok(())
}
