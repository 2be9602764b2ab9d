//! Ten-node (quadratic) tetrahedron: P2 shape functions, 4-point Gauss rule, a P2/P0 mixed
//! (F-bar) treatment of the volume, HRZ lumped masses, a provable element eigenvalue bound
//! for the stable step, and consistent loads on 6-node faces.
//!
//! **Node order** (VTK_QUADRATIC_TETRA = Abaqus C3D10): corners 0–3 in C3D4 order
//! (positive volume), node 4 + i the mid-edge node of edge [`TET10_EDGES`]`[i]` =
//! (0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3).
//!
//! **Shape functions.** With the barycentric coordinates L = (L0, L1, L2, L3),
//! L0 = 1 − ξ − η − ζ, (L1, L2, L3) = (ξ, η, ζ): corner i, N_i = L_i (2 L_i − 1); mid-edge
//! node of edge (a, b), N = 4 L_a L_b (the complete P2 space; Σ N = 1, Σ N_I X_I = X for
//! straight edges). ∂N/∂ξ_k = ∂N/∂L_k − ∂N/∂L_0 (k = 1, 2, 3).
//!
//! **Integration.** The symmetric 4-point rule of degree 2: the points L = (a, b, b, b) and
//! its permutations, a = (5 + 3√5)/20, b = (5 − √5)/20, weight 1/24 each (of the reference
//! volume 1/6). At Gauss point g the reference Jacobian J0 = Σ_I X_I ⊗ ∂N_I/∂ξ gives the
//! reference gradients B0_Ig = J0⁻ᵀ ∂N_I/∂ξ (1/m) and the weight w_g = det J0 / 24 (m³);
//! V0 = Σ_g w_g.
//!
//! **P2/P0 mixed volume (F-bar), no locking.** At each Gauss point F_g = I + Σ_I u_I ⊗ B0_Ig,
//! J_g = det F_g, current gradients b_Ig = F_g⁻ᵀ B0_Ig. One volume ratio per element,
//! J̄ = V/V0 with V = Σ_g w_g J_g (the current volume by the same rule), and at each point
//! the modified gradient F̄_g = (J̄/J_g)^{1/3} F_g (isochoric part of F_g, det F̄_g = J̄).
//! Each point carries its own material state (Prony histories) and is evaluated at F̄_g,
//! giving σ̄_g with mean p_g = tr σ̄_g / 3 and deviator s_g. The nodal forces are
//!
//! f_I = Σ_g w_g [J̄ s_g + J_g (p_g − q) I] b_Ig   (N),
//!
//! q the bulk-viscous pressure. For a hyperelastic material with the usual split
//! Ψ(F) = Ψ_iso(J^{−1/3} F) + U(J) this is exactly ∂W/∂u_I of the element energy
//! W = Σ_g w_g Ψ_iso(F_g) + V0 U(J̄): the isochoric Kirchhoff stress J_g s(F_g) = J̄ s_g is
//! the same at F_g and F̄_g, and ∂J̄/∂u_I = (1/V0) Σ_g w_g J_g b_Ig. So the scheme is
//! energy-conserving, and it has one volumetric constraint per element (against 30
//! displacement freedoms, ~4.5 per constraint on a mesh: the P2/P0 pair, which does not
//! lock; the Gauss-point pressures all equal U′(J̄), so there is no pressure checkerboard
//! within an element). The material sees the velocity gradient
//! L̄_g = L_g + (ε̇_v − tr L_g)/3 I with the element's volume rate
//! ε̇_v = V̇/V = Σ_g w_g J_g tr L_g / V, consistent with F̄_g. One-point-per-Gauss-point
//! integration of a complete quadratic field is full integration: no hourglass modes.
//!
//! **Nodal pressure (P2/P1)**, optional ([`crate::solver::Tet10Formulation`]): J̄ at Gauss
//! point g is Σ_i L_i(ξ_g) J_i, J_i the volume ratio of the element's corner node i
//! averaged over the quadratic elements of the same material there (the solver's slots,
//! from [`corner_volumes`] and [`Reference::corner_weights`]); `element_forces` takes these
//! corner values and applies the same formula with J̄_g in place of J̄. A constant element
//! pressure gives a straight element's corners no force (∫ ∇N_corner dV = 0); the linear
//! one does, and it carries a linear (hydrostatic) pressure exactly.
//!
//! **Limit under inertial loads (P2/P0 and P2/P1).** The HRZ masses below make the
//! inertia of a uniformly accelerated element m/36 per corner and 4m/27 per mid-edge node,
//! whereas the load that a pressure gradient balances is the consistent one, −m/20 and
//! m/5. About a third of the inertial load is therefore carried by the shear stiffness, on
//! a time scale h/sqrt(G/ρ): in near-incompressible brain tissue (G ≈ kPa) the pressure
//! gradient of an accelerated region builds up over about a millisecond and rings, where
//! linear tetrahedra and hexahedra follow within the acoustic transit
//! (tests/solver_fluid_sphere.rs prints the histories). Settled, both carry ρ a. The
//! solver's default formulation is therefore the composite element on the same nodes
//! ([`super::tet10_composite`]), whose row-sum mass is the consistent load.
//!
//! **HRZ lumped mass** (Hinton, Rock & Zienkiewicz 1976). m_I = m M_II / Σ_J M_JJ with the
//! consistent diagonal M_II = ∫ ρ N_I² dV and m = ρ V0. With
//! ∫ L_i^a L_j^b dV = a! b! 3! V / (a + b + 3)! on a straight tetrahedron:
//! corner ∫ L²(2L − 1)² = 4∫L⁴ − 4∫L³ + ∫L² = V (4/35 − 4/20 + 1/10) = V/70, mid-edge
//! ∫ 16 L_a² L_b² = 16 · 24 V/5040 = 8V/105. Σ_J M_JJ = ρV (4/70 + 48/105) = ρV · 36/70, so
//! the **corner gets m/36 and each mid-edge node 4m/27** (4/36 + 6 · 4/27 = 1, all > 0).
//! (Corner m/32, mid 7m/48, sometimes quoted, is not the HRZ lumping: it does not follow from
//! the diagonal above.) A curved element (mid-edge nodes off the midpoints) is lumped by the
//! same rule with M_II integrated by a collapsed 5×5×5 Gauss rule (exact for straight and
//! quadratic maps up to degree 9 per direction).
//!
//! **Stable step (provable bound).** At rest, with the isotropic moduli K (bulk) and μ
//! (shear), the element stiffness of the mixed form is
//! K_e = Σ_g V_g Bᵀ 2μ P_dev B + K V β βᵀ (β = ∂V/∂u / V, 30 entries
//! β_I = (1/V) Σ_g V_g b_Ig, V_g = w_g J_g, V = Σ_g V_g). By Weyl's inequality
//! λ_max(M⁻¹K_e) ≤ λ_vol + λ_dev with the rank-one part exactly
//! λ_vol = K V Σ_I |β_I|²/m_I, and, since |dev sym ∇u|² ≤ |∇u|²,
//! λ_dev ≤ 2μ λ_max(M^{−½} Ĝ M^{−½}), Ĝ_IJ = Σ_g V_g b_Ig · b_Jg (10 × 10), bounded by the
//! smaller of its trace and its largest Gershgorin row sum. The step Δt_e = 2/sqrt(λ_vol +
//! λ_dev) is then ≤ the element's critical step 2/ω_max (the assembled lumped system's
//! ω_max is at most the largest element one; checked against the exact 30 × 30 eigenvalue
//! in the tests: bound/exact 1.0001 near-incompressible, up to 2.1 for ν ≈ 0.3). On a
//! deformed element the same bound is evaluated on the current geometry (current b_Ig, V_g)
//! and multiplied by V0/V, i.e. with the reference stiffness scale ρ0c0² per current volume
//! (geometric stiffness neglected), as the tet4 and hex8 steps use current lengths over
//! the initial wave speed: a uniform compression to half the length in x halves the
//! near-incompressible step. The solver takes K = ρc² − 4μ/3 from the material's wave
//! speed c (= K for isotropic models) and μ its initial shear modulus.
//!
//! **Faces.** Local face k of the element is [`crate::mesh::TET4_FACES`]`[k]` (corners a, b, c,
//! outward) plus its mid-edge nodes (a,b), (b,c), (c,a): [`face_nodes`]. A pressure p on the
//! 6-node face gives the consistent nodal forces f_I = −p ∫ N_I n dA
//! ([`face_pressure_forces`], 6-point degree-4 Dunavant rule, exact for straight and
//! quadratic faces); on a flat straight face corners get 0 and mid-edge nodes A/3 each.

