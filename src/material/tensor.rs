//! Small tensor helpers for the constitutive models: a non-iterative, robust symmetric
//! 3×3 eigensolver, the 2×2 one, deviatoric parts and a compact storage for symmetric
//! tensors.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Symmetric 3×3 tensor stored as `[xx, yy, zz, yz, xz, xy]` (Voigt order, no factors).
pub type Sym6 = [f64; 6];

/// Packs the symmetric part of `m` into [`Sym6`] order `[xx, yy, zz, yz, xz, xy]`.
#[inline]
pub fn to_sym6(m: &Matrix3<f64>) -> Sym6 {
    [
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        0.5 * (m[(1, 2)] + m[(2, 1)]),
        0.5 * (m[(0, 2)] + m[(2, 0)]),
        0.5 * (m[(0, 1)] + m[(1, 0)]),
    ]
}

/// Unpacks a [`Sym6`] into a full symmetric matrix.
#[inline]
pub fn from_sym6(s: &Sym6) -> Matrix3<f64> {
    Matrix3::new(s[0], s[5], s[4], s[5], s[1], s[3], s[4], s[3], s[2])
}

/// Push-forward of a symmetric 2nd Piola–Kirchhoff stress to the Cauchy stress,
/// σ = F S Fᵀ / det F (exploits the symmetry of S and σ).
#[inline]
pub fn push_forward(f: &Matrix3<f64>, s: &Sym6) -> Matrix3<f64> {
    let sig = push_forward_sym6(f, s, 1.0 / f.determinant());
    from_sym6(&sig)
}

/// σ = F S Fᵀ · `inv_j` in [`Sym6`] order for a symmetric S (`inv_j` = 1/det F; the caller
/// passes it when it already has det F).
#[inline]
pub fn push_forward_sym6(f: &Matrix3<f64>, s: &Sym6, inv_j: f64) -> Sym6 {
    let (s00, s11, s22, s12, s02, s01) = (s[0], s[1], s[2], s[3], s[4], s[5]);
    // Rows of M = F S.
    let mut m = [[0.0; 3]; 3];
    for (i, mi) in m.iter_mut().enumerate() {
        let (f0, f1, f2) = (f[(i, 0)], f[(i, 1)], f[(i, 2)]);
        *mi = [
            f0 * s00 + f1 * s01 + f2 * s02,
            f0 * s01 + f1 * s11 + f2 * s12,
            f0 * s02 + f1 * s12 + f2 * s22,
        ];
    }
    let dot = |i: usize, j: usize| {
        (m[i][0] * f[(j, 0)] + m[i][1] * f[(j, 1)] + m[i][2] * f[(j, 2)]) * inv_j
    };
    [
        dot(0, 0),
        dot(1, 1),
        dot(2, 2),
        dot(1, 2),
        dot(0, 2),
        dot(0, 1),
    ]
}

/// Right Cauchy–Green tensor C = FᵀF in [`Sym6`] order.
#[inline]
pub fn right_cauchy_green(f: &Matrix3<f64>) -> Sym6 {
    let col = |j: usize| [f[(0, j)], f[(1, j)], f[(2, j)]];
    let (c0, c1, c2) = (col(0), col(1), col(2));
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    [
        dot(&c0, &c0),
        dot(&c1, &c1),
        dot(&c2, &c2),
        dot(&c1, &c2),
        dot(&c0, &c2),
        dot(&c0, &c1),
    ]
}

/// Deviatoric part dev(A) = A − tr(A)/3 · I.
#[inline]
pub fn dev(a: &Matrix3<f64>) -> Matrix3<f64> {
    let m = a.trace() / 3.0;
    let mut d = *a;
    d[(0, 0)] -= m;
    d[(1, 1)] -= m;
    d[(2, 2)] -= m;
    d
}

/// Symmetric part sym(A) = (A + Aᵀ)/2.
#[inline]
pub fn sym(a: &Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (a + a.transpose())
}

