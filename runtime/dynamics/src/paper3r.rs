//! Section 3.2.1 of the paper: the closed form of the 3-DoF planar arm, as printed and as derived.
//!
//! Notation of the paper: `d_i` is the distance from the mass centre of link i to either joint of
//! the link (mass centres at the link middles, so the link lengths are `2 d_i`), `M_i = sum_{j>=i}
//! m_j`, `I_i` the `I_(3,3)` element of link i's central inertia, `cq_i = cos q_i`, `sq_i = sin
//! q_i`, `c23 = cos(q_2 + q_3)`. The equations are `A q'' = B`, with the joint axes vertical (no
//! gravity torque).
//!
//! Findings (each pinned by a test in `tests/paper_closed_form.rs`; `printed` evaluates the text
//! literally, juxtaposition read as a product):
//!
//! | element | as printed | correct (derived, = the model to 1e-12) |
//! |---|---|---|
//! | a11 | `d1^2(M1+3M2) + 2d1d2(2M2+M3)cq2 + 4d1d3M3c23 + 4d1d2M3cq3 + d1d3M3 + 4d1d2M3cq3 + d1d3M3 d2^2(M2+M3) + 3d3^2M3 + 4d2d3M3cq3 + I1+I2+I3` | `d1^2(M1+3M2) + d2^2(M2+3M3) + d3^2 M3 + 4d1d2(M2+M3)cq2 + 4d1d3M3 c23 + 4d2d3M3 cq3 + I1+I2+I3` |
//! | a12 | `d2^2(M2+2M3) + 2d1d2(M2+M3)cq2 + 2d1d3M3c23 + 4d2d3M3cq3 + d3^2M3 + I2+I3` | `d2^2(M2+3M3)` instead of `d2^2(M2+2M3)`; the rest as printed |
//! | a13 | `2d1d3M3c23 + 2d2d3M3cq3 + d3^2M3 + I2` | `I3` instead of `I2` |
//! | a22 | `d2^2(M2+M3) + 4d2d3M3cq3 + 3d3^2M3 + I2` | `d2^2(M2+3M3) + 4d2d3M3cq3 + d3^2M3 + I2+I3` |
//! | a23 | `2d2d3M3cq3 + d3^2M3 + I2` | `I3` instead of `I2` |
//! | a33 | `d3^2M3 + I2` | `d3^2M3 + I3` |
//! | b_i | `T_i + h_i` (every velocity term with the wrong sign) | `T_i - h_i` |
//! | b2 | its third term reads `d1d3(q1'+q2')^2 sq3 2m3` | `d2d3`, as in b1 and b3 |
//!
//! with `h` the centrifugal/Coriolis torques of [`derived_b`]. The printed b_i otherwise have the
//! right structure (in the paper's `m_i`, not `M_i`).

/// Parameters of the planar arm in the paper's notation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParameters {
    /// `d_i`: from the mass centre of link i to either of its joints \[m\].
    pub d: [f64; 3],
    /// `m_i`: mass of link i \[kg\].
    pub m: [f64; 3],
    /// `I_(3,3)` of each link about its mass centre.
    pub izz: [f64; 3],
}

impl ArmParameters {
    /// Table 1 and section 3.1.
    pub const PAPER: ArmParameters = ArmParameters {
        d: [0.075, 0.05, 0.05],
        m: [0.18, 0.13, 0.17],
        izz: [0.0481, 0.0139, 0.0229],
    };

    fn big_m(&self) -> [f64; 3] {
        let m = self.m;
        [m[0] + m[1] + m[2], m[1] + m[2], m[2]]
    }
}

/// `[a11, a12, a13, a22, a23, a33]` evaluated exactly as printed.
pub fn printed_a(p: &ArmParameters, q: [f64; 3]) -> [f64; 6] {
    let [d1, d2, d3] = p.d;
    let [m1, m2, m3] = p.big_m();
    let [i1, i2, i3] = p.izz;
    let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
    let a11 = d1 * d1 * (m1 + 3.0 * m2)
        + 2.0 * d1 * d2 * (2.0 * m2 + m3) * c2
        + 4.0 * d1 * d3 * m3 * c23
        + 4.0 * d1 * d2 * m3 * c3
        + d1 * d3 * m3
        + 4.0 * d1 * d2 * m3 * c3
        + d1 * d3 * m3 * d2 * d2 * (m2 + m3)
        + 3.0 * d3 * d3 * m3
        + 4.0 * d2 * d3 * m3 * c3
        + i1
        + i2
        + i3;
    let a12 = d2 * d2 * (m2 + 2.0 * m3)
        + 2.0 * d1 * d2 * (m2 + m3) * c2
        + 2.0 * d1 * d3 * m3 * c23
        + 4.0 * d2 * d3 * m3 * c3
        + d3 * d3 * m3
        + i2
        + i3;
    let a13 = 2.0 * d1 * d3 * m3 * c23 + 2.0 * d2 * d3 * m3 * c3 + d3 * d3 * m3 + i2;
    let a22 = d2 * d2 * (m2 + m3) + 4.0 * d2 * d3 * m3 * c3 + 3.0 * d3 * d3 * m3 + i2;
    let a23 = 2.0 * d2 * d3 * m3 * c3 + d3 * d3 * m3 + i2;
    let a33 = d3 * d3 * m3 + i2;
    [a11, a12, a13, a22, a23, a33]
}

