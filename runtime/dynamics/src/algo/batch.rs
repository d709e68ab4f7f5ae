//! Inverse dynamics of many states: the recursion of [`super::inverse_dynamics`] run on
//! [`LANES`] states at once, each arithmetic operation one SIMD instruction over the states.
//!
//! A batch (a trajectory to check, a data set to fit) asks for `tau(q, q', q'')` at thousands of
//! states of one model. One state at a time, the recursion's 3-vectors fill a SIMD register
//! badly; across states every quantity is a row of `LANES` numbers and every operation is
//! element-wise. Each joint is the same graph edge as in `inverse.rs` (a twist and an
//! acceleration carried outwards by the circuit equations, a wrench summed back inwards by the
//! cut-set equations, the joint torque its projection), written here in *axis frames*
//! (`AxisJoint`: each joint frame turned once, at load, so that its axis is `z`), where a
//! joint's motion subspace is `e_z` and each projection is one component. The frames change the
//! rounding, not the sums: the torques agree with [`super::inverse_dynamics`] to 1e-12 of their
//! largest (tested on random models; they are not bit for bit the same).
//!
//! Frames, per joint i with parent p (the base's axis frame is the world's): `E_i` turns axis
//! frame i into p's, `r_i` is i's origin in p. `w, v`: angular velocity and velocity of the
//! origin; `dw, dv`: the spatial acceleration (Featherstone's, `dv` is not the origin's
//! acceleration but `d/dt v - w x v`); `n, f`: moment about the origin and force. All in axis
//! frame i. Gravity enters as the base's acceleration `dv_0 = -g`.
//!
//! The kernel is compiled for baseline x86-64, AVX2 and AVX-512, and the best one for the
//! running CPU is picked at the first call.

use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::model::{Model, NO_PARENT};

/// States per pass of the kernel: one AVX-512 register of `f64`, two AVX2 ones.
pub const LANES: usize = 8;

/// One number per state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct X([f64; LANES]);

impl X {
    const ZERO: X = X([0.0; LANES]);

    #[inline(always)]
    fn splat(c: f64) -> X {
        X([c; LANES])
    }
}

/// `X op X`, lane by lane.
macro_rules! lane_wise {
    ($($trait:ident $method:ident $op:tt),*) => {$(
        impl $trait for X {
            type Output = X;
            #[inline(always)]
            fn $method(self, o: X) -> X {
                let mut r = self.0;
                for (r, o) in r.iter_mut().zip(o.0) {
                    *r $op o;
                }
                X(r)
            }
        }
    )*};
}

lane_wise!(Add add +=, Sub sub -=, Mul mul *=);

/// A constant of the model times a number per state.
impl Mul<X> for f64 {
    type Output = X;
    #[inline(always)]
    fn mul(self, o: X) -> X {
        let mut r = o.0;
        for r in &mut r {
            *r *= self;
        }
        X(r)
    }
}

impl Neg for X {
    type Output = X;
    #[inline(always)]
    fn neg(self) -> X {
        let mut r = self.0;
        for r in &mut r {
            *r = -*r;
        }
        X(r)
    }
}

/// Angles beyond this take `libm::sincos` lane by lane: up to it, `n pi/2` with `|n| < 2^20` is
/// taken off in three exact parts (fdlibm's `__rem_pio2` medium case).
const REDUCED_MAX: f64 = 1.0e6;