/// Σ_a w_a v_a ⊗ v_a for the columns v_a of `vecs` (spectral synthesis of a symmetric tensor).
#[inline]
pub fn spectral(w: &Vector3<f64>, vecs: &Matrix3<f64>) -> Matrix3<f64> {
    let mut out = Matrix3::zeros();
    for a in 0..3 {
        let v = vecs.column(a);
        for i in 0..3 {
            let wi = w[a] * v[i];
            for j in i..3 {
                out[(i, j)] += wi * v[j];
            }
        }
    }
    out[(1, 0)] = out[(0, 1)];
    out[(2, 0)] = out[(0, 2)];
    out[(2, 1)] = out[(1, 2)];
    out
}

/// Eigen-decomposition of a symmetric 3×3 matrix, A = Σ_a λ_a v_a ⊗ v_a.
///
/// Returns the eigenvalues in ascending order and the orthonormal eigenvectors as the
/// columns of a right-handed rotation matrix. Non-iterative: eigenvalues from the
/// trigonometric solution of the characteristic cubic of the scaled deviator, the eigenvector
/// of the best-separated eigenvalue from the largest cross product of rows of A − λI, the
/// second one from a 2×2 problem in its orthogonal complement, the third as a cross product
/// (after D. Eberly, "A robust eigensolver for 3×3 symmetric matrices", 2014; own
/// implementation). Repeated eigenvalues are handled: the vectors stay orthonormal, and a
/// multiple of the identity gives the identity basis. The eigenvalues are finally refined as
/// Rayleigh quotients vᵀAv, which makes them accurate to rounding even where the cubic's
/// angle is ill-conditioned (two nearly equal eigenvalues).
pub fn sym_eigen3(a: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let (a00, a01, a02, a11, a12, a22) = (
        a[(0, 0)],
        0.5 * (a[(0, 1)] + a[(1, 0)]),
        0.5 * (a[(0, 2)] + a[(2, 0)]),
        a[(1, 1)],
        0.5 * (a[(1, 2)] + a[(2, 1)]),
        a[(2, 2)],
    );
    let max0 = a00
        .abs()
        .max(a01.abs())
        .max(a02.abs())
        .max(a11.abs())
        .max(a12.abs())
        .max(a22.abs());
    if max0 == 0.0 || !max0.is_finite() {
        let v = if max0 == 0.0 { 0.0 } else { f64::NAN };
        return (Vector3::repeat(v), Matrix3::identity());
    }
    let inv = 1.0 / max0;
    let (a00, a01, a02, a11, a12, a22) = (
        a00 * inv,
        a01 * inv,
        a02 * inv,
        a11 * inv,
        a12 * inv,
        a22 * inv,
    );
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let b00 = a00 - q;
    let b11 = a11 - q;
    let b22 = a22 - q;
    let p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0;
    if p2 <= 1e-300 {
        return (Vector3::repeat(q * max0), Matrix3::identity());
    }
    let p = p2.sqrt();
    let c00 = b11 * b22 - a12 * a12;
    let c01 = a01 * b22 - a12 * a02;
    let c02 = a01 * a12 - b11 * a02;
    let det = (b00 * c00 - a01 * c01 + a02 * c02) / (p * p2);
    let half_det = (0.5 * det).clamp(-1.0, 1.0);
    let angle = half_det.acos() / 3.0;
    const TWO_THIRDS_PI: f64 = 2.094_395_102_393_195_5;
    let beta2 = 2.0 * angle.cos();
    let beta0 = 2.0 * (angle + TWO_THIRDS_PI).cos();
    let beta1 = -(beta0 + beta2);
    let eval = [q + p * beta0, q + p * beta1, q + p * beta2];
    let m = Matrix3::new(a00, a01, a02, a01, a11, a12, a02, a12, a22);
    let (v0, v1, v2);
    if half_det >= 0.0 {
        let w2 = eigenvector0(&m, eval[2]);
        let w1 = eigenvector1(&m, &w2, eval[1]);
        v2 = w2;
        v1 = w1;
        v0 = w1.cross(&w2);
    } else {
        let w0 = eigenvector0(&m, eval[0]);
        let w1 = eigenvector1(&m, &w0, eval[1]);
        v0 = w0;
        v1 = w1;
        v2 = w0.cross(&w1);
    }
    let vecs = Matrix3::from_columns(&[v0, v1, v2]);
    let refined = Vector3::new(
        v0.dot(&(m * v0)) * max0,
        v1.dot(&(m * v1)) * max0,
        v2.dot(&(m * v2)) * max0,
    );
    (refined, vecs)
}