/// `[b1, b2, b3]` evaluated exactly as printed (in the paper's `m_i`).
pub fn printed_b(p: &ArmParameters, q: [f64; 3], qd: [f64; 3], tau: [f64; 3]) -> [f64; 3] {
    let [d1, d2, d3] = p.d;
    let [m1, m2, m3] = p.m;
    let _ = m1;
    let (s2, s3, s23) = (q[1].sin(), q[2].sin(), (q[1] + q[2]).sin());
    let (w1, w12, w123) = (qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]);
    let k = 2.0 * m2 + 4.0 * m3;
    let b1 = tau[0] + d1 * d2 * w1 * w1 * s2 * k
        - d1 * d2 * w12 * w12 * s2 * k
        - d1 * d3 * w123 * w123 * s23 * 2.0 * m3
        - d2 * d3 * w123 * w123 * s3 * 2.0 * m3
        + d2 * d3 * w12 * w12 * s3 * 2.0 * m3
        + d1 * d3 * w1 * w1 * s23 * 2.0 * m3;
    let b2 = tau[1] + d1 * d2 * w1 * w1 * s2 * k - d2 * d3 * w123 * w123 * s3 * 2.0 * m3
        + d1 * d3 * w12 * w12 * s3 * 2.0 * m3
        + d1 * d3 * w1 * w1 * s23 * 2.0 * m3;
    let b3 = tau[2] + d2 * d3 * w12 * w12 * s3 * 2.0 * m3 + d1 * d3 * w1 * w1 * s23 * 2.0 * m3;
    [b1, b2, b3]
}

/// `[a11, a12, a13, a22, a23, a33]`, derived (Lagrange on the planar chain; equal to the graph
/// model's `A` to rounding).
pub fn derived_a(p: &ArmParameters, q: [f64; 3]) -> [f64; 6] {
    let [d1, d2, d3] = p.d;
    let [m1, m2, m3] = p.big_m();
    let [i1, i2, i3] = p.izz;
    let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
    let a33 = d3 * d3 * m3 + i3;
    let a23 = a33 + 2.0 * d2 * d3 * m3 * c3;
    let a22 = d2 * d2 * (m2 + 3.0 * m3) + 4.0 * d2 * d3 * m3 * c3 + d3 * d3 * m3 + i2 + i3;
    let a13 = a23 + 2.0 * d1 * d3 * m3 * c23;
    let a12 = a22 + 2.0 * d1 * d2 * (m2 + m3) * c2 + 2.0 * d1 * d3 * m3 * c23;
    let a11 = d1 * d1 * (m1 + 3.0 * m2)
        + d2 * d2 * (m2 + 3.0 * m3)
        + d3 * d3 * m3
        + 4.0 * d1 * d2 * (m2 + m3) * c2
        + 4.0 * d1 * d3 * m3 * c23
        + 4.0 * d2 * d3 * m3 * c3
        + i1
        + i2
        + i3;
    [a11, a12, a13, a22, a23, a33]
}

/// `B = T - h(q, q')`, derived; `h` collects the centrifugal and Coriolis torques.
pub fn derived_b(p: &ArmParameters, q: [f64; 3], qd: [f64; 3], tau: [f64; 3]) -> [f64; 3] {
    let [d1, d2, d3] = p.d;
    let [_, m2, m3] = p.m;
    let (s2, s3, s23) = (q[1].sin(), q[2].sin(), (q[1] + q[2]).sin());
    let (w1, w12, w123) = (qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]);
    // coefficients of the three "arms": joint 1 -> COM 2/3 across joint 2, joint 1 -> COM 3 across
    // joints 2 and 3, joint 2 -> COM 3 across joint 3
    let k12 = d1 * d2 * (2.0 * m2 + 4.0 * m3) * s2;
    let k13 = 2.0 * m3 * d1 * d3 * s23;
    let k23 = 2.0 * m3 * d2 * d3 * s3;
    let h1 = -k12 * (w12 * w12 - w1 * w1)
        - k13 * (w123 * w123 - w1 * w1)
        - k23 * (w123 * w123 - w12 * w12);
    let h2 = k12 * w1 * w1 + k13 * w1 * w1 - k23 * (w123 * w123 - w12 * w12);
    let h3 = k13 * w1 * w1 + k23 * w12 * w12;
    [tau[0] - h1, tau[1] - h2, tau[2] - h3]
}
