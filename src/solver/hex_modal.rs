//! The hexahedron kernel in the modal (Walsh–Hadamard) basis of the trilinear element.
//!
//! **Modes.** The eight nodes of a hexahedron are put into "binary lanes": lane k holds the
//! VTK node [`LANE_NODE`]`[k]`, whose natural coordinates are ξ = ±1 by bit 0 of k, η by bit
//! 1, ζ by bit 2 (set: +1). The eight monomials φ_k = Π_{b ∈ bits(k)} ξ_b
//! (φ_0 = 1, φ_1 = ξ, φ_2 = η, φ_3 = ξη, φ_4 = ζ, φ_5 = ζξ, φ_6 = ηζ, φ_7 = ξηζ) take the
//! values ±1 at the nodes, and the modal sums of a nodal field a are
//! s_k = Σ_I φ_k(ξ_I) a_I ([`forward`], a three-level butterfly, 24 additions per component).
//! The trilinear map is x(ξ) = (1/8) Σ_k s_k φ_k(ξ).
//!
//! **Volume and mean gradient.** Integrating det(∂x/∂ξ) over the cube, only eight of the 64
//! terms of the triple product have even powers of every natural coordinate, and the
//! volume is
//! 192 V = 3 s_1·(s_2 × s_4) + s_3·(s_2 × s_6) + s_5·(s_6 × s_4) + s_1·(s_3 × s_5)
//! (m³; s_0 and s_7 do not enter). Its gradients E_k = 192 ∂V/∂s_k (m²) are
//! E_1 = 3 s_2×s_4 + s_3×s_5,  E_2 = 3 s_4×s_1 + s_6×s_3,  E_4 = 3 s_1×s_2 + s_5×s_6,
//! E_3 = s_2×s_6 + s_5×s_1,  E_6 = s_3×s_2 + s_4×s_5,  E_5 = s_6×s_4 + s_1×s_3,
//! E_0 = E_7 = 0 ([`volume_modes`]). Since ∂s_k/∂x_I = φ_k(ξ_I), the Flanagan–Belytschko
//! volume derivatives are ∂V/∂x_I = (1/192) Σ_k φ_k(ξ_I) E_k: the same exact ∂V/∂x_I as
//! the closed form of [`super::hex8::volume_derivatives`], so the two agree to rounding.
//!
//! **Kinematics.** With the reference modal gradients β_k = (∂V/∂s_k)/V0 (1/m) and the modal
//! sums ŝu_k, ŝv_k of the displacements and velocities, the mean displacement gradient
//! Σ_I u_I ⊗ b0_I = Σ_k ŝu_k ⊗ β_k (F = I + that), and the velocity gradient
//! L = (1/V) Σ_I v_I ⊗ ∂V/∂x_I = (1/(192 V)) Σ_k ŝv_k ⊗ E_k.
//!
//! **Forces.** A nodal force of the form f_I = Σ_k φ_k(ξ_I) F̂_k is formed from its modal
//! parts F̂_k by the transposed butterfly ([`transpose_butterfly`]). The stress part
//! f_I = σ ∂V/∂x_I has F̂_k = σ E_k/192. The stiffness hourglass force of
//! [`super::hex8`] with the reference vectors γ0_αI = (1/8)[h_αI − (h_α·X) · b0_I] (the base
//! vectors h_α being the modes 3, 6, 5, 7: ξη, ηζ, ζξ, ξηζ) and total displacements:
//! 8 q_α = Q_α = ŝu_{k_α} − G S0_{k_α} (G the mean displacement gradient, S0_k the modal sums
//! of the reference coordinates), stored energy ½ K Σ q² = ½ (K/64) Σ |Q_α|², and
//! F̂_{k_α} += (K/64) Q_α, F̂_k −= R β_k (k = 1..6) with R = (K/64) Σ_α Q_α ⊗ S0_{k_α}.
//! These are the same linear operators as the node-by-node forms (only the order of the
//! floating-point operations differs), at about half the arithmetic.

// Index loops over lanes and modes mirror the formulas (and auto-vectorise).
#![allow(clippy::needless_range_loop)]

use nalgebra::Matrix3;

/// Lane k of the modal kernel holds VTK node `LANE_NODE[k]` (lane bits: ξ, η, ζ positive).
pub const LANE_NODE: [usize; 8] = [0, 1, 3, 2, 4, 5, 7, 6];

/// The hourglass modes (ξη, ηζ, ζξ, ξηζ) in the order of [`super::hex8::HOURGLASS_BASE`].
pub const HOURGLASS_MODES: [usize; 4] = [3, 6, 5, 7];

