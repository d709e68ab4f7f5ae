//! Plots of a recording, like the paper's Figures 9 and 10: joint positions, velocities and
//! accelerations (measured and planned), drive torques, tracking error and joint reactions over
//! time, one robot at a time.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::Result;
use crate::figure::{Panel, figure};
use crate::recording::Recording;

/// `(t [s], vector)` samples of one field of one message type.
fn series(rec: &Recording, robot: &str, schema: &str, field: &str) -> Vec<(f64, Vec<f64>)> {
    let t0 = rec.messages.first().map_or(0, |m| m.log_time_ns);
    rec.messages
        .iter()
        .filter(|m| m.schema == schema && m.topic.split('/').nth(1) == Some(robot))
        .filter_map(|m| {
            let json = m.json()?;
            let v: Vec<f64> = match &json[field] {
                Value::Array(a) => a.iter().filter_map(Value::as_f64).collect(),
                _ => return None,
            };
            Some(((m.log_time_ns - t0) as f64 * 1e-9, v))
        })
        .collect()
}

/// Per joint, the named series of component `i`.
fn per_joint(name: &str, s: &[(f64, Vec<f64>)]) -> Vec<(String, Vec<(f64, f64)>)> {
    let n = s.iter().map(|(_, v)| v.len()).max().unwrap_or(0);
    (0..n)
        .map(|i| {
            let pts = s
                .iter()
                .filter_map(|(t, v)| v.get(i).map(|x| (*t, *x)))
                .collect();
            (format!("{name} {}", i + 1), pts)
        })
        .collect()
}

/// A panel with one series per joint.
fn panel<'a>(title: &'a str, y_label: &'a str, name: &str, s: &[(f64, Vec<f64>)]) -> Panel<'a> {
    Panel {
        title,
        y_label,
        series: per_joint(name, s),
    }
}

/// The robots that appear in a recording.
pub fn robots(rec: &Recording) -> Vec<String> {
    let mut r: Vec<String> = rec
        .messages
        .iter()
        .filter_map(|m| m.topic.split('/').nth(1).map(str::to_owned))
        .collect();
    r.sort();
    r.dedup();
    r
}

/// Writes `<robot>-motion`, `<robot>-torques` and `<robot>-reactions` (`.png` and `.svg`) into
/// `dir`; returns the stems written. Panels without data are left out.
pub fn write(rec: &Recording, robot: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io {
        path: dir.to_owned(),
        source,
    })?;
    let state_q = series(rec, robot, "tellegen.JointState", "q");
    let state_qd = series(rec, robot, "tellegen.JointState", "qd");
    let set_q = series(rec, robot, "tellegen.Setpoint", "q");
    let set_qd = series(rec, robot, "tellegen.Setpoint", "qd");
    let set_qdd = series(rec, robot, "tellegen.Setpoint", "qdd");
    let tau = series(rec, robot, "tellegen.TorqueCommand", "tau");
    // tracking error: each measurement against the latest setpoint before it
    let mut error = Vec::new();
    let mut k = 0;
    for (t, q) in &state_q {
        while k + 1 < set_q.len() && set_q[k + 1].0 <= *t {
            k += 1;
        }
        if let Some((_, qs)) = set_q.get(k).filter(|(ts, _)| ts <= t) {
            error.push((*t, qs.iter().zip(q).map(|(a, b)| a - b).collect()));
        }
    }
    // reactions: |force| and |moment| per joint
    let t0 = rec.messages.first().map_or(0, |m| m.log_time_ns);
    let mut force = Vec::new();
    let mut moment = Vec::new();
    for m in rec.messages.iter().filter(|m| {
        m.schema == "tellegen.JointReactions" && m.topic.split('/').nth(1) == Some(robot)
    }) {
        let Some(json) = m.json() else { continue };
        let Some(w) = json["wrenches"].as_array() else {
            continue;
        };
        let norm = |r: &[Value]| {
            r.iter()
                .filter_map(Value::as_f64)
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        };
        let t = (m.log_time_ns - t0) as f64 * 1e-9;
        let rows: Vec<Vec<Value>> = w.iter().filter_map(|r| r.as_array().cloned()).collect();
        force.push((t, rows.iter().map(|r| norm(&r[..3.min(r.len())])).collect()));
        moment.push((t, rows.iter().map(|r| norm(&r[3.min(r.len())..])).collect()));
    }
    let figures: [(&str, &str, Vec<Panel>); 3] = [
        (
            "motion",
            "joint motion: measured and planned",
            vec![
                panel("q (measured)", "rad | m", "q", &state_q),
                panel("q (planned)", "rad | m", "q", &set_q),
                panel("q' (measured)", "rad/s | m/s", "q'", &state_qd),
                panel("q' (planned)", "rad/s | m/s", "q'", &set_qd),
                panel("q'' (planned)", "rad/s^2 | m/s^2", "q''", &set_qdd),
            ],
        ),
        (
            "torques",
            "drive torques and tracking error",
            vec![
                panel("T (commanded)", "N m | N", "T", &tau),
                panel("tracking error q_planned - q", "rad | m", "e", &error),
            ],
        ),
        (
            "reactions",
            "joint reactions (on link i at C_{i-1,i})",
            vec![
                panel("|F|", "N", "|F|", &force),
                panel("|N| about the joint-frame origin", "N m", "|N|", &moment),
            ],
        ),
    ];
    let mut written = Vec::new();
    for (stem, title, panels) in figures {
        let panels: Vec<Panel> = panels
            .into_iter()
            .filter(|p| p.series.iter().any(|(_, pts)| pts.len() >= 2))
            .collect();
        if panels.is_empty() {
            continue;
        }
        let path = dir.join(format!("{robot}-{stem}"));
        figure(&path, &format!("{robot}: {title}"), &panels)?;
        written.push(path);
    }
    Ok(written)
}
