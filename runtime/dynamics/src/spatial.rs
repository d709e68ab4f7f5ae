//! Spatial (6D) vectors in the world frame, referred to the world origin `O0`.
//!
//! The paper's across and through variables are absolute, world-frame vectors. Referring every
//! moment to the one point `O0` turns the cut-set equations of both graphs G_p and G_r into plain
//! sums along the chain (the connection terms `rho x F` of (19) become part of the moment about
//! `O0`), which is what lets the fast path apply `P^-1` as a suffix sum without frame changes.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// A twist: angular velocity `ang` and the velocity `lin` of the body point that is at `O0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Angular velocity \[rad/s\], world axes.
    pub ang: Vector3<f64>,
    /// Velocity of the body point at `O0` \[m/s\], world axes.
    pub lin: Vector3<f64>,
}

/// A wrench: moment `ang` about `O0` and force `lin`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Moment about `O0` \[N m\], world axes.
    pub ang: Vector3<f64>,
    /// Force \[N\], world axes.
    pub lin: Vector3<f64>,
}

impl Motion {
    /// No motion.
    pub const ZERO: Motion = Motion {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The unit twist of a joint with world axis `z` through the point `o`: sliding along `z`
    /// (prismatic) or turning about it.
    #[inline(always)]
    pub fn joint(prismatic: bool, z: &Vector3<f64>, o: &Vector3<f64>) -> Motion {
        if prismatic {
            Motion {
                ang: Vector3::zeros(),
                lin: *z,
            }
        } else {
            Motion {
                ang: *z,
                lin: o.cross(z),
            }
        }
    }

    /// `self * s` for a scalar.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            ang: self.ang * s,
            lin: self.lin * s,
        }
    }

    /// The sum of two twists.
    #[inline]
    pub fn add(&self, o: &Motion) -> Motion {
        Motion {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }

    /// Motion cross product `self x m` (the derivative of `m` moving with twist `self`).
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            ang: self.ang.cross(&m.ang),
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        }
    }

    /// Force cross product `self x* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            lin: self.ang.cross(&f.lin),
        }
    }

    /// Power pairing `self . f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.ang.dot(&f.ang) + self.lin.dot(&f.lin)
    }

    /// Velocity of the body point at `p` (world coordinates).
    #[inline]
    pub fn point_velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.lin + self.ang.cross(p)
    }

    /// `[ang; lin]`.
    #[inline]
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(
            self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z,
        )
    }

    /// From `[ang; lin]`.
    #[inline]
    pub fn from_vector(v: &Vector6<f64>) -> Motion {
        Motion {
            ang: Vector3::new(v[0], v[1], v[2]),
            lin: Vector3::new(v[3], v[4], v[5]),
        }
    }
}

impl Force {
    /// No load.
    pub const ZERO: Force = Force {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The sum of two wrenches.
    #[inline]
    pub fn add(&self, o: &Force) -> Force {
        Force {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }

    /// The difference of two wrenches.
    #[inline]
    pub fn sub(&self, o: &Force) -> Force {
        Force {
            ang: self.ang - o.ang,
            lin: self.lin - o.lin,
        }
    }

    /// A force `f` applied at point `p` plus a couple `n` (all world coordinates).
    #[inline]
    pub fn at_point(f: &Vector3<f64>, n: &Vector3<f64>, p: &Vector3<f64>) -> Force {
        Force {
            ang: n + p.cross(f),
            lin: *f,
        }
    }

    /// Moment about point `p` instead of `O0`.
    #[inline]
    pub fn moment_about(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.ang - p.cross(&self.lin)
    }

    /// `[ang; lin]`.
    #[inline]
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(
            self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z,
        )
    }

    /// The wrench expressed in a parent frame: `r` rotates this frame's axes into the parent's,
    /// `p` is this frame's origin in the parent frame (the moment moves to the parent origin).
    #[inline(always)]
    pub fn to_parent(&self, r: &Matrix3<f64>, p: &Vector3<f64>) -> Force {
        let lin = mulv(r, &self.lin);
        Force {
            ang: mulv(r, &self.ang) + p.cross(&lin),
            lin,
        }
    }
}

/// Rigid-body inertia about `O0` in world axes: mass `m`, first moment `h = m c` and rotational
/// inertia `i_o` about `O0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia {
    /// Mass \[kg\].
    pub m: f64,
    /// First moment `m c` \[kg m\], world axes.
    pub h: Vector3<f64>,
    /// Rotational inertia about `O0` \[kg m^2\], world axes.
    pub i_o: Matrix3<f64>,
}