use nalgebra::Matrix3;

pub use crate::mesh::TET10_EDGES;
use crate::mesh::TET4_FACES;

/// Barycentric coordinate a = (5 + 3√5)/20 of the 4-point rule.
pub const GAUSS_A: f64 = 0.585_410_196_624_968_5;
/// Barycentric coordinate b = (5 − √5)/20 of the 4-point rule.
pub const GAUSS_B: f64 = 0.138_196_601_125_010_5;

/// The 4 Gauss points (barycentric L0..L3) of the degree-2 rule; weight 1/24 each.
pub const GAUSS_POINTS: [[f64; 4]; 4] = [
    [GAUSS_A, GAUSS_B, GAUSS_B, GAUSS_B],
    [GAUSS_B, GAUSS_A, GAUSS_B, GAUSS_B],
    [GAUSS_B, GAUSS_B, GAUSS_A, GAUSS_B],
    [GAUSS_B, GAUSS_B, GAUSS_B, GAUSS_A],
];

/// HRZ mass fraction of a corner node of a straight tet10: 1/36 (module doc).
pub const CORNER_MASS_FRACTION: f64 = 1.0 / 36.0;
/// HRZ mass fraction of a mid-edge node of a straight tet10: 4/27 (module doc).
pub const MIDSIDE_MASS_FRACTION: f64 = 4.0 / 27.0;

/// P2 shape functions N_I (dimensionless) at barycentric `l` (module doc).
pub fn shape_functions(l: [f64; 4]) -> [f64; 10] {
    let mut n = [0.0; 10];
    for i in 0..4 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
    }
    for (k, e) in TET10_EDGES.iter().enumerate() {
        n[4 + k] = 4.0 * l[e[0]] * l[e[1]];
    }
    n
}

/// Natural derivatives ∂N_I/∂(ξ, η, ζ) at barycentric `l` (ξ = L1, η = L2, ζ = L3).
pub fn shape_derivatives(l: [f64; 4]) -> [[f64; 3]; 10] {
    // dl[I][j] = ∂N_I/∂L_j; then ∂N/∂ξ_k = ∂N/∂L_k − ∂N/∂L_0.
    let mut dl = [[0.0; 4]; 10];
    for i in 0..4 {
        dl[i][i] = 4.0 * l[i] - 1.0;
    }
    for (k, e) in TET10_EDGES.iter().enumerate() {
        dl[4 + k][e[0]] = 4.0 * l[e[1]];
        dl[4 + k][e[1]] = 4.0 * l[e[0]];
    }
    dl.map(|d| [d[1] - d[0], d[2] - d[0], d[3] - d[0]])
}

/// Jacobian J = Σ_I x_I ⊗ ∂N_I/∂ξ of the map at barycentric `l`.
fn jacobian(x: &[[f64; 3]; 10], dn: &[[f64; 3]; 10]) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for (xi, di) in x.iter().zip(dn) {
        for r in 0..3 {
            for k in 0..3 {
                j[(r, k)] += xi[r] * di[k];
            }
        }
    }
    j
}