/// Relative eigenvalue separation (smallest gap over the spread) below which
/// [`Spectral3`] falls back from Sylvester's formula to explicit eigenvectors. The rounding
/// error of the Sylvester form is ≈ ε·spread/gap, i.e. ≤ 1e-12 relative above this bound.
pub const SYLVESTER_MIN_SEPARATION: f64 = 1e-3;

/// Spectral decomposition of a symmetric 3×3 matrix A = Σ_a x_a P_a, used to synthesise
/// isotropic tensor functions Σ_a w_a P_a.
///
/// For well-separated eigenvalues the projections come from Sylvester's formula on the
/// shifted matrix B = A − q I (q = tr A/3, y_a = x_a − q):
/// P_a = (B − y_b I)(B − y_c I)/((y_a − y_b)(y_a − y_c)), so Σ w_a P_a = k0 I + k1 B + k2 B²,
/// which needs no eigenvectors (cheap). The eigenvalues on this path come from the
/// characteristic cubic of B/p without trigonometric functions (a polynomial start and one
/// Newton step, see `cubic_largest_root`). When two eigenvalues are closer than
/// [`SYLVESTER_MIN_SEPARATION`] times the spread (including repeated ones), or when A is
/// within 1e-7 (relative) of a multiple of the identity, the orthonormal eigenvectors of
/// [`sym_eigen3`] are used instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spectral3 {
    /// Well-separated eigenvalues.
    Separated {
        /// Eigenvalues x_a, ascending.
        eig: Vector3<f64>,
        /// Shifted eigenvalues y_a = x_a − q.
        y: Vector3<f64>,
        /// B = A − q I.
        b: Matrix3<f64>,
        /// B².
        b2: Matrix3<f64>,
    },
    /// Close or repeated eigenvalues: explicit orthonormal eigenvectors (columns).
    Vectors {
        /// Eigenvalues x_a, ascending.
        eig: Vector3<f64>,
        /// Eigenvectors.
        vecs: Matrix3<f64>,
    },
}

impl Spectral3 {
    /// Decomposes the symmetric `a` (only the upper triangle's symmetric part is used).
    #[inline]
    pub fn new(a: &Matrix3<f64>) -> Self {
        Self::from_sym6(&to_sym6(a))
    }

    /// Decomposes the symmetric tensor `a` given in [`Sym6`] order `[xx, yy, zz, yz, xz, xy]`.
    #[inline]
    pub fn from_sym6(a: &Sym6) -> Self {
        let r = separated_parts(a);
        if r.separated {
            let [b00, b11, b22, a12, a02, a01] = r.b;
            let [s00, s11, s22, s12, s02, s01] = r.b2;
            return Spectral3::Separated {
                eig: Vector3::from(r.eig),
                y: Vector3::from(r.y),
                b: Matrix3::new(b00, a01, a02, a01, b11, a12, a02, a12, b22),
                b2: Matrix3::new(s00, s01, s02, s01, s11, s12, s02, s12, s22),
            };
        }
        let (eig, vecs) = sym_eigen3(&from_sym6(a));
        Spectral3::Vectors { eig, vecs }
    }

    /// Eigenvalues, ascending.
    #[inline]
    pub fn eigenvalues(&self) -> Vector3<f64> {
        match self {
            Spectral3::Separated { eig, .. } | Spectral3::Vectors { eig, .. } => *eig,
        }
    }

    /// Σ_a w_a P_a for weights `w` in the order of [`Self::eigenvalues`], in [`Sym6`] order
    /// (the same tensor as [`Self::synthesize`], formed on the six distinct entries only).
    #[inline]
    pub fn synthesize_sym6(&self, w: &Vector3<f64>) -> Sym6 {
        match self {
            Spectral3::Separated { y, b, b2, .. } => {
                let (k0, k1, k2) = sylvester_coefficients(y, w);
                [
                    k0 + k1 * b[(0, 0)] + k2 * b2[(0, 0)],
                    k0 + k1 * b[(1, 1)] + k2 * b2[(1, 1)],
                    k0 + k1 * b[(2, 2)] + k2 * b2[(2, 2)],
                    k1 * b[(1, 2)] + k2 * b2[(1, 2)],
                    k1 * b[(0, 2)] + k2 * b2[(0, 2)],
                    k1 * b[(0, 1)] + k2 * b2[(0, 1)],
                ]
            }
            Spectral3::Vectors { vecs, .. } => to_sym6(&spectral(w, vecs)),
        }
    }