/// Modal sums of a nodal vector field: `m[c][k]` = component c of s_k (see the module doc).
pub type Modes = [[f64; 8]; 3];

/// Mode vectors s_1 … s_6 (index k − 1), mode-major.
pub type ModeVecs6 = [[f64; 3]; 6];

/// One level (stride `S`) of the forward butterfly: (a, b) → (a + b, b − a).
#[inline(always)]
fn forward_level<const S: usize>(a: &mut [f64; 8]) {
    for i in 0..8 {
        if i & S == 0 {
            let (p, q) = (a[i], a[i + S]);
            a[i] = p + q;
            a[i + S] = q - p;
        }
    }
}

/// One level (stride `S`) of the transposed butterfly: (a, b) → (a − b, a + b).
#[inline(always)]
fn transpose_level<const S: usize>(a: &mut [f64; 8]) {
    for i in 0..8 {
        if i & S == 0 {
            let (p, q) = (a[i], a[i + S]);
            a[i] = p - q;
            a[i + S] = p + q;
        }
    }
}

/// In place: nodal values in binary lanes → modal sums s_k = Σ_I φ_k(ξ_I) a_I.
#[inline(always)]
pub fn forward(a: &mut [f64; 8]) {
    forward_level::<1>(a);
    forward_level::<2>(a);
    forward_level::<4>(a);
}

/// In place: modal parts F̂_k → nodal values f_I = Σ_k φ_k(ξ_I) F̂_k (binary lanes); the
/// transpose of [`forward`] (and 8 times its inverse).
#[inline(always)]
pub fn transpose_butterfly(a: &mut [f64; 8]) {
    transpose_level::<1>(a);
    transpose_level::<2>(a);
    transpose_level::<4>(a);
}

/// Gathers the nodal vectors `field[conn[I]]` of a hexahedron (VTK order) into binary lanes
/// and returns their modal sums.
#[inline(always)]
pub fn gather_modes(conn: &[u32; 8], field: &[[f64; 3]]) -> Modes {
    let mut m = [[0.0; 8]; 3];
    for k in 0..8 {
        let p = field[conn[LANE_NODE[k]] as usize];
        for c in 0..3 {
            m[c][k] = p[c];
        }
    }
    for mc in m.iter_mut() {
        forward(mc);
    }
    m
}

#[inline(always)]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Volume gradients E_k = 192 ∂V/∂s_k (m², k = 1..6 at index k − 1) and W = 192 V (m³) from
/// the coordinate modes s_1 … s_6 (m) (module doc).
#[inline(always)]
pub fn volume_modes(s: &ModeVecs6) -> (ModeVecs6, f64) {
    let [s1, s2, s3, s4, s5, s6] = s;
    let c24 = cross(s2, s4);
    let c35 = cross(s3, s5);
    let c41 = cross(s4, s1);
    let c63 = cross(s6, s3);
    let c12 = cross(s1, s2);
    let c56 = cross(s5, s6);
    let c26 = cross(s2, s6);
    let c51 = cross(s5, s1);
    let c32 = cross(s3, s2);
    let c45 = cross(s4, s5);
    let c64 = cross(s6, s4);
    let c13 = cross(s1, s3);
    let mut e = [[0.0; 3]; 6];
    for c in 0..3 {
        e[0][c] = 3.0 * c24[c] + c35[c];
        e[1][c] = 3.0 * c41[c] + c63[c];
        e[2][c] = c26[c] + c51[c];
        e[3][c] = 3.0 * c12[c] + c56[c];
        e[4][c] = c64[c] + c13[c];
        e[5][c] = c32[c] + c45[c];
    }
    let w = dot(s1, &e[0]) + dot(s3, &c26) + dot(s5, &c64);
    (e, w)
}

/// Σ_k a_k ⊗ b_k over the modes k = 1..6 (row r, column c: Σ_k a[r][k] b[k − 1][c]).
#[inline(always)]
pub fn mode_outer_sum(a: &Modes, b: &ModeVecs6) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let mut acc = 0.0;
            for k in 1..7 {
                acc += a[r][k] * b[k - 1][c];
            }
            m[r][c] = acc;
        }
    }
    m
}

/// The diagonal of [`mode_outer_sum`], Σ_k a[r][k] b[k − 1][r] (the same sums in the same
/// order).
#[inline(always)]
pub fn mode_outer_diagonal(a: &Modes, b: &ModeVecs6) -> [f64; 3] {
    let mut d = [0.0; 3];
    for r in 0..3 {
        let mut acc = 0.0;
        for k in 1..7 {
            acc += a[r][k] * b[k - 1][r];
        }
        d[r] = acc;
    }
    d
}