/// `(sin x, cos x)` of every `x` into `sin`, `cos` (slices of one length): `x - n pi/2` into
/// `[-pi/4, pi/4]` (Cody and Waite's three parts of `pi/2`, fdlibm's), fdlibm's kernel
/// polynomials `__kernel_sin` / `__kernel_cos` there, and the quadrant `n mod 4` picking and
/// signing them. Up to `pi/4` it is `libm::sincos`; beyond, within an ulp or two of it (tested).
/// One loop over all the angles of a pass, without calls or early exits, so that the compiler
/// vectorises it whole (the same steps written on [`X`] it left partly scalar).
// (the constants as fdlibm prints them, to the digit: they round to its doubles)
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn sin_cos(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    let all = x.iter().zip(sin.iter_mut()).zip(cos.iter_mut());
    if x.iter().any(|v| v.abs() > REDUCED_MAX) {
        for ((x, s), c) in all {
            (*s, *c) = libm::sincos(*x);
        }
        return;
    }
    // fdlibm's constants: 2/pi; pi/2 as 33 + 33 bits and the rest
    const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
    const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
    const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
    const S: [f64; 6] = [
        -1.666_666_666_666_663_243_48e-1,
        8.333_333_333_322_489_461_24e-3,
        -1.984_126_982_985_794_931_34e-4,
        2.755_731_370_707_006_767_89e-6,
        -2.505_076_025_340_686_341_95e-8,
        1.589_690_995_211_550_102_21e-10,
    ];
    const C: [f64; 6] = [
        4.166_666_666_666_660_190_37e-2,
        -1.388_888_888_887_410_957_49e-3,
        2.480_158_728_947_672_941_78e-5,
        -2.755_731_435_139_066_330_35e-7,
        2.087_572_321_298_174_827_9e-9,
        -1.135_964_755_778_819_482_65e-11,
    ];
    // round(v) for |v| < 2^51: v + 1.5 2^52 - 1.5 2^52
    const TO_INT: f64 = 6_755_399_441_055_744.0;
    for ((&x, sin), cos) in all {
        let n = (x * INV_PIO2 + TO_INT) - TO_INT;
        let r = ((x - PIO2_1 * n) - PIO2_2 * n) - PIO2_2T * n;
        let z = r * r;
        let w = z * z;
        let sin_r = {
            let p = S[1] + z * (S[2] + z * S[3]) + z * w * (S[4] + z * S[5]);
            r + z * r * (S[0] + z * p)
        };
        let cos_r = {
            let p = z * (C[0] + z * (C[1] + z * C[2])) + w * w * (C[3] + z * (C[4] + z * C[5]));
            let hz = 0.5 * z;
            let one_hz = 1.0 - hz;
            one_hz + (((1.0 - one_hz) - hz) + z * p)
        };
        // the quadrant n mod 4 as m = n - 4 round(n / 4), in {-2, ..., 2}: (sin, cos) = (s, c)
        // at m = 0, (c, -s) at 1, (-s, -c) at +-2, (-c, s) at -1
        let m = n - 4.0 * ((0.25 * n + TO_INT) - TO_INT);
        let (a, b) = if m.abs() == 1.0 {
            (cos_r, sin_r)
        } else {
            (sin_r, cos_r)
        };
        *sin = if (0.0..=1.5).contains(&m) { a } else { -a };
        *cos = if (-1.5..=0.5).contains(&m) { b } else { -b };
    }
}

/// A 3-vector per state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct V3 {
    x: X,
    y: X,
    z: X,
}

impl V3 {
    const ZERO: V3 = V3 {
        x: X::ZERO,
        y: X::ZERO,
        z: X::ZERO,
    };

    #[inline(always)]
    fn splat(c: &Vector3<f64>) -> V3 {
        V3 {
            x: X::splat(c.x),
            y: X::splat(c.y),
            z: X::splat(c.z),
        }
    }