    /// Σ_a w_a P_a for weights `w` in the order of [`Self::eigenvalues`].
    #[inline]
    pub fn synthesize(&self, w: &Vector3<f64>) -> Matrix3<f64> {
        match self {
            Spectral3::Separated { y, b, b2, .. } => {
                let (k0, k1, k2) = sylvester_coefficients(y, w);
                let mut m = k1 * b + k2 * b2;
                m[(0, 0)] += k0;
                m[(1, 1)] += k0;
                m[(2, 2)] += k0;
                m
            }
            Spectral3::Vectors { vecs, .. } => spectral(w, vecs),
        }
    }
}

/// The parts of the well-separated path of [`Spectral3`] (branch-free, so that several
/// tensors can be decomposed side by side, see [`separated_parts`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeparatedParts {
    /// True when the eigenvalues are well separated (the [`Spectral3::Separated`] case);
    /// otherwise the other fields are meaningless.
    pub separated: bool,
    /// Eigenvalues x_a, ascending.
    pub eig: [f64; 3],
    /// Shifted eigenvalues y_a = x_a − q (q = tr A/3).
    pub y: [f64; 3],
    /// B = A − q I in [`Sym6`] order.
    pub b: Sym6,
    /// B² in [`Sym6`] order.
    pub b2: Sym6,
}

/// The well-separated decomposition of [`Spectral3`] of the symmetric `a` ([`Sym6`]),
/// computed without branches; `separated` tells whether [`Spectral3::from_sym6`] takes this
/// path (it then holds exactly these values).
#[inline(always)]
pub fn separated_parts(a: &Sym6) -> SeparatedParts {
    let (a00, a11, a22, a12, a02, a01) = (a[0], a[1], a[2], a[3], a[4], a[5]);
    let q = (a00 + a11 + a22) * (1.0 / 3.0);
    let b00 = a00 - q;
    let b11 = a11 - q;
    let b22 = a22 - q;
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) * (1.0 / 6.0);
    let p = p2.sqrt();
    // The shift loses ≈ ε|q| absolutely: use Sylvester only when the deviation from a
    // multiple of the identity is well resolved (p > 1e-7 |q|), else the eigenvectors.
    let resolved = p2.is_finite() && p > 1e-7 * q.abs();
    let c00 = b11 * b22 - a12 * a12;
    let c01 = a01 * b22 - a12 * a02;
    let c02 = a01 * a12 - b11 * a02;
    // det(B/p)/2, B = A − q I, with 1/p³ = p (1/p2)² (the square root and the division run
    // in parallel).
    let inv_p2 = 1.0 / p2;
    let half_det =
        ((b00 * c00 - a01 * c01 + a02 * c02) * (0.5 * p * inv_p2 * inv_p2)).clamp(-1.0, 1.0);
    // Roots of β³ − 3β = 2r (r = half_det): β2 = 2 cos(acos(r)/3) and, by the symmetry
    // r → −r, β → −β, β0 = −β2(−r); β1 = −(β0 + β2) (the roots sum to 0).
    let beta2 = cubic_largest_root(half_det);
    let beta0 = -cubic_largest_root(-half_det);
    let beta1 = -(beta0 + beta2);
    // Gaps in units of p: β1 − β0 and β2 − β1; the spread is β2 − β0 ≤ 2√3. A NaN (only
    // possible at an exactly double root) fails the test: eigenvectors.
    let gap = (beta1 - beta0).min(beta2 - beta1);
    let separated = resolved && gap > SYLVESTER_MIN_SEPARATION * (beta2 - beta0);
    let y = [p * beta0, p * beta1, p * beta2];
    // B² (symmetric: six distinct entries).
    let s00 = b00 * b00 + a01 * a01 + a02 * a02;
    let s11 = a01 * a01 + b11 * b11 + a12 * a12;
    let s22 = a02 * a02 + a12 * a12 + b22 * b22;
    let s01 = b00 * a01 + a01 * b11 + a02 * a12;
    let s02 = b00 * a02 + a01 * a12 + a02 * b22;
    let s12 = a01 * a02 + b11 * a12 + a12 * b22;
    SeparatedParts {
        separated,
        eig: [y[0] + q, y[1] + q, y[2] + q],
        y,
        b: [b00, b11, b22, a12, a02, a01],
        b2: [s00, s11, s22, s12, s02, s01],
    }
}