/// Reference data of one hexahedron for the modal kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HexReference {
    /// Modal sums S0_k of the reference coordinates relative to node 0 (m), modes 1..7 at
    /// index k − 1.
    pub x: [[f64; 3]; 7],
    /// Modal mean gradients β_k = (∂V/∂s_k)/V0 = E0_k/W0 (1/m), modes 1..6 at index k − 1.
    pub b: ModeVecs6,
}

impl HexReference {
    /// From the reference nodal coordinates `x` (m, VTK order) of an element with positive
    /// volume (the caller checks it).
    pub fn new(x: &[[f64; 3]; 8]) -> Self {
        let rel: [[f64; 3]; 8] =
            std::array::from_fn(|i| std::array::from_fn(|c| x[i][c] - x[0][c]));
        let m = gather_modes(&[0, 1, 2, 3, 4, 5, 6, 7], &rel);
        let xm: [[f64; 3]; 7] = std::array::from_fn(|k| [m[0][k + 1], m[1][k + 1], m[2][k + 1]]);
        let s6: ModeVecs6 = std::array::from_fn(|k| xm[k]);
        let (e, w) = volume_modes(&s6);
        let b = e.map(|ek| ek.map(|c| c / w));
        Self { x: xm, b }
    }

    /// Mean displacement gradient G = Σ_I u_I ⊗ b0_I = Σ_k ŝu_k ⊗ β_k from the displacement
    /// modes `su` (dimensionless).
    #[inline(always)]
    pub fn displacement_gradient(&self, su: &Modes) -> [[f64; 3]; 3] {
        mode_outer_sum(su, &self.b)
    }

    /// Current coordinate modes S0_k + ŝu_k, k = 1..6 (m).
    #[inline(always)]
    pub fn current_modes(&self, su: &Modes) -> ModeVecs6 {
        std::array::from_fn(|k| std::array::from_fn(|c| self.x[k][c] + su[c][k + 1]))
    }
}

/// Nodal forces of a hexahedron into `out` (8 blocks, VTK order, N): the stress part of the
/// (total) Cauchy stress `s` (Pa) with the current volume gradients `e` (E_k, m²), plus the
/// stiffness hourglass force of the displacement modes `su` with G = `g` and `kq` = K/64
/// (K the hourglass stiffness, N/m; 0: none). Returns (stored hourglass energy, J; all
/// forces finite).
#[inline(always)]
pub fn nodal_forces(
    r: &HexReference,
    su: &Modes,
    g: &[[f64; 3]; 3],
    e: &ModeVecs6,
    s: &Matrix3<f64>,
    kq: f64,
    out: &mut [[f64; 3]],
) -> (f64, bool) {
    let mut fm: Modes = [[0.0; 8]; 3];
    let mut rm = [[0.0; 3]; 3];
    let mut energy = 0.0;
    for &k in &HOURGLASS_MODES {
        let x0 = &r.x[k - 1];
        let q = [
            su[0][k] - dot(&g[0], x0),
            su[1][k] - dot(&g[1], x0),
            su[2][k] - dot(&g[2], x0),
        ];
        energy += dot(&q, &q);
        for c in 0..3 {
            let kqc = kq * q[c];
            fm[c][k] = kqc;
            for d in 0..3 {
                rm[c][d] += kqc * x0[d];
            }
        }
    }
    const INV192: f64 = 1.0 / 192.0;
    let mut ss = [[0.0; 3]; 3];
    for c in 0..3 {
        for d in 0..3 {
            ss[c][d] = s[(c, d)] * INV192;
        }
    }
    for k in 1..7 {
        let (ek, bk) = (&e[k - 1], &r.b[k - 1]);
        for c in 0..3 {
            fm[c][k] += dot(&ss[c], ek) - dot(&rm[c], bk);
        }
    }
    // Finite check on the modal parts (modes 1..7; mode 0 is zero): x · 0 is NaN exactly for
    // a non-finite x, and the nodal forces, sums of ± the modal parts, are all finite if
    // these are (short of an overflow at ~1e308) and all non-finite otherwise.
    let mut nan = [0.0; 8];
    for fc in fm.iter() {
        for i in 1..8 {
            nan[i] += fc[i] * 0.0;
        }
    }
    for fc in fm.iter_mut() {
        transpose_butterfly(fc);
    }
    for k in 0..8 {
        out[LANE_NODE[k]] = [fm[0][k], fm[1][k], fm[2][k]];
    }
    let finite = !((nan[1] + nan[2]) + (nan[3] + nan[4]) + (nan[5] + nan[6]) + nan[7]).is_nan();
    (0.5 * kq * energy, finite)
}