    #[inline(always)]
    fn add(&self, o: &V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    fn sub(&self, o: &V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    fn cross(&self, o: &V3) -> V3 {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    /// `self x (s e_z)`.
    #[inline(always)]
    fn cross_z(&self, s: X) -> V3 {
        V3 {
            x: self.y * s,
            y: -(self.x * s),
            z: X::ZERO,
        }
    }

    #[inline(always)]
    fn scale(&self, s: f64) -> V3 {
        V3 {
            x: s * self.x,
            y: s * self.y,
            z: s * self.z,
        }
    }
}

/// A constant matrix of the model times a vector per state.
#[inline(always)]
fn mul_const(m: &Matrix3<f64>, v: &V3) -> V3 {
    V3 {
        x: m.m11 * v.x + m.m12 * v.y + m.m13 * v.z,
        y: m.m21 * v.x + m.m22 * v.y + m.m23 * v.z,
        z: m.m31 * v.x + m.m32 * v.y + m.m33 * v.z,
    }
}

/// A rotation per state, by rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct M3([[X; 3]; 3]);

impl M3 {
    /// `E v`.
    #[inline(always)]
    fn mul(&self, v: &V3) -> V3 {
        let e = &self.0;
        V3 {
            x: e[0][0] * v.x + e[0][1] * v.y + e[0][2] * v.z,
            y: e[1][0] * v.x + e[1][1] * v.y + e[1][2] * v.z,
            z: e[2][0] * v.x + e[2][1] * v.y + e[2][2] * v.z,
        }
    }

    /// `E^T v`.
    #[inline(always)]
    fn tr_mul(&self, v: &V3) -> V3 {
        let e = &self.0;
        V3 {
            x: e[0][0] * v.x + e[1][0] * v.y + e[2][0] * v.z,
            y: e[0][1] * v.x + e[1][1] * v.y + e[2][1] * v.z,
            z: e[0][2] * v.x + e[1][2] * v.y + e[2][2] * v.z,
        }
    }
}

/// Joint i of [`LANES`] states: its pose in its parent and what the recursion carries, axis
/// frame i (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointLanes {
    e: M3,
    r: V3,
    w: V3,
    v: V3,
    dw: V3,
    dv: V3,
    n: V3,
    f: V3,
}

impl JointLanes {
    /// Scratch for one joint.
    pub(crate) const ZERO: JointLanes = JointLanes {
        e: M3([[X::ZERO; 3]; 3]),
        r: V3::ZERO,
        w: V3::ZERO,
        v: V3::ZERO,
        dw: V3::ZERO,
        dv: V3::ZERO,
        n: V3::ZERO,
        f: V3::ZERO,
    };
}

/// The scratch of [`inverse_dynamics_batch`], made once in [`Data`]: per joint, [`LANES`]
/// states' motions and wrenches, and their inputs and outputs as flat arrays (state k's value
/// of joint i at `i * LANES + k`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scratch {
    joints: Vec<JointLanes>,
    /// The inputs and the torques, the sines and cosines of `q`.
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    sin: Vec<f64>,
    cos: Vec<f64>,
}

impl Scratch {
    /// For `n` joints.
    pub(crate) fn new(n: usize) -> Scratch {
        Scratch {
            joints: vec![JointLanes::ZERO; n],
            q: vec![0.0; n * LANES],
            qd: vec![0.0; n * LANES],
            qdd: vec![0.0; n * LANES],
            tau: vec![0.0; n * LANES],
            sin: vec![0.0; n * LANES],
            cos: vec![0.0; n * LANES],
        }
    }
}

/// `tau(q, q', q'')` at N states: `q`, `qd`, `qdd` and `tau` hold N rows of `nv` values each
/// (row-major, state k at `k * nv ..`), no external loads.
///
/// Each state's torques are those of [`super::inverse_dynamics`] to rounding (module docs).
pub fn inverse_dynamics_batch(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &mut [f64],
) -> Result<()> {
    let n = model.nv();
    let states = q.len() / n.max(1);
    for (argument, x) in [("q", q), ("qd", qd), ("qdd", qdd), ("tau", &*tau)] {
        if x.len() != states * n {
            return Err(Error::BatchDimension {
                argument,
                states,
                nv: n,
                got: x.len(),
            });
        }
    }
    for (argument, x) in [("q", q), ("qd", qd), ("qdd", qdd)] {
        // (the scan that vectorises first, the search for the culprit only when it fails)
        if !all_finite(x) {
            super::check_finite(argument, x)?;
        }
    }
    if n == 0 {
        return Ok(());
    }
    let scratch = &mut data.batch;
    for start in (0..states).step_by(LANES) {
        let rows = (states - start).min(LANES);
        let span = start * n..(start + rows) * n;
        // state k's row into lane k of each joint (lanes past the last state at zero)
        if rows < LANES {
            for x in [&mut scratch.q, &mut scratch.qd, &mut scratch.qdd] {
                x.fill(0.0);
            }
        }
        let inputs = [
            (q, &mut scratch.q),
            (qd, &mut scratch.qd),
            (qdd, &mut scratch.qdd),
        ];
        for (from, to) in inputs {
            for (k, row) in from[span.clone()].chunks_exact(n).enumerate() {
                for (i, &x) in row.iter().enumerate() {
                    to[i * LANES + k] = x;
                }
            }
        }
        kernel(model, scratch);
        for (k, row) in tau[span].chunks_exact_mut(n).enumerate() {
            for (i, t) in row.iter_mut().enumerate() {
                *t = scratch.tau[i * LANES + k];
            }
        }
    }
    Ok(())
}

/// Whether every value of `x` is finite, by a scan that vectorises: lane-wise sums of `v * 0`,
/// NaN once a value is infinite or NaN.
fn all_finite(x: &[f64]) -> bool {
    let chunks = x.chunks_exact(LANES);
    let rest = chunks.remainder();
    let mut sum = X::ZERO;
    for c in chunks {
        for k in 0..LANES {
            sum.0[k] += c[k] * 0.0;
        }
    }
    sum.0.iter().all(|v| *v == 0.0) && rest.iter().all(|v| v.is_finite())
}

/// The scratch's `tau` from its `q`, `qd`, `qdd`.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
fn kernel(model: &Model, scratch: &mut Scratch) {
    sin_cos(&scratch.q, &mut scratch.sin, &mut scratch.cos);
    let lanes = &mut scratch.joints[..];
    let n = lanes.len();
    let of_joint = |x: &[f64], i: usize| {
        let mut v = X::ZERO;
        v.0.copy_from_slice(&x[i * LANES..(i + 1) * LANES]);
        v
    };
    let base_dv = V3::splat(&-model.gravity);
    for i in 0..n {
        let joint = &model.axis_chain[i];
        let (qi, qdi, qddi) = (
            of_joint(&scratch.q, i),
            of_joint(&scratch.qd, i),
            of_joint(&scratch.qdd, i),
        );
        // pose of axis frame i in its parent's: E = rot Rz(q) (then_rz's order), r = trans
        let rot = &joint.rot;
        let (e, r) = if joint.prismatic {
            let c = |x: f64| X::splat(x);
            (
                M3([
                    [c(rot.m11), c(rot.m12), c(rot.m13)],
                    [c(rot.m21), c(rot.m22), c(rot.m23)],
                    [c(rot.m31), c(rot.m32), c(rot.m33)],
                ]),
                V3 {
                    x: X::splat(joint.trans.x) + joint.slide.x * qi,
                    y: X::splat(joint.trans.y) + joint.slide.y * qi,
                    z: X::splat(joint.trans.z) + joint.slide.z * qi,
                },
            )
        } else {
            let (s, co) = (of_joint(&scratch.sin, i), of_joint(&scratch.cos, i));
            let row = |a: f64, b: f64, c: f64| [a * co + b * s, b * co - a * s, X::splat(c)];
            (
                M3([
                    row(rot.m11, rot.m12, rot.m13),
                    row(rot.m21, rot.m22, rot.m23),
                    row(rot.m31, rot.m32, rot.m33),
                ]),
                V3::splat(&joint.trans),
            )
        };
        // the circuit equations: the parent's motion carried to frame i
        let parent = model.cache[i].parent;
        let (mut w, mut v, mut dw, mut dv) = if parent == NO_PARENT {
            (V3::ZERO, V3::ZERO, V3::ZERO, e.tr_mul(&base_dv))
        } else {
            let p = &lanes[parent];
            (
                e.tr_mul(&p.w),
                e.tr_mul(&p.v.add(&p.w.cross(&r))),
                e.tr_mul(&p.dw),
                e.tr_mul(&p.dv.add(&p.dw.cross(&r))),
            )
        };
        // and the joint's own: S = e_z, dv += v x (S q') + S q''
        if joint.prismatic {
            v.z = v.z + qdi;
            dv = dv.add(&w.cross_z(qdi));
            dv.z = dv.z + qddi;
        } else {
            w.z = w.z + qdi;
            dw = dw.add(&w.cross_z(qdi));
            dw.z = dw.z + qddi;
            dv = dv.add(&v.cross_z(qdi));
        }
        // the terminal equations: I a + v x* I v, about the origin of frame i
        let body = &joint.body;
        let h = V3::splat(&body.h);
        let h_ang = mul_const(&body.i_o, &w).add(&h.cross(&v));
        let h_lin = v.scale(body.m).sub(&h.cross(&w));
        let n_i = mul_const(&body.i_o, &dw)
            .add(&h.cross(&dv))
            .add(&w.cross(&h_ang))
            .add(&v.cross(&h_lin));
        let f_i = dv.scale(body.m).sub(&h.cross(&dw)).add(&w.cross(&h_lin));
        lanes[i] = JointLanes {
            e,
            r,
            w,
            v,
            dw,
            dv,
            n: n_i,
            f: f_i,
        };
    }
    // the cut-set equations: each wrench complete when reached, passed to the parent
    for i in (0..n).rev() {
        let joint = &model.axis_chain[i];
        let l = lanes[i];
        let along = if joint.prismatic { l.f.z } else { l.n.z };
        let t = along + model.cache[i].armature * of_joint(&scratch.qdd, i);
        scratch.tau[i * LANES..(i + 1) * LANES].copy_from_slice(&t.0);
        let parent = model.cache[i].parent;
        if parent != NO_PARENT {
            let f = l.e.mul(&l.f);
            let moment = l.e.mul(&l.n).add(&l.r.cross(&f));
            let p = &mut lanes[parent];
            p.n = p.n.add(&moment);
            p.f = p.f.add(&f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lanes' sine and cosine against `libm::sincos`: bit for bit up to `pi/4`, within two
    /// ulps of 1 beyond, at random angles, near every multiple of `pi/4` up to 100 and at the
    /// largest reduced angles; `libm`'s own beyond them.
    #[test]
    fn sin_cos_is_libm_s() {
        let mut angles: Vec<f64> = Vec::new();
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..40_000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            angles.push(
                (2.0 * u - 1.0)
                    * if angles.len().is_multiple_of(2) {
                        4.0
                    } else {
                        2000.0
                    },
            );
        }
        for k in -400..=400 {
            let m = f64::from(k) * std::f64::consts::FRAC_PI_4;
            angles.extend([m, m.next_up(), m.next_down(), m + 1e-9, m - 1e-9]);
        }
        angles.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-20,
            REDUCED_MAX,
            -REDUCED_MAX,
            3e6,
            -1e12,
            1e300,
        ]);
        let (mut sin, mut cos) = (vec![0.0; angles.len()], vec![0.0; angles.len()]);
        // the large ones apart: one of them sends its whole call to libm
        let (small, large): (Vec<f64>, Vec<f64>) =
            angles.iter().partition(|a| a.abs() <= REDUCED_MAX);
        let angles = [small, large].concat();
        let split = angles.iter().position(|a| a.abs() > REDUCED_MAX).unwrap();
        sin_cos(&angles[..split], &mut sin[..split], &mut cos[..split]);
        sin_cos(&angles[split..], &mut sin[split..], &mut cos[split..]);
        for (k, &a) in angles.iter().enumerate() {
            let (ws, wc) = libm::sincos(a);
            if a.abs() <= std::f64::consts::FRAC_PI_4 || a.abs() > REDUCED_MAX {
                assert_eq!((sin[k], cos[k]), (ws, wc), "at {a:e}");
            } else {
                let ulp = f64::EPSILON;
                assert!(
                    (sin[k] - ws).abs() <= 2.0 * ulp,
                    "sin {a:e}: {} against {ws}",
                    sin[k]
                );
                assert!(
                    (cos[k] - wc).abs() <= 2.0 * ulp,
                    "cos {a:e}: {} against {wc}",
                    cos[k]
                );
            }
        }
    }
}
