//! `tellegen case-study`: the experiment of the paper's section 3.2.2
//! ([`tellegen_planner::case_study`] plans and evaluates it); this prints the report and writes
//! Figures 9 and 10 (PNG and SVG), the reactions' figure and the whole trajectory as CSV.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use nalgebra::Vector3;
use tellegen_planner::case_study::{self, CaseStudy, Sample};

use tellegen_dashboards::figure::{Panel, figure};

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

pub fn run(args: Args) -> Result<()> {
    let mut model = args.model.load_or_paper_arm()?;
    if let Some(g) = args.gravity {
        model = model.with_gravity(Vector3::from(g));
    }
    let task = CaseStudy {
        from_mm: args.from,
        to_mm: args.to,
        time_s: args.time,
        rate_hz: args.rate,
    };
    let evaluation = case_study::run(&model, task).context("the case study")?;
    let report = evaluation.to_string();
    print!("{report}");
    if !args.no_files {
        write_outputs(&args.out, &evaluation.samples, &report)?;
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