/// Σ_a w_a P_a from [`SeparatedParts`] (the [`Spectral3::synthesize_sym6`] of the
/// separated case, the same operations).
#[inline(always)]
pub fn synthesize_separated(r: &SeparatedParts, w: &[f64; 3]) -> Sym6 {
    let (k0, k1, k2) = sylvester_coefficients(&Vector3::from(r.y), &Vector3::from(*w));
    let (b, b2) = (&r.b, &r.b2);
    [
        k0 + k1 * b[0] + k2 * b2[0],
        k0 + k1 * b[1] + k2 * b2[1],
        k0 + k1 * b[2] + k2 * b2[2],
        k1 * b[3] + k2 * b2[3],
        k1 * b[4] + k2 * b2[4],
        k1 * b[5] + k2 * b2[5],
    ]
}

/// Coefficients (k0, k1, k2) of Σ_a w_a P_a = k0 I + k1 B + k2 B² for the shifted eigenvalues
/// y_a of B (Sylvester's formula, see [`Spectral3`]).
#[inline]
pub(crate) fn sylvester_coefficients(y: &Vector3<f64>, w: &Vector3<f64>) -> (f64, f64, f64) {
    let (y0, y1, y2) = (y[0], y[1], y[2]);
    // The reciprocals depend on the eigenvalues only, not on the weights (which usually
    // come last): multiplying keeps the divisions off the critical path.
    let d0 = w[0] * (1.0 / ((y0 - y1) * (y0 - y2)));
    let d1 = w[1] * (1.0 / ((y1 - y0) * (y1 - y2)));
    let d2 = w[2] * (1.0 / ((y2 - y0) * (y2 - y1)));
    let k2 = d0 + d1 + d2;
    let k1 = -(d0 * (y1 + y2) + d1 * (y0 + y2) + d2 * (y0 + y1));
    let k0 = d0 * y1 * y2 + d1 * y0 * y2 + d2 * y0 * y1;
    (k0, k1, k2)
}

/// Largest root β ∈ [1, 2] of the depressed cubic β³ − 3β = 2r for r ∈ [−1, 1], i.e.
/// 2 cos(acos(r)/3), without trigonometric functions.
///
/// β is an analytic function of s = √(1 + r) on [0, √2] (the double root at r = −1 is
/// unfolded by the square root), so a degree-9 polynomial in s (Chebyshev interpolant,
/// |error| ≤ 1.1e-9, evaluated by Estrin's scheme for a short dependency chain) is a close
/// start; one Newton step then brings it to rounding level wherever the root is separated
/// from the middle one by more than ≈ 1e-3 of the spread, which is where [`Spectral3`] uses
/// it. Closer roots are ill-conditioned in r for any method, and [`Spectral3`] falls back to
/// [`sym_eigen3`] there.
#[inline]
pub(crate) fn cubic_largest_root(r: f64) -> f64 {
    const C: [f64; 10] = [
        1.000_000_001_091_846_8,
        0.816_496_425_880_948_6,
        -0.111_107_417_673_900_77,
        0.037_766_003_200_346_024,
        -0.016_290_735_547_836_017,
        0.007_590_071_808_468_464,
        -0.003_341_942_293_332_066,
        0.001_187_457_419_672_644_8,
        -0.000_280_595_868_935_051_64,
        0.000_031_539_847_368_256_215,
    ];
    let s = (1.0 + r).sqrt();
    let s2 = s * s;
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let b = (C[0] + C[1] * s + s2 * (C[2] + C[3] * s))
        + s4 * (C[4] + C[5] * s + s2 * (C[6] + C[7] * s))
        + s8 * (C[8] + C[9] * s);
    // Newton: β − f/f', f = β³ − 3β − 2r, f' = 3(β² − 1).
    let bb = b * b;
    b - ((bb - 3.0) * b - 2.0 * r) / (3.0 * (bb - 1.0))
}