#[cfg(test)]
mod tests {
    use super::super::hex8;
    use super::super::hex8::tests::distorted;
    use super::*;

    fn field(i: usize, scale: f64) -> [f64; 3] {
        [
            scale * (i as f64 * 0.7).sin(),
            -2.0 * scale * (i as f64 * 1.3).cos(),
            3.0 * scale * ((i * i) as f64).sin(),
        ]
    }

    /// ∂V/∂x_I from the modes: (1/192) Σ_k φ_k(ξ_I) E_k, VTK order.
    fn nodal_derivatives(e: &ModeVecs6) -> [[f64; 3]; 8] {
        let mut m: Modes = [[0.0; 8]; 3];
        for k in 1..7 {
            for c in 0..3 {
                m[c][k] = e[k - 1][c] / 192.0;
            }
        }
        let mut d = [[0.0; 3]; 8];
        for mc in m.iter_mut() {
            transpose_butterfly(mc);
        }
        for k in 0..8 {
            d[LANE_NODE[k]] = [m[0][k], m[1][k], m[2][k]];
        }
        d
    }

    #[test]
    fn lanes_and_modes() {
        // Lane bits give the natural coordinates of the lane's node.
        for k in 0..8 {
            let xi = hex8::HEX8_NATURAL[LANE_NODE[k]];
            for b in 0..3 {
                assert_eq!(xi[b], if k >> b & 1 == 1 { 1.0 } else { -1.0 });
            }
        }
        // The hourglass modes are the base vectors h_α at the nodes.
        for (a, &k) in HOURGLASS_MODES.iter().enumerate() {
            for lane in 0..8 {
                let mut phi = 1.0;
                for b in 0..3 {
                    if k >> b & 1 == 1 {
                        phi *= if lane >> b & 1 == 1 { 1.0 } else { -1.0 };
                    }
                }
                assert_eq!(hex8::HOURGLASS_BASE[a][LANE_NODE[lane]], phi);
            }
        }
        // forward then the transposed butterfly is 8 times the identity.
        let a0 = [1.0, -2.0, 3.5, 0.25, 7.0, -1.5, 2.0, 4.0];
        let mut a = a0;
        forward(&mut a);
        assert_eq!(a[0], a0.iter().sum::<f64>());
        // s_1 = Σ ξ a: odd lanes minus even lanes.
        assert_eq!(
            a[1],
            (-1.0 - 2.0) + (-3.5 + 0.25) + (-7.0 - 1.5) + (-2.0 + 4.0)
        );
        transpose_butterfly(&mut a);
        for i in 0..8 {
            assert_eq!(a[i], 8.0 * a0[i]);
        }
    }

    #[test]
    fn volume_and_derivatives_match_closed_form() {
        let x = distorted();
        let (d, v) = hex8::volume_derivatives(&x);
        let r = HexReference::new(&x);
        let s6: ModeVecs6 = std::array::from_fn(|k| r.x[k]);
        let (e, w) = volume_modes(&s6);
        assert!((w / 192.0 - v).abs() < 1e-14 * v, "{} vs {v}", w / 192.0);
        let dm = nodal_derivatives(&e);
        for i in 0..8 {
            for c in 0..3 {
                assert!((dm[i][c] - d[i][c]).abs() < 1e-14, "{i} {c}");
            }
        }
        // Cube of side h: V = h³, ∂V/∂x_I = ξ_I h²/4.
        let h = 2e-3;
        let cube: [[f64; 3]; 8] =
            std::array::from_fn(|i| hex8::HEX8_NATURAL[i].map(|c| 0.5 * (c + 1.0) * h));
        let rc = HexReference::new(&cube);
        let (ec, wc) = volume_modes(&std::array::from_fn(|k| rc.x[k]));
        assert!((wc / 192.0 - h * h * h).abs() < 1e-24);
        let dc = nodal_derivatives(&ec);
        for i in 0..8 {
            for c in 0..3 {
                assert!((dc[i][c] - hex8::HEX8_NATURAL[i][c] * h * h / 4.0).abs() < 1e-20);
            }
        }
        // β_k: Σ_I X_I ⊗ b0_I = I, i.e. the gradient of the reference coordinates is I.
        let xs = gather_modes(&[0, 1, 2, 3, 4, 5, 6, 7], &x);
        let gx = r.displacement_gradient(&xs);
        for a in 0..3 {
            for b in 0..3 {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((gx[a][b] - want).abs() < 1e-12, "{a}{b}: {}", gx[a][b]);
            }
        }
    }

