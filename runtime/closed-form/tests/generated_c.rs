//! The generated C, compiled with the system C compiler (`cc -std=c99 -Wall -Wextra -Werror`)
//! and run on random states: torques, `A`, `B` and the reactions agree with the numeric core to
//! 1e-12, for the paper arm, the PUMA 560, the SCARA with a prismatic joint and the Franka Panda
//! with its two fingers (a tree).

mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use common::{model, rel_err, source};
use tellegen_closed_form::codegen::Language;
use tellegen_dynamics::sample::random_state;
use tellegen_dynamics::{Data, bias, inverse_dynamics, joint_reactions, mass_matrix};

/// A `main` that reads `q qd qdd tau` per line and prints the four functions' outputs.
fn harness(prefix: &str, n: usize) -> String {
    format!(
        r#"
#include <stdio.h>
int main(void) {{
    double q[{n}], qd[{n}], qdd[{n}], tau[{n}], out[{out}];
    for (;;) {{
        for (int k = 0; k < {n}; k++) if (scanf("%lf", &q[k]) != 1) return 0;
        for (int k = 0; k < {n}; k++) if (scanf("%lf", &qd[k]) != 1) return 1;
        for (int k = 0; k < {n}; k++) if (scanf("%lf", &qdd[k]) != 1) return 1;
        for (int k = 0; k < {n}; k++) if (scanf("%lf", &tau[k]) != 1) return 1;
        {prefix}inverse_dynamics(q, qd, qdd, out);
        for (int k = 0; k < {n}; k++) printf("%.17g ", out[k]);
        {prefix}mass_matrix(q, out);
        for (int k = 0; k < {n} * {n}; k++) printf("%.17g ", out[k]);
        {prefix}rhs(q, qd, tau, out);
        for (int k = 0; k < {n}; k++) printf("%.17g ", out[k]);
        {prefix}reactions(q, qd, qdd, out);
        for (int k = 0; k < 6 * {n}; k++) printf("%.17g ", out[k]);
        printf("\n");
    }}
}}
"#,
        // room for A (n x n) and the reactions (6 n)
        out = n * n.max(6)
    )
}

fn check(file: &str) {
    let model = model(file);
    let n = model.nv();
    let prefix = "m_";
    let dir = std::env::temp_dir().join(format!(
        "tellegen-closed-form-c-{}-{}",
        std::process::id(),
        file.replace('.', "_")
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let c = dir.join("model.c");
    let mut code = source(file, false, Language::C, prefix);
    code.push_str(&harness(prefix, n));
    std::fs::write(&c, code).unwrap();
    let exe = dir.join("model");
    let out = Command::new("cc")
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&exe)
        .arg(&c)
        .arg("-lm")
        .output()
        .expect("the system C compiler `cc` (CI installs gcc)");
    assert!(
        out.status.success(),
        "cc failed on {}:\n{}",
        c.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let mut data = Data::new(&model);
    let states: Vec<_> = (0..30).map(|s| random_state(n, 300 + s)).collect();
    let mut input = String::new();
    for (q, qd, qdd) in &states {
        let tau: Vec<f64> = qdd.iter().map(|x| 0.3 * x).collect();
        for x in q.iter().chain(qd).chain(qdd).chain(&tau) {
            input.push_str(&format!("{x:?} "));
        }
        input.push('\n');
    }
    let mut child = Command::new(&exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let result = child.wait_with_output().unwrap();
    assert!(result.status.success());
    let lines: Vec<&str> = std::str::from_utf8(&result.stdout)
        .unwrap()
        .lines()
        .collect();
    assert_eq!(lines.len(), states.len(), "one output line per state");
    for ((q, qd, qdd), line) in states.iter().zip(lines) {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let (tau_c, rest) = v.split_at(n);
        let (a_c, rest) = rest.split_at(n * n);
        let (b_c, r_c) = rest.split_at(n);
        let tau = inverse_dynamics(&model, &mut data, q, qd, qdd, None)
            .unwrap()
            .clone();
        assert!(rel_err(tau_c, tau.as_slice()) < 1e-12, "{file}: torques");
        let a = mass_matrix(&model, &mut data, q).unwrap().transpose();
        assert!(rel_err(a_c, a.as_slice()) < 1e-12, "{file}: A");
        let drive: Vec<f64> = qdd.iter().map(|x| 0.3 * x).collect();
        let h = bias(&model, &mut data, q, qd).unwrap().clone();
        let b: Vec<f64> = drive.iter().zip(&h).map(|(t, h)| t - h).collect();
        assert!(rel_err(b_c, &b) < 1e-12, "{file}: B");
        let r: Vec<f64> = joint_reactions(&model, &mut data, q, qd, qdd, None)
            .unwrap()
            .iter()
            .flat_map(|w| w.to_array())
            .collect();
        assert!(rel_err(r_c, &r) < 1e-12, "{file}: reactions");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn paper_arm_in_c() {
    check("paper-arm.toml");
}

#[test]
fn puma560_in_c() {
    check("puma560.toml");
}

#[test]
fn scara_in_c() {
    check("scara.toml");
}

#[test]
fn panda_with_its_fingers_in_c() {
    check("panda.urdf");
}