/// Unit eigenvector of the (simple) eigenvalue `e` of the symmetric `m`: the longest cross
/// product of two rows of m − eI.
fn eigenvector0(m: &Matrix3<f64>, e: f64) -> Vector3<f64> {
    let r0 = Vector3::new(m[(0, 0)] - e, m[(0, 1)], m[(0, 2)]);
    let r1 = Vector3::new(m[(0, 1)], m[(1, 1)] - e, m[(1, 2)]);
    let r2 = Vector3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)] - e);
    let c01 = r0.cross(&r1);
    let c02 = r0.cross(&r2);
    let c12 = r1.cross(&r2);
    let d01 = c01.norm_squared();
    let d02 = c02.norm_squared();
    let d12 = c12.norm_squared();
    let (c, d) = if d01 >= d02 && d01 >= d12 {
        (c01, d01)
    } else if d02 >= d12 {
        (c02, d02)
    } else {
        (c12, d12)
    };
    if d > 0.0 {
        c / d.sqrt()
    } else {
        Vector3::x()
    }
}

/// Unit vector orthogonal to the unit vector `w`, plus a third completing a right-handed basis.
#[inline]
pub fn orthogonal_complement(w: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let u = if w.x.abs() > w.y.abs() {
        let inv = 1.0 / (w.x * w.x + w.z * w.z).sqrt();
        Vector3::new(-w.z * inv, 0.0, w.x * inv)
    } else {
        let inv = 1.0 / (w.y * w.y + w.z * w.z).sqrt();
        Vector3::new(0.0, w.z * inv, -w.y * inv)
    };
    let v = w.cross(&u);
    (u, v)
}

/// Unit eigenvector of eigenvalue `e1` orthogonal to the known eigenvector `v0`.
fn eigenvector1(m: &Matrix3<f64>, v0: &Vector3<f64>, e1: f64) -> Vector3<f64> {
    let (u, v) = orthogonal_complement(v0);
    let mu = m * u;
    let mv = m * v;
    let mut m00 = u.dot(&mu) - e1;
    let mut m01 = u.dot(&mv);
    let mut m11 = v.dot(&mv) - e1;
    let (a00, a01, a11) = (m00.abs(), m01.abs(), m11.abs());
    if a00 >= a11 {
        if a00.max(a01) > 0.0 {
            if a00 >= a01 {
                m01 /= m00;
                m00 = 1.0 / (1.0 + m01 * m01).sqrt();
                m01 *= m00;
            } else {
                m00 /= m01;
                m01 = 1.0 / (1.0 + m00 * m00).sqrt();
                m00 *= m01;
            }
            m01 * u - m00 * v
        } else {
            u
        }
    } else if a11.max(a01) > 0.0 {
        if a11 >= a01 {
            m01 /= m11;
            m11 = 1.0 / (1.0 + m01 * m01).sqrt();
            m01 *= m11;
        } else {
            m11 /= m01;
            m01 = 1.0 / (1.0 + m11 * m11).sqrt();
            m11 *= m01;
        }
        m11 * u - m01 * v
    } else {
        u
    }
}