impl RigidInertia {
    /// No body.
    pub const ZERO: RigidInertia = RigidInertia {
        m: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        i_o: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, world centre of mass `c` and the world-axes inertia about the centre of mass.
    #[inline]
    pub fn new(m: f64, c: &Vector3<f64>, i_c: &Matrix3<f64>) -> Self {
        let h = c * m;
        // I_O = I_C + m ([c]x)^T [c]x = I_C + m (|c|^2 1 - c c^T)
        let d = m * c.norm_squared();
        let i_o = Matrix3::new(
            i_c.m11 - h.x * c.x + d,
            i_c.m12 - h.x * c.y,
            i_c.m13 - h.x * c.z,
            i_c.m21 - h.y * c.x,
            i_c.m22 - h.y * c.y + d,
            i_c.m23 - h.y * c.z,
            i_c.m31 - h.z * c.x,
            i_c.m32 - h.z * c.y,
            i_c.m33 - h.z * c.z + d,
        );
        RigidInertia { m, h, i_o }
    }

    /// The two bodies as one.
    #[inline]
    pub fn add(&self, o: &RigidInertia) -> RigidInertia {
        RigidInertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i_o: self.i_o + o.i_o,
        }
    }

    /// The inertia expressed in a parent frame: `r` rotates this frame's axes into the parent's,
    /// `p` is this frame's origin in the parent frame (the reference point moves to the parent
    /// origin: `I_O = I_P + 2 (u . p) 1 - (u p^T + p u^T)` with `u = h + m p / 2`).
    #[inline(always)]
    pub fn to_parent(&self, r: &Matrix3<f64>, p: &Vector3<f64>) -> RigidInertia {
        self.rotated_to_parent(r, p)
    }

    /// [`Self::to_parent`] for any [`Rotate`] (a general matrix or an [`Aligned`] one).
    #[inline(always)]
    pub(crate) fn rotated_to_parent(&self, r: &impl Rotate, p: &Vector3<f64>) -> RigidInertia {
        let [hx, hy, hz] = r.turn(self.h.x, self.h.y, self.h.z);
        let h = Vector3::new(hx, hy, hz);
        let i_p = r.rotate_symmetric(&self.i_o);
        let u = h + p * (0.5 * self.m);
        let d = 2.0 * u.dot(p);
        let xy = u.x * p.y + p.x * u.y;
        let xz = u.x * p.z + p.x * u.z;
        let yz = u.y * p.z + p.y * u.z;
        RigidInertia {
            m: self.m,
            h: h + p * self.m,
            i_o: Matrix3::new(
                i_p.m11 + d - 2.0 * u.x * p.x,
                i_p.m12 - xy,
                i_p.m13 - xz,
                i_p.m21 - xy,
                i_p.m22 + d - 2.0 * u.y * p.y,
                i_p.m23 - yz,
                i_p.m31 - xz,
                i_p.m32 - yz,
                i_p.m33 + d - 2.0 * u.z * p.z,
            ),
        }
    }

    /// Momentum `I v`.
    #[inline]
    pub fn mul(&self, v: &Motion) -> Force {
        Force {
            ang: mulv(&self.i_o, &v.ang) + self.h.cross(&v.lin),
            lin: v.lin * self.m - self.h.cross(&v.ang),
        }
    }

    /// The 6x6 matrix in (angular, linear) order.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let hx = self.h.cross_matrix();
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.i_o);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-hx));
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        m
    }
}