/// Spatial gradients ∇N_I (1/m) and det J of the element `x` (m) at barycentric `l`;
/// `None` when det J ≤ 0 or not finite.
pub fn gradients(x: &[[f64; 3]; 10], l: [f64; 4]) -> Option<([[f64; 3]; 10], f64)> {
    let dn = shape_derivatives(l);
    let j = jacobian(x, &dn);
    let det = j.determinant();
    if !(det > 0.0 && det.is_finite()) {
        return None;
    }
    let inv = j.try_inverse()?;
    let g = dn.map(|d| {
        std::array::from_fn(|c| d[0] * inv[(0, c)] + d[1] * inv[(1, c)] + d[2] * inv[(2, c)])
    });
    Some((g, det))
}

/// Reference data of one element: gradients B0_Ig (1/m) and weights w_g = det J0/24 (m³)
/// at the 4 Gauss points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// `b0[g][I]`: gradient of N_I at Gauss point g (1/m).
    pub b0: [[[f64; 3]; 10]; 4],
    /// Gauss weights w_g (m³); V0 = Σ w_g.
    pub w0: [f64; 4],
}

impl Reference {
    /// The reference data of the element with nodes `x` (m); `Err(g)` names the first
    /// Gauss point whose det J0 is ≤ 0 or not finite (inverted, degenerate or wrongly
    /// ordered element).
    pub fn new(x: &[[f64; 3]; 10]) -> Result<Self, usize> {
        let mut b0 = [[[0.0; 3]; 10]; 4];
        let mut w0 = [0.0; 4];
        for (g, l) in GAUSS_POINTS.iter().enumerate() {
            let (b, det) = gradients(x, *l).ok_or(g)?;
            b0[g] = b;
            w0[g] = det / 24.0;
        }
        Ok(Self { b0, w0 })
    }

    /// Reference volume V0 = Σ_g w_g (m³).
    pub fn volume(&self) -> f64 {
        self.w0.iter().sum()
    }

    /// Reference volume shares of the corners, W_i = Σ_g w_g L_i(ξ_g) (m³): the weights
    /// of the P2/P1 nodal volume ratio ([`corner_volumes`]); V0/4 each on a straight
    /// element.
    pub fn corner_weights(&self) -> [f64; 4] {
        std::array::from_fn(|i| (0..4).map(|g| self.w0[g] * GAUSS_POINTS[g][i]).sum())
    }
}

/// Deformation gradient F = I + Σ_I u_I ⊗ B0_I at one Gauss point with reference gradients
/// `b0` (1/m) and nodal displacements `ue` (m).
#[inline]
fn deformation_gradient(b0: &[[f64; 3]; 10], ue: &[[f64; 3]; 10]) -> Matrix3<f64> {
    let mut f = Matrix3::<f64>::identity();
    for i in 0..10 {
        for rr in 0..3 {
            for c in 0..3 {
                f[(rr, c)] += ue[i][rr] * b0[i][c];
            }
        }
    }
    f
}

/// Whether the mid-edge nodes of `x` lie at their edge midpoints within 1e-9 of the
/// longest edge (a straight, affine element).
pub fn is_straight(x: &[[f64; 3]; 10]) -> bool {
    let mut h: f64 = 0.0;
    let mut dev: f64 = 0.0;
    for (k, e) in TET10_EDGES.iter().enumerate() {
        let (a, b) = (x[e[0]], x[e[1]]);
        let mut l2 = 0.0;
        let mut d2 = 0.0;
        for c in 0..3 {
            l2 += (b[c] - a[c]) * (b[c] - a[c]);
            let m = 0.5 * (a[c] + b[c]);
            d2 += (x[4 + k][c] - m) * (x[4 + k][c] - m);
        }
        h = h.max(l2.sqrt());
        dev = dev.max(d2.sqrt());
    }
    dev <= 1e-9 * h
}

/// HRZ lumped-mass fractions m_I/m of the element `x` (module doc): [1/36 ×4, 4/27 ×6] for a
/// straight element, else from M_II = ∫ N_I² dV by a collapsed 5×5×5 Gauss rule. Σ = 1.
pub fn mass_fractions(x: &[[f64; 3]; 10]) -> [f64; 10] {
    let mut out = [MIDSIDE_MASS_FRACTION; 10];
    if is_straight(x) {
        out[..4].fill(CORNER_MASS_FRACTION);
        return out;
    }
    // Gauss–Legendre on [0, 1], 5 points.
    const GP: [f64; 5] = [
        0.046_910_077_030_668,
        0.230_765_344_947_158_5,
        0.5,
        0.769_234_655_052_841_5,
        0.953_089_922_969_332,
    ];
    const GW: [f64; 5] = [
        0.118_463_442_528_094_5,
        0.239_314_335_249_683_2,
        0.284_444_444_444_444_4,
        0.239_314_335_249_683_2,
        0.118_463_442_528_094_5,
    ];
    let mut diag = [0.0; 10];
    for (iu, &u) in GP.iter().enumerate() {
        for (iv, &v) in GP.iter().enumerate() {
            for (iw, &w) in GP.iter().enumerate() {
                // Duffy: ξ = u, η = v(1 − u), ζ = w(1 − u)(1 − v); dξdηdζ = (1−u)²(1−v).
                let (xi, eta, zeta) = (u, v * (1.0 - u), w * (1.0 - u) * (1.0 - v));
                let l = [1.0 - xi - eta - zeta, xi, eta, zeta];
                let dn = shape_derivatives(l);
                let det = jacobian(x, &dn).determinant().abs();
                let wt = GW[iu] * GW[iv] * GW[iw] * (1.0 - u) * (1.0 - u) * (1.0 - v) * det;
                let n = shape_functions(l);
                for i in 0..10 {
                    diag[i] += wt * n[i] * n[i];
                }
            }
        }
    }
    let s: f64 = diag.iter().sum();
    for i in 0..10 {
        out[i] = diag[i] / s;
    }
    out
}