    #[test]
    fn kinematics_and_forces_match_nodal_forms() {
        let x = distorted();
        let conn = [0u32, 1, 2, 3, 4, 5, 6, 7];
        let (d0, v0) = hex8::volume_derivatives(&x);
        let b0: [[f64; 3]; 8] = std::array::from_fn(|i| d0[i].map(|c| c / v0));
        let gamma = hex8::hourglass_vectors(&x, &b0);
        let r = HexReference::new(&x);
        let u: Vec<[f64; 3]> = (0..8).map(|i| field(i, 1e-2)).collect();
        let vel: Vec<[f64; 3]> = (0..8).map(|i| field(i + 3, 2.0)).collect();
        let su = gather_modes(&conn, &u);
        let sv = gather_modes(&conn, &vel);
        // F − I = Σ u_I ⊗ b0_I.
        let g = r.displacement_gradient(&su);
        for a in 0..3 {
            for b in 0..3 {
                let want: f64 = (0..8).map(|i| u[i][a] * b0[i][b]).sum();
                assert!((g[a][b] - want).abs() < 1e-13, "G {a}{b}");
            }
        }
        // Current volume and L = (1/V) Σ v_I ⊗ ∂V/∂x_I.
        let xc: [[f64; 3]; 8] = std::array::from_fn(|i| std::array::from_fn(|c| x[i][c] + u[i][c]));
        let (d, v) = hex8::volume_derivatives(&xc);
        let (e, w) = volume_modes(&r.current_modes(&su));
        assert!((w / 192.0 - v).abs() < 1e-13 * v);
        let lv = mode_outer_sum(&sv, &e);
        for a in 0..3 {
            for b in 0..3 {
                let want: f64 = (0..8).map(|i| vel[i][a] * d[i][b]).sum::<f64>() / v;
                assert!((lv[a][b] / w - want).abs() < 1e-12, "L {a}{b}");
            }
        }
        // Forces: σ ∂V/∂x_I plus the hourglass force of hex8 with γ0 and k.
        let s = Matrix3::new(1e3, 2e2, -3e2, 2e2, -5e2, 4e2, -3e2, 4e2, 7e2);
        let k = 2.5e3;
        let mut want = [[0.0; 3]; 8];
        for i in 0..8 {
            for a in 0..3 {
                want[i][a] = (0..3).map(|b| s[(a, b)] * d[i][b]).sum();
            }
        }
        let u8: [[f64; 3]; 8] = std::array::from_fn(|i| u[i]);
        let ehg = hex8::hourglass_force(&gamma, &u8, k, &mut want);
        let mut got = [[0.0; 3]; 8];
        let (e_got, finite) = nodal_forces(&r, &su, &g, &e, &s, k / 64.0, &mut got);
        assert!(finite);
        assert!((e_got - ehg).abs() < 1e-12 * ehg, "{e_got} vs {ehg}");
        let scale = want.iter().flatten().fold(0.0f64, |a, b| a.max(b.abs()));
        for i in 0..8 {
            for a in 0..3 {
                assert!(
                    (got[i][a] - want[i][a]).abs() < 1e-13 * scale,
                    "f {i} {a}: {} vs {}",
                    got[i][a],
                    want[i][a]
                );
            }
        }
        // The forces sum to zero (momentum).
        for a in 0..3 {
            assert!(got.iter().map(|f| f[a]).sum::<f64>().abs() < 1e-13 * scale);
        }
        // Hourglass alone on an affine field u = A X + c: no force, no energy.
        let am = [[0.1, -0.2, 0.05], [0.3, 0.02, -0.1], [0.0, 0.15, -0.07]];
        let ua: Vec<[f64; 3]> = x
            .iter()
            .map(|p| std::array::from_fn(|r| 1e-3 + (0..3).map(|c| am[r][c] * p[c]).sum::<f64>()))
            .collect();
        let sa = gather_modes(&conn, &ua);
        let ga = r.displacement_gradient(&sa);
        let mut fa = [[0.0; 3]; 8];
        let (ea, _) = nodal_forces(&r, &sa, &ga, &e, &Matrix3::zeros(), k / 64.0, &mut fa);
        assert!(ea < 1e-20 * k, "{ea}");
        assert!(fa.iter().flatten().all(|f| f.abs() < 1e-10 * k), "{fa:?}");
        // A non-finite stress is reported.
        let mut fb = [[0.0; 3]; 8];
        let bad = Matrix3::from_element(f64::INFINITY);
        assert!(!nodal_forces(&r, &su, &g, &e, &bad, k / 64.0, &mut fb).1);
        let nan = Matrix3::from_element(f64::NAN);
        assert!(!nodal_forces(&r, &su, &g, &e, &nan, k / 64.0, &mut fb).1);
    }
}