// 3x3 kernels written out on the named fields (`m<row><col>`): nalgebra's generic products and
// its bounds-checked `(i, j)` indexing cost about twice the instructions here.

/// `a b` for 3x3 matrices.
#[inline(always)]
pub(crate) fn mul3(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        a.m11 * b.m11 + a.m12 * b.m21 + a.m13 * b.m31,
        a.m11 * b.m12 + a.m12 * b.m22 + a.m13 * b.m32,
        a.m11 * b.m13 + a.m12 * b.m23 + a.m13 * b.m33,
        a.m21 * b.m11 + a.m22 * b.m21 + a.m23 * b.m31,
        a.m21 * b.m12 + a.m22 * b.m22 + a.m23 * b.m32,
        a.m21 * b.m13 + a.m22 * b.m23 + a.m23 * b.m33,
        a.m31 * b.m11 + a.m32 * b.m21 + a.m33 * b.m31,
        a.m31 * b.m12 + a.m32 * b.m22 + a.m33 * b.m32,
        a.m31 * b.m13 + a.m32 * b.m23 + a.m33 * b.m33,
    )
}

/// `a v` for a 3x3 matrix.
#[inline(always)]
pub(crate) fn mulv(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a.m11 * v.x + a.m12 * v.y + a.m13 * v.z,
        a.m21 * v.x + a.m22 * v.y + a.m23 * v.z,
        a.m31 * v.x + a.m32 * v.y + a.m33 * v.z,
    )
}

/// `(sin q, cos q)` with one shared argument reduction (musl's `sincos`, from the `libm` crate):
/// 5.5 ns instead of the 9 ns of `f64::sin_cos`, which calls `sin` and `cos` apart; within an ulp.
/// One per revolute joint in every algorithm.
#[inline(always)]
pub(crate) fn sin_cos(q: f64) -> (f64, f64) {
    libm::sincos(q)
}

/// `a Rz(q)`: the first two columns of `a` rotate, the third stays.
#[inline(always)]
pub(crate) fn then_rz(a: &Matrix3<f64>, q: f64) -> Matrix3<f64> {
    let (s, co) = sin_cos(q);
    Matrix3::new(
        co * a.m11 + s * a.m12,
        co * a.m12 - s * a.m11,
        a.m13,
        co * a.m21 + s * a.m22,
        co * a.m22 - s * a.m21,
        a.m23,
        co * a.m31 + s * a.m32,
        co * a.m32 - s * a.m31,
        a.m33,
    )
}

/// A rotation as the mass matrix's kernels apply it, to vectors given by components and to
/// symmetric matrices.
pub(crate) trait Rotate {
    /// `R (x, y, z)`.
    fn turn(&self, x: f64, y: f64, z: f64) -> [f64; 3];
    /// `R S R^T` for a symmetric `S`.
    fn rotate_symmetric(&self, s: &Matrix3<f64>) -> Matrix3<f64>;
}

impl Rotate for Matrix3<f64> {
    #[inline(always)]
    fn turn(&self, x: f64, y: f64, z: f64) -> [f64; 3] {
        [
            self.m11 * x + self.m12 * y + self.m13 * z,
            self.m21 * x + self.m22 * y + self.m23 * z,
            self.m31 * x + self.m32 * y + self.m33 * z,
        ]
    }

    #[inline(always)]
    fn rotate_symmetric(&self, s: &Matrix3<f64>) -> Matrix3<f64> {
        rotate_symmetric(self, s)
    }
}

/// A rotation whose row `K` is `(0, 0, sign)` and whose other rows `a = K+1`, `b = K+2` (mod 3)
/// have no `z` entry: a joint's transform `R_0 Rz(q)` when its axis is axis `K` of the parent's
/// frame (`AxisJoint::aligned_row`). A vector turns with 5 multiplications instead of 9, a
/// symmetric matrix with 14 instead of 33.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Aligned<const K: usize> {
    sign: f64,
    /// Row `a`'s first two entries.
    ra: [f64; 2],
    /// Row `b`'s first two entries.
    rb: [f64; 2],
}