/// Upper bound (1/s²) of the largest eigenvalue of M⁻¹K_e of the linearised mixed element
/// (module doc): λ_vol + λ_dev from the current gradients `b[g][I]` (1/m), the current
/// Gauss volumes `vg[g]` = w_g J_g (m³), the reference volume `v0` (m³), the element's
/// lumped masses `m` (kg), and the moduli `bulk` K and `shear` μ (Pa). With `nodal`
/// (P2/P1 nodal pressure) λ_vol is that of the fully integrated volumetric stiffness,
/// K λ_max(A), A_gh = sqrt(V_g V_h) Σ_I b_Ig · b_Ih / m_I (4 × 4), which bounds the
/// assembled nodal-pressure stiffness (module doc) and is ≥ the P2/P0 rank-one value.
pub fn eigenvalue_bound(
    b: &[[[f64; 3]; 10]; 4],
    vg: &[f64; 4],
    v0: f64,
    m: &[f64; 10],
    bulk: f64,
    shear: f64,
    nodal: bool,
) -> f64 {
    let vol: f64 = vg.iter().sum();
    let lam_vol = if nodal {
        let a = nalgebra::Matrix4::from_fn(|g, h| {
            let mut s = 0.0;
            for i in 0..10 {
                s += (b[g][i][0] * b[h][i][0] + b[g][i][1] * b[h][i][1] + b[g][i][2] * b[h][i][2])
                    / m[i];
            }
            s * (vg[g] * vg[h]).sqrt()
        });
        let top = a.symmetric_eigenvalues().max();
        bulk.max(0.0) * top
    } else {
        // β_I = (1/V) Σ_g V_g b_Ig = ∂V/∂x_I / V.
        let mut lam = 0.0;
        for i in 0..10 {
            let mut beta = [0.0; 3];
            for g in 0..4 {
                for c in 0..3 {
                    beta[c] += vg[g] * b[g][i][c];
                }
            }
            let b2 = (beta[0] * beta[0] + beta[1] * beta[1] + beta[2] * beta[2]) / (vol * vol);
            lam += b2 / m[i];
        }
        lam * bulk.max(0.0) * vol
    };
    // Ĝ_IJ = Σ_g V_g b_Ig · b_Jg, scaled by 1/sqrt(m_I m_J).
    let mut gmat = [[0.0; 10]; 10];
    for i in 0..10 {
        for j in i..10 {
            let mut s = 0.0;
            for g in 0..4 {
                s += vg[g]
                    * (b[g][i][0] * b[g][j][0] + b[g][i][1] * b[g][j][1] + b[g][i][2] * b[g][j][2]);
            }
            let s = s / (m[i] * m[j]).sqrt();
            gmat[i][j] = s;
            gmat[j][i] = s;
        }
    }
    let trace: f64 = (0..10).map(|i| gmat[i][i]).sum();
    let gersh = gmat
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    (lam_vol + 2.0 * shear.max(0.0) * trace.min(gersh)) * (v0 / vol)
}

/// Local node indices of the 6-node face `face` (0..4) of a tet10: the corners
/// [`crate::mesh::TET4_FACES`]`[face]` (a, b, c, outward by the right-hand rule), then the
/// mid-edge nodes of (a, b), (b, c), (c, a).
pub fn face_nodes(face: usize) -> [usize; 6] {
    let f = TET4_FACES[face];
    let mid = |a: usize, b: usize| {
        4 + TET10_EDGES
            .iter()
            .position(|e| (e[0] == a && e[1] == b) || (e[0] == b && e[1] == a))
            .expect("every face edge is an element edge")
    };
    [
        f[0],
        f[1],
        f[2],
        mid(f[0], f[1]),
        mid(f[1], f[2]),
        mid(f[2], f[0]),
    ]
}

/// The consistent nodal forces f_I = −p ∫ N_I n dA (N per Pa of pressure, i.e. multiply by
/// p) of a 6-node triangular face with nodes `x` in [`face_nodes`] order (m), n its normal
/// by the right-hand rule of the corners (outward for element faces): a compressive
/// pressure p > 0 pushes inward. Flat straight face: corners 0, mid-edge nodes −A n/3.
pub fn face_pressure_forces(x: &[[f64; 3]; 6]) -> [[f64; 3]; 6] {
    // Dunavant degree 4, 6 points (s, t) with weights (sum 1; times the area 1/2).
    const A1: f64 = 0.445_948_490_915_965;
    const W1: f64 = 0.223_381_589_678_011;
    const A2: f64 = 0.091_576_213_509_771;
    const W2: f64 = 0.109_951_743_655_322;
    let pts = [
        (A1, A1, W1),
        (1.0 - 2.0 * A1, A1, W1),
        (A1, 1.0 - 2.0 * A1, W1),
        (A2, A2, W2),
        (1.0 - 2.0 * A2, A2, W2),
        (A2, 1.0 - 2.0 * A2, W2),
    ];
    let mut f = [[0.0; 3]; 6];
    for &(s, t, w) in &pts {
        let l = [1.0 - s - t, s, t];
        // Quadratic triangle: corners L_i(2L_i − 1), mids 4 L_a L_b over (0,1), (1,2), (2,0).
        let n = [
            l[0] * (2.0 * l[0] - 1.0),
            l[1] * (2.0 * l[1] - 1.0),
            l[2] * (2.0 * l[2] - 1.0),
            4.0 * l[0] * l[1],
            4.0 * l[1] * l[2],
            4.0 * l[2] * l[0],
        ];
        // ∂N/∂s, ∂N/∂t (L1 = s, L2 = t, L0 = 1 − s − t).
        let ds = [
            -(4.0 * l[0] - 1.0),
            4.0 * l[1] - 1.0,
            0.0,
            4.0 * (l[0] - l[1]),
            4.0 * l[2],
            -4.0 * l[2],
        ];
        let dt = [
            -(4.0 * l[0] - 1.0),
            0.0,
            4.0 * l[2] - 1.0,
            -4.0 * l[1],
            4.0 * l[1],
            4.0 * (l[0] - l[2]),
        ];
        let mut xs = [0.0; 3];
        let mut xt = [0.0; 3];
        for i in 0..6 {
            for c in 0..3 {
                xs[c] += ds[i] * x[i][c];
                xt[c] += dt[i] * x[i][c];
            }
        }
        let cr = crate::geom::cross(xs, xt);
        for i in 0..6 {
            for c in 0..3 {
                f[i][c] -= 0.5 * w * n[i] * cr[c];
            }
        }
    }
    f
}