/// Eigen-decomposition of a symmetric 2×2 matrix: eigenvalues ascending and orthonormal
/// eigenvectors as columns (closed form; the identity basis for a multiple of the identity).
pub fn sym_eigen2(a: &Matrix2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
    let a00 = a[(0, 0)];
    let a11 = a[(1, 1)];
    let a01 = 0.5 * (a[(0, 1)] + a[(1, 0)]);
    let mean = 0.5 * (a00 + a11);
    let half = 0.5 * (a00 - a11);
    let r = half.hypot(a01);
    if r == 0.0 {
        return (Vector2::new(mean, mean), Matrix2::identity());
    }
    // Angle of the larger eigenvalue's eigenvector.
    let theta = 0.5 * a01.atan2(half);
    let (s, c) = theta.sin_cos();
    let vmax = Vector2::new(c, s);
    let vmin = Vector2::new(-s, c);
    (
        Vector2::new(mean - r, mean + r),
        Matrix2::from_columns(&[vmin, vmax]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_decomposition(a: &Matrix3<f64>, tol: f64) {
        let (w, v) = sym_eigen3(a);
        let scale = a.norm().max(1e-300);
        // Orthonormal.
        let vtv = v.transpose() * v;
        assert!((vtv - Matrix3::identity()).norm() < 1e-13, "{vtv}");
        // Reconstruction.
        let r = spectral(&w, &v);
        assert!((r - a).norm() / scale < tol, "A {a}\nR {r}");
        assert!(w[0] <= w[1] + 1e-15 * scale && w[1] <= w[2] + 1e-15 * scale);
    }

    #[test]
    fn eigen_general_and_repeated() {
        let a = Matrix3::new(4.0, 1.0, -2.0, 1.0, 2.0, 0.5, -2.0, 0.5, 3.0);
        check_decomposition(&a, 1e-14);
        // Compare eigenvalues with nalgebra's iterative solver.
        let mut ref_w: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
        ref_w.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let (w, _) = sym_eigen3(&a);
        for k in 0..3 {
            assert!((w[k] - ref_w[k]).abs() < 1e-13, "{w} {ref_w:?}");
        }
        // Identity and multiples.
        check_decomposition(&Matrix3::identity(), 1e-15);
        check_decomposition(&(2.5 * Matrix3::identity()), 1e-15);
        // Two equal eigenvalues in a rotated frame.
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        for d in [
            Vector3::new(1.0, 1.0, 2.0),
            Vector3::new(1.0, 2.0, 2.0),
            Vector3::new(1.0, 1.0 + 1e-9, 1.0 + 2e-9),
            Vector3::new(0.9, 1.0, 1.0 + 1e-12),
        ] {
            let a = rot * Matrix3::from_diagonal(&d) * rot.transpose();
            check_decomposition(&a, 5e-14);
            let (w, _) = sym_eigen3(&a);
            for k in 0..3 {
                assert!((w[k] - d[k]).abs() < 2e-14, "{w} vs {d}");
            }
        }
        // Zero matrix.
        let (w, v) = sym_eigen3(&Matrix3::zeros());
        assert_eq!(w, Vector3::zeros());
        assert_eq!(v, Matrix3::identity());
    }

    #[test]
    fn sylvester_synthesis_matches_eigenvectors() {
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let w = Vector3::new(0.7, -1.3, 2.9);
        for d in [
            Vector3::new(0.8, 1.0, 1.3),
            Vector3::new(0.99, 1.0, 1.01),
            Vector3::new(1.0, 1.0 + 2e-3, 1.0 + 1.0),
            Vector3::new(1.0, 1.0 + 1e-9, 1.2),
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(2.0, 2.0, 0.5),
        ] {
            let a = rot * Matrix3::from_diagonal(&d) * rot.transpose();
            let sp = Spectral3::new(&a);
            let (e, v) = sym_eigen3(&a);
            assert!((sp.eigenvalues() - e).norm() < 1e-13, "{d}");
            // With repeated eigenvalues only functions with equal weights there are
            // well-defined; use w_a = g(x_a) for a smooth g.
            let g = Vector3::from_iterator(e.iter().map(|x| (1.7 * x).sin()));
            let reference = spectral(&g, &v);
            let got = sp.synthesize(&g);
            assert!(
                (got - reference).norm() < 1e-12 * reference.norm(),
                "{d}: {got} vs {reference}"
            );
            // Arbitrary (non-smooth) weights: the projections themselves; their error grows
            // like ε (spread/gap)² from the eigenvalues' conditioning (≈ 2.5e-11 at the
            // fallback bound), which smooth isotropic functions do not feel.
            if let Spectral3::Separated { .. } = sp {
                let reference = spectral(&w, &v);
                let err = (sp.synthesize(&w) - reference).norm() / reference.norm();
                assert!(err < 1e-10, "{d}: {err:e}");
            }
        }
        // Which path is taken.
        let a = Matrix3::from_diagonal(&Vector3::new(1.0, 1.1, 1.3));
        assert!(matches!(Spectral3::new(&a), Spectral3::Separated { .. }));
        let a = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0 + 1e-6, 1.3));
        assert!(matches!(Spectral3::new(&a), Spectral3::Vectors { .. }));
        assert!(matches!(
            Spectral3::new(&Matrix3::identity()),
            Spectral3::Vectors { .. }
        ));
    }

    #[test]
    fn cubic_root_matches_trigonometric_form() {
        // Largest root of β³ − 3β = 2r against 2 cos(acos(r)/3), and the smallest one through
        // the symmetry β0(r) = −β2(−r), across [−1, 1] with the ends resolved finely.
        let mut rs: Vec<f64> = (0..=2000).map(|i| -1.0 + i as f64 / 1000.0).collect();
        for k in 1..=60 {
            let d = 10f64.powf(-(k as f64) / 4.0);
            rs.extend([-1.0 + d, 1.0 - d]);
        }
        for r in rs {
            let trig = 2.0 * (r.acos() / 3.0).cos();
            let got = cubic_largest_root(r);
            // Relative gap of the two largest roots (in units of the spread ≈ 3).
            let b1 = -(got - cubic_largest_root(-r));
            let gap = (got - b1) / 3.0;
            let tol = if gap > 1e-3 { 1e-13 } else { 1e-6 };
            assert!((got - trig).abs() < tol, "r = {r:e}: {got} vs {trig}");
            assert!((1.0..=2.0 + 1e-15).contains(&got), "r = {r:e}: {got}");
        }
        assert!((cubic_largest_root(1.0) - 2.0).abs() < 1e-15);
        assert!((cubic_largest_root(0.0) - 3f64.sqrt()).abs() < 1e-15);
        assert!((cubic_largest_root(-1.0) - 1.0).abs() < 1e-8);
    }

    #[test]
    fn sym6_helpers_match_matrix_forms() {
        let f = Matrix3::new(1.1, 0.2, -0.1, 0.05, 0.9, 0.3, 0.0, -0.2, 1.2);
        let c = right_cauchy_green(&f);
        assert!((from_sym6(&c) - f.transpose() * f).norm() < 1e-15);
        let s = [1.0, 2.0, 3.0, 0.4, -0.5, 0.6];
        let j = f.determinant();
        let expect = f * from_sym6(&s) * f.transpose() / j;
        let got = from_sym6(&push_forward_sym6(&f, &s, 1.0 / j));
        assert!((got - expect).norm() < 1e-14 * expect.norm());
        // Sym6 synthesis equals the matrix one, on both paths.
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let w = Vector3::new(0.7, -1.3, 2.9);
        for d in [Vector3::new(0.8, 1.0, 1.3), Vector3::new(1.0, 1.0, 1.5)] {
            let a = rot * Matrix3::from_diagonal(&d) * rot.transpose();
            let sp = Spectral3::from_sym6(&to_sym6(&a));
            assert_eq!(sp, Spectral3::new(&a));
            let m = sp.synthesize(&w);
            assert!((from_sym6(&sp.synthesize_sym6(&w)) - m).norm() < 1e-14 * m.norm());
        }
    }

    #[test]
    fn eigen2_closed_form() {
        let a = Matrix2::new(3.0, 1.0, 1.0, 3.0);
        let (w, v) = sym_eigen2(&a);
        assert!((w[0] - 2.0).abs() < 1e-14 && (w[1] - 4.0).abs() < 1e-14);
        let r = v * Matrix2::from_diagonal(&w) * v.transpose();
        assert!((r - a).norm() < 1e-14);
        let (w, v) = sym_eigen2(&Matrix2::identity());
        assert_eq!(w, Vector2::new(1.0, 1.0));
        assert_eq!(v, Matrix2::identity());
    }

    #[test]
    fn push_forward_matches_definition() {
        let f = Matrix3::new(1.1, 0.2, -0.1, 0.05, 0.9, 0.3, 0.0, -0.2, 1.2);
        let s = [1.0, 2.0, 3.0, 0.4, -0.5, 0.6];
        let expect = f * from_sym6(&s) * f.transpose() / f.determinant();
        assert!((push_forward(&f, &s) - expect).norm() < 1e-14 * expect.norm());
    }

    #[test]
    fn sym6_roundtrip_and_dev() {
        let m = Matrix3::new(1.0, 2.0, 3.0, 2.0, 5.0, 6.0, 3.0, 6.0, 9.0);
        assert_eq!(from_sym6(&to_sym6(&m)), m);
        let d = dev(&m);
        assert!(d.trace().abs() < 1e-15);
        assert_eq!(d[(0, 1)], 2.0);
        assert!((d[(0, 0)] - (1.0 - 5.0)).abs() < 1e-15);
    }
}