impl<const K: usize> Aligned<K> {
    const A: usize = (K + 1) % 3;
    const B: usize = (K + 2) % 3;

    /// The aligned part of `r`; its other entries must be the zeros described above.
    #[inline(always)]
    pub(crate) fn of(r: &Matrix3<f64>) -> Self {
        Aligned {
            sign: r[(K, 2)],
            ra: [r[(Self::A, 0)], r[(Self::A, 1)]],
            rb: [r[(Self::B, 0)], r[(Self::B, 1)]],
        }
    }
}

impl<const K: usize> Rotate for Aligned<K> {
    #[inline(always)]
    fn turn(&self, x: f64, y: f64, z: f64) -> [f64; 3] {
        let mut v = [0.0; 3];
        v[K] = self.sign * z;
        v[Self::A] = self.ra[0] * x + self.ra[1] * y;
        v[Self::B] = self.rb[0] * x + self.rb[1] * y;
        v
    }

    /// `T_KK = S_zz`; `T_Ka = sign (r_a . S_{xy,z})`; the in-plane block `T_ab = r_a . (S_xy r_b)`
    /// and `T_bb = tr S_xy - T_aa` (the plane's trace is invariant).
    #[inline(always)]
    fn rotate_symmetric(&self, s: &Matrix3<f64>) -> Matrix3<f64> {
        let ([a0, a1], [b0, b1]) = (self.ra, self.rb);
        let v = [s.m11 * a0 + s.m12 * a1, s.m21 * a0 + s.m22 * a1];
        let aa = a0 * v[0] + a1 * v[1];
        let ab = b0 * v[0] + b1 * v[1];
        let bb = s.m11 + s.m22 - aa;
        let ka = self.sign * (a0 * s.m31 + a1 * s.m32);
        let kb = self.sign * (b0 * s.m31 + b1 * s.m32);
        let mut t = Matrix3::zeros();
        t[(K, K)] = s.m33;
        t[(Self::A, Self::A)] = aa;
        t[(Self::B, Self::B)] = bb;
        (t[(Self::A, Self::B)], t[(Self::B, Self::A)]) = (ab, ab);
        (t[(K, Self::A)], t[(Self::A, K)]) = (ka, ka);
        (t[(K, Self::B)], t[(Self::B, K)]) = (kb, kb);
        t
    }
}

/// `R S R^T` for a symmetric `S` and a rotation `R` (rows `r_a`): `T_ab = r_a . (S r_b)` for the
/// first two columns, and `T_33 = tr S - T_11 - T_22` (the trace is invariant under rotation):
/// 33 multiplications instead of 54.
#[inline(always)]
pub(crate) fn rotate_symmetric(r: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    let v1 = Vector3::new(
        s.m11 * r.m11 + s.m12 * r.m12 + s.m13 * r.m13,
        s.m21 * r.m11 + s.m22 * r.m12 + s.m23 * r.m13,
        s.m31 * r.m11 + s.m32 * r.m12 + s.m33 * r.m13,
    );
    let v2 = Vector3::new(
        s.m11 * r.m21 + s.m12 * r.m22 + s.m13 * r.m23,
        s.m21 * r.m21 + s.m22 * r.m22 + s.m23 * r.m23,
        s.m31 * r.m21 + s.m32 * r.m22 + s.m33 * r.m23,
    );
    let xx = r.m11 * v1.x + r.m12 * v1.y + r.m13 * v1.z;
    let xy = r.m21 * v1.x + r.m22 * v1.y + r.m23 * v1.z;
    let xz = r.m31 * v1.x + r.m32 * v1.y + r.m33 * v1.z;
    let yy = r.m21 * v2.x + r.m22 * v2.y + r.m23 * v2.z;
    let yz = r.m31 * v2.x + r.m32 * v2.y + r.m33 * v2.z;
    let zz = (s.m11 + s.m22 + s.m33) - xx - yy;
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}