/// Result of one element evaluation ([`element_forces`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementEval {
    /// Smallest of J̄ and the Gauss-point J_g (≤ 0: inverted).
    pub jacobian: f64,
    /// Whether all forces are finite.
    pub finite: bool,
    /// Volume-averaged Cauchy stress Σ_g V_g σ̄_g / V (Pa, Sym6 order), bulk viscosity
    /// excluded.
    pub stress: crate::material::tensor::Sym6,
    /// Bulk-viscous dissipation of the step (J).
    pub bulk: f64,
}

/// The volume ratio J̄_g at which an element evaluates its Gauss points
/// (F̄_g = (J̄_g/J_g)^{1/3} F_g).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VolumeRatio<'a> {
    /// The element's V/V0 at every point (P2/P0).
    Element,
    /// The linear interpolation J̄_g = Σ_i L_i(ξ_g) J_i of the corner volume ratios J_i
    /// (P2/P1 nodal pressure).
    Corners(&'a [f64; 4]),
    /// Each point's own J_g: plain full integration, for a material that does not admit
    /// F-bar ([`crate::material::Solid::admits_f_bar`]).
    Own,
}

/// Nodal forces (N, into `out`, 10 blocks) of one element (module doc) from its reference
/// data `r` (V0 = `v0`), nodal displacements `ue` (m) and velocities `ve` (m/s), the
/// material `mat` with its step factors and the 4 point states, J̄ from `volume`
/// ([`VolumeRatio`]); `bulk(ε̇_v, V)` gives the
/// bulk-viscous pressure q (Pa) and dissipation (J) for the volume rate ε̇_v (1/s) and
/// volume V (m³). An inverted element (some J_g or J̄ ≤ 0) gets zero forces and leaves its
/// states untouched.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn element_forces<M, B>(
    r: &Reference,
    v0: f64,
    ue: &[[f64; 3]; 10],
    ve: &[[f64; 3]; 10],
    mat: &M,
    step: &crate::material::StepFactors,
    points: &mut [crate::material::PointState; 4],
    volume: VolumeRatio,
    bulk: B,
    out: &mut [[f64; 3]],
) -> ElementEval
where
    M: crate::material::SolidMaterial,
    B: Fn(f64, f64) -> (f64, f64),
{
    use crate::material::tensor::{from_sym6, to_sym6};
    let mut fg = [Matrix3::<f64>::identity(); 4];
    let mut jg = [0.0; 4];
    let mut jmin = f64::INFINITY;
    for g in 0..4 {
        let f = deformation_gradient(&r.b0[g], ue);
        jg[g] = f.determinant();
        jmin = jmin.min(jg[g]);
        fg[g] = f;
    }
    let vol: f64 = (0..4).map(|g| r.w0[g] * jg[g]).sum();
    // J̄ at each Gauss point: the element's V/V0 (P2/P0), or the linear interpolation of
    // the corner values (P2/P1, nodal pressure).
    let jbar: [f64; 4] = match volume {
        VolumeRatio::Element => [vol / v0; 4],
        VolumeRatio::Corners(c) => std::array::from_fn(|g| {
            let l = &GAUSS_POINTS[g];
            l[0] * c[0] + l[1] * c[1] + l[2] * c[2] + l[3] * c[3]
        }),
        VolumeRatio::Own => jg,
    };
    let own = matches!(volume, VolumeRatio::Own);
    let jm = jbar.iter().fold(jmin, |a, &b| a.min(b));
    if jm.is_nan() || jm <= 0.0 {
        out[..10].fill([0.0; 3]);
        return ElementEval {
            jacobian: jm,
            finite: true,
            stress: [0.0; 6],
            bulk: 0.0,
        };
    }
    // Current gradients b_Ig = F_g⁻ᵀ B0_Ig and velocity gradients.
    let mut bg = [[[0.0; 3]; 10]; 4];
    let mut lg = [Matrix3::<f64>::zeros(); 4];
    let mut rate = 0.0;
    for g in 0..4 {
        let inv = fg[g].try_inverse().unwrap_or_else(Matrix3::zeros);
        let b0 = &r.b0[g];
        for i in 0..10 {
            for c in 0..3 {
                bg[g][i][c] =
                    b0[i][0] * inv[(0, c)] + b0[i][1] * inv[(1, c)] + b0[i][2] * inv[(2, c)];
            }
        }
        let mut l = Matrix3::zeros();
        for i in 0..10 {
            for rr in 0..3 {
                for c in 0..3 {
                    l[(rr, c)] += ve[i][rr] * bg[g][i][c];
                }
            }
        }
        rate += r.w0[g] * jg[g] * l.trace();
        lg[g] = l;
    }
    rate /= vol;
    let (q, diss) = bulk(rate, vol);
    out[..10].fill([0.0; 3]);
    let mut avg = Matrix3::<f64>::zeros();
    for g in 0..4 {
        let (fbar, lbar) = if own {
            (fg[g], lg[g])
        } else {
            (
                fg[g] * super::kernel::cbrt(jbar[g] / jg[g]),
                lg[g] + Matrix3::identity() * ((rate - lg[g].trace()) / 3.0),
            )
        };
        let s6 = mat.cauchy_stress_sym6(&fbar, &lbar, step, &mut points[g]);
        let sig = from_sym6(&s6);
        let vg = r.w0[g] * jg[g];
        avg += sig * vg;
        let p = sig.trace() / 3.0;
        let dev = sig - Matrix3::identity() * p;
        let s = dev * (r.w0[g] * jbar[g]) + Matrix3::identity() * (vg * (p - q));
        for (i, o) in out[..10].iter_mut().enumerate() {
            let b = bg[g][i];
            for rr in 0..3 {
                o[rr] += s[(rr, 0)] * b[0] + s[(rr, 1)] * b[1] + s[(rr, 2)] * b[2];
            }
        }
    }
    let finite = out[..10]
        .iter()
        .all(|v| v[0].is_finite() && v[1].is_finite() && v[2].is_finite());
    ElementEval {
        jacobian: jm,
        finite,
        stress: to_sym6(&(avg / vol)),
        bulk: diss,
    }
}

/// Current volume shares of the 4 corners of an element (P2/P1 nodal pressure, module
/// doc): v_i = Σ_g w_g L_i(ξ_g) J_g (m³), L_i the corner's barycentric coordinate at Gauss
/// point g, J_g = det F_g; Σ_i v_i = V. At rest v_i = [`Reference::corner_weights`].
pub fn corner_volumes(r: &Reference, ue: &[[f64; 3]; 10]) -> [f64; 4] {
    let mut out = [0.0; 4];
    for ((b0, w), lg) in r.b0.iter().zip(&r.w0).zip(&GAUSS_POINTS) {
        let vg = w * deformation_gradient(b0, ue).determinant();
        for (o, l) in out.iter_mut().zip(lg) {
            *o += l * vg;
        }
    }
    out
}

/// Gradients `b[g][I]` (1/m) of the 10 nodes at the 4 Gauss points.
pub type GaussGradients = [[[f64; 3]; 10]; 4];

/// Current Gauss gradients `b[g][I]` (1/m) and Gauss volumes V_g = w_g J_g (m³) of an element
/// with reference data `r` and displacements `ue` (m); `None` when some J_g ≤ 0.
pub fn current_gradients(r: &Reference, ue: &[[f64; 3]; 10]) -> Option<(GaussGradients, [f64; 4])> {
    let mut bg = [[[0.0; 3]; 10]; 4];
    let mut vg = [0.0; 4];
    for g in 0..4 {
        let b0 = &r.b0[g];
        let f = deformation_gradient(b0, ue);
        let j = f.determinant();
        if !(j > 0.0 && j.is_finite()) {
            return None;
        }
        let inv = f.try_inverse()?;
        for i in 0..10 {
            for c in 0..3 {
                bg[g][i][c] =
                    b0[i][0] * inv[(0, c)] + b0[i][1] * inv[(1, c)] + b0[i][2] * inv[(2, c)];
            }
        }
        vg[g] = r.w0[g] * j;
    }
    Some((bg, vg))
}

#[cfg(test)]
// Index loops mirror the tensor notation of the checks.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, SymmetricEigen};

    /// A tetrahedron's 10 nodes with straight edges (mid nodes at the midpoints).
    pub(crate) fn straight(c: [[f64; 3]; 4]) -> [[f64; 3]; 10] {
        let mut x = [[0.0; 3]; 10];
        x[..4].copy_from_slice(&c);
        for (k, e) in TET10_EDGES.iter().enumerate() {
            x[4 + k] = std::array::from_fn(|i| 0.5 * (c[e[0]][i] + c[e[1]][i]));
        }
        x
    }

    fn shapes() -> Vec<[[f64; 3]; 10]> {
        vec![
            straight([
                [0.0, 0.0, 0.0],
                [1e-3, 0.0, 0.0],
                [0.0, 1e-3, 0.0],
                [0.0, 0.0, 1e-3],
            ]),
            straight([
                [0.1, 0.2, -0.1],
                [1.3, 0.1, 0.2],
                [0.2, 1.1, 0.05],
                [0.3, 0.4, 0.9],
            ]),
            // A flat sliver.
            straight([
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.5, 0.9, 0.0],
                [0.5, 0.3, 0.15],
            ]),
            // Regular.
            straight([
                [1.0, 1.0, 1.0],
                [-1.0, 1.0, -1.0],
                [1.0, -1.0, -1.0],
                [-1.0, -1.0, 1.0],
            ]),
        ]
    }

    #[test]
    fn shape_functions_are_a_partition_of_unity_and_interpolate() {
        // Kronecker property at the nodes (barycentric of corners and midpoints).
        let mut nodes_l = vec![];
        for i in 0..4 {
            let mut l = [0.0; 4];
            l[i] = 1.0;
            nodes_l.push(l);
        }
        for e in TET10_EDGES {
            let mut l = [0.0; 4];
            l[e[0]] = 0.5;
            l[e[1]] = 0.5;
            nodes_l.push(l);
        }
        for (j, l) in nodes_l.iter().enumerate() {
            let n = shape_functions(*l);
            for i in 0..10 {
                assert!((n[i] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        let l = [0.1, 0.2, 0.3, 0.4];
        assert!((shape_functions(l).iter().sum::<f64>() - 1.0).abs() < 1e-15);
        let d = shape_derivatives(l);
        for k in 0..3 {
            assert!(d.iter().map(|di| di[k]).sum::<f64>().abs() < 1e-14);
        }
        // Derivatives against central differences (ξ_k moves L_k and L_0).
        let h = 1e-6;
        for k in 0..3 {
            let mut lp = l;
            let mut lm = l;
            lp[k + 1] += h;
            lp[0] -= h;
            lm[k + 1] -= h;
            lm[0] += h;
            let (np, nm) = (shape_functions(lp), shape_functions(lm));
            for i in 0..10 {
                assert!(((np[i] - nm[i]) / (2.0 * h) - d[i][k]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn gauss_rule_is_exact_for_quadratics() {
        // ∫ L_i L_j dV over the unit tet: (1 + δ_ij)/120 (V = 1/6).
        for i in 0..4 {
            for j in 0..4 {
                let s: f64 = GAUSS_POINTS.iter().map(|l| l[i] * l[j] / 24.0).sum();
                let want = if i == j { 2.0 / 120.0 } else { 1.0 / 120.0 };
                assert!((s - want).abs() < 1e-15, "{i}{j}: {s}");
            }
        }
    }

    #[test]
    fn reference_volume_and_gradients_reproduce_quadratic_fields() {
        for x in shapes() {
            let r = Reference::new(&x).unwrap();
            let corners: [[f64; 3]; 4] = std::array::from_fn(|i| x[i]);
            let v4 = super::super::tet4::volume_derivatives(&corners).1;
            assert!(
                (r.volume() - v4).abs() < 1e-13 * v4.abs().max(1e-30),
                "{}",
                r.volume()
            );
            // u = quadratic field; its gradient at the Gauss points is exact.
            let field = |p: [f64; 3]| {
                [
                    0.1 * p[0] * p[0] - 0.2 * p[1] * p[2] + 0.03 * p[0],
                    0.05 * p[1] * p[1] + 0.3 * p[0] * p[2],
                    -0.07 * p[2] * p[2] + 0.11 * p[0] * p[1] - 0.02 * p[2],
                ]
            };
            let grad = |p: [f64; 3]| {
                [
                    [0.2 * p[0] + 0.03, -0.2 * p[2], -0.2 * p[1]],
                    [0.3 * p[2], 0.1 * p[1], 0.3 * p[0]],
                    [0.11 * p[1], 0.11 * p[0], -0.14 * p[2] - 0.02],
                ]
            };
            let u: [[f64; 3]; 10] = x.map(field);
            for (g, l) in GAUSS_POINTS.iter().enumerate() {
                let n = shape_functions(*l);
                let mut p = [0.0; 3];
                for i in 0..10 {
                    for c in 0..3 {
                        p[c] += n[i] * x[i][c];
                    }
                }
                let want = grad(p);
                for rr in 0..3 {
                    for c in 0..3 {
                        let h: f64 = (0..10).map(|i| u[i][rr] * r.b0[g][i][c]).sum();
                        assert!((h - want[rr][c]).abs() < 1e-10, "{g} {rr}{c}: {h}");
                    }
                }
            }
        }
    }

    #[test]
    fn hrz_masses_sum_to_one_and_are_positive() {
        let x = shapes()[1];
        let f = mass_fractions(&x);
        for i in 0..4 {
            assert!((f[i] - 1.0 / 36.0).abs() < 1e-15);
        }
        for i in 4..10 {
            assert!((f[i] - 4.0 / 27.0).abs() < 1e-15);
        }
        assert!((f.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // The quadrature path on a straight element (nudged just past the tolerance)
        // reproduces the closed form; a curved one stays positive and sums to 1.
        let mut xn = x;
        xn[4][0] += 1e-8;
        let g = mass_fractions(&xn);
        for i in 0..10 {
            assert!((g[i] - f[i]).abs() < 1e-7, "{i}: {} vs {}", g[i], f[i]);
        }
        let mut xc = x;
        xc[5][1] += 0.08;
        xc[9][2] -= 0.05;
        let h = mass_fractions(&xc);
        assert!(h.iter().all(|&v| v > 0.0));
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    }

    /// Largest eigenvalue of M⁻¹K of the linearised mixed element at rest (30×30).
    fn exact_eigenvalue(x: &[[f64; 3]; 10], rho: f64, bulk: f64, shear: f64) -> f64 {
        let r = Reference::new(x).unwrap();
        let v0 = r.volume();
        let mf = mass_fractions(x);
        let m: Vec<f64> = mf.iter().map(|f| f * rho * v0).collect();
        let mut k = DMatrix::<f64>::zeros(30, 30);
        // Deviatoric: Σ_g w 2μ dev(sym ∇u) : dev(sym ∇v).
        for g in 0..4 {
            let b = &r.b0[g];
            for i in 0..10 {
                for a in 0..3 {
                    // strain of unit u_{i,a}: ε = sym(e_a ⊗ b_i)
                    let ea = |bb: &[f64; 3], aa: usize| {
                        let mut e = [[0.0; 3]; 3];
                        for c in 0..3 {
                            e[aa][c] += 0.5 * bb[c];
                            e[c][aa] += 0.5 * bb[c];
                        }
                        let tr = e[0][0] + e[1][1] + e[2][2];
                        for c in 0..3 {
                            e[c][c] -= tr / 3.0;
                        }
                        e
                    };
                    let e1 = ea(&b[i], a);
                    for j in 0..10 {
                        for bb in 0..3 {
                            let e2 = ea(&b[j], bb);
                            let mut s = 0.0;
                            for p in 0..3 {
                                for q in 0..3 {
                                    s += e1[p][q] * e2[p][q];
                                }
                            }
                            k[(3 * i + a, 3 * j + bb)] += r.w0[g] * 2.0 * shear * s;
                        }
                    }
                }
            }
        }
        let mut beta = [[0.0; 3]; 10];
        for g in 0..4 {
            for i in 0..10 {
                for c in 0..3 {
                    beta[i][c] += r.w0[g] * r.b0[g][i][c] / v0;
                }
            }
        }
        for i in 0..30 {
            for j in 0..30 {
                k[(i, j)] += bulk * v0 * beta[i / 3][i % 3] * beta[j / 3][j % 3];
                k[(i, j)] /= (m[i / 3] * m[j / 3]).sqrt();
            }
        }
        SymmetricEigen::new(k).eigenvalues.max()
    }

    #[test]
    fn eigenvalue_bound_is_above_the_element_eigenvalue() {
        let rho = 1040.0;
        let mut worst: f64 = 0.0;
        let mut best = f64::INFINITY;
        for (bulk, shear) in [(2.19e9, 8.4e4), (1.0e9, 0.46e9), (5e9, 3e9)] {
            for x in shapes() {
                let r = Reference::new(&x).unwrap();
                let v0 = r.volume();
                let m = mass_fractions(&x).map(|f| f * rho * v0);
                let bound = eigenvalue_bound(&r.b0, &r.w0, v0, &m, bulk, shear, false);
                let exact = exact_eigenvalue(&x, rho, bulk, shear);
                let ratio = bound / exact;
                assert!(ratio >= 1.0 - 1e-12, "bound {bound} below {exact}");
                worst = worst.max(ratio);
                best = best.min(ratio);
            }
        }
        eprintln!("eigenvalue bound / exact: {best:.4} … {worst:.4}");
        // Near-incompressible: the bound is tight (the rank-one volume part dominates).
        assert!(best < 1.01, "{best}");
        assert!(worst < 3.0, "{worst}");
    }

    /// The nodal-pressure bound (fully integrated volume stiffness) is at least the P2/P0
    /// one and above the exact eigenvalue of the fully integrated linear element, whose
    /// stiffness Σ_g V_g Bᵀ (λ 1⊗1 + 2μ I) B bounds the nodal one (30 × 30, lumped masses).
    #[test]
    fn nodal_bound_is_above_the_fully_integrated_eigenvalue() {
        let rho = 1040.0;
        for (bulk, shear) in [(2.19e9, 8.4e4), (1.0e9, 0.46e9)] {
            for x in shapes() {
                let r = Reference::new(&x).unwrap();
                let v0 = r.volume();
                let m = mass_fractions(&x).map(|f| f * rho * v0);
                let p0 = eigenvalue_bound(&r.b0, &r.w0, v0, &m, bulk, shear, false);
                let p1 = eigenvalue_bound(&r.b0, &r.w0, v0, &m, bulk, shear, true);
                assert!(p1 >= p0 * (1.0 - 1e-12), "{p1} < {p0}");
                // Exact: K_e = Σ_g V_g [μ (b·b I + b ⊗ b) − 2μ/3 b ⊗ b + K b ⊗ b] blocks.
                let mut k = DMatrix::<f64>::zeros(30, 30);
                for g in 0..4 {
                    let (b, w) = (&r.b0[g], r.w0[g]);
                    for i in 0..10 {
                        for j in 0..10 {
                            let bb: f64 = (0..3).map(|c| b[i][c] * b[j][c]).sum();
                            for a in 0..3 {
                                for c in 0..3 {
                                    let d = if a == c { shear * bb } else { 0.0 };
                                    let lam = bulk - 2.0 * shear / 3.0;
                                    k[(3 * i + a, 3 * j + c)] += w
                                        * (d + lam * b[i][a] * b[j][c] + shear * b[i][c] * b[j][a]);
                                }
                            }
                        }
                    }
                }
                let mut sk = k.clone();
                for i in 0..30 {
                    for j in 0..30 {
                        sk[(i, j)] = k[(i, j)] / (m[i / 3] * m[j / 3]).sqrt();
                    }
                }
                let exact = SymmetricEigen::new(sk).eigenvalues.max();
                assert!(p1 >= exact * (1.0 - 1e-9), "nodal bound {p1} below {exact}");
            }
        }
    }

    /// Corner weights are V0/4 on a straight element and sum to V0; under a uniform
    /// dilatation F = (1 + ε) I the corner volumes are J W_i, J = (1 + ε)³.
    #[test]
    fn corner_volumes_of_a_uniform_dilatation() {
        for x in shapes() {
            let r = Reference::new(&x).unwrap();
            let v0 = r.volume();
            let w = r.corner_weights();
            for wi in w {
                assert!((wi - v0 / 4.0).abs() < 1e-12 * v0, "{w:?} vs {v0}");
            }
            let eps = 0.01;
            let ue: [[f64; 3]; 10] = x.map(|p| p.map(|c| eps * c));
            let v = corner_volumes(&r, &ue);
            let j = (1.0 + eps).powi(3);
            for (vi, wi) in v.iter().zip(&w) {
                assert!((vi - j * wi).abs() < 1e-12 * v0, "{v:?}");
            }
        }
    }

    #[test]
    fn flat_face_pressure_goes_to_the_mid_nodes() {
        let x = straight([
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.3, 0.2, 1.0],
        ]);
        // Face 0 = corners 0, 2, 1: outward normal −z, area 1.
        let fl = face_nodes(0);
        assert_eq!(fl, [0, 2, 1, 6, 5, 4]);
        let xf: [[f64; 3]; 6] = fl.map(|i| x[i]);
        let f = face_pressure_forces(&xf);
        for i in 0..3 {
            for c in 0..3 {
                assert!(f[i][c].abs() < 1e-14);
            }
        }
        for i in 3..6 {
            // −p ∫ N n dA with n = −z: +z, A/3 each.
            assert!((f[i][2] - 1.0 / 3.0).abs() < 1e-14, "{:?}", f[i]);
            assert!(f[i][0].abs() < 1e-14 && f[i][1].abs() < 1e-14);
        }
        // Every face of a closed element: total force of a uniform pressure is zero.
        let mut tot = [0.0; 3];
        for k in 0..4 {
            let xf: [[f64; 3]; 6] = face_nodes(k).map(|i| x[i]);
            for v in face_pressure_forces(&xf) {
                for c in 0..3 {
                    tot[c] += v[c];
                }
            }
        }
        assert!(tot.iter().all(|t| t.abs() < 1e-13), "{tot:?}");
    }
}
