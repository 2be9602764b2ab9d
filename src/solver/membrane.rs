//! Membrane shells (3-node triangles and 4-node quadrilaterals) for the dura mater, falx,
//! tentorium, sclera and vessel walls: plane-stress membranes on the solid nodes, with no
//! bending stiffness.
//!
//! **Kinematics** (isoparametric, total reference frames). At an integration point with
//! shape functions N_I(ξ1, ξ2) the covariant tangents are G_α = Σ_I ∂N_I/∂ξ_α X_I
//! (reference) and g_α = Σ_I ∂N_I/∂ξ_α x_I (current). Each point has an orthonormal
//! reference frame E1 = G1/|G1|, E2 = N × E1 (N = G1×G2/|G1×G2|) and a current one
//! e1 = g1/|g1|, e2 = n × e1; with the 2×2 matrices A0_{aα} = E_a·G_α and
//! A_{aα} = e_a·g_α the in-plane deformation gradient in these frames is F = A A0⁻¹
//! (current frame over reference frame). Its axis 1 (E1, the direction of the first edge
//! 0→1 for a triangle, of ∂X/∂ξ1 for a quad) is the local material axis 1 of the HGO
//! membrane (with the library's κ = 0.3333 the fibres are almost isotropically dispersed, so
//! this choice matters little); the Ogden membrane is isotropic and needs no axis.
//!
//! **Stress and forces.** The material ([`MembraneMaterial::membrane_stress`]) gives the
//! in-plane Cauchy stress σ_ab (Pa) in the current frame and the thickness stretch λ3 from
//! σ33 = 0, so the current thickness is t = λ3 t0. The internal power
//! ∫ t σ : ∇_s v da (current area a) gives the nodal forces (N)
//! f_I = Σ_p w_p det A_p t_p Σ_a e_a (σ A⁻ᵀ ∂N_I/∂ξ)_a, where A⁻ᵀ ∂N_I/∂ξ are the
//! components of the surface gradient ∇_s N_I in (e1, e2) and w_p det A_p the current area
//! of the point. Since σ33 = 0 the thickness change does no work, so for a hyperelastic
//! membrane these forces are the exact derivative of the stored energy and the energy
//! balance of the explicit integrator closes. Rigid rotations leave F (and σ) unchanged.
//!
//! **Integration.** Triangle: constant strain, one point at the centroid (weight 1/2 on
//! the unit triangle). Quad: bilinear, **full 2×2 Gauss** integration (points ±1/√3,
//! weights 1). A membrane has no bending, so the shear locking of fully integrated
//! bilinear elements does not arise; the thickness absorbs the volume change under plane
//! stress, so there is no volumetric locking either; and the fully integrated quad has no
//! zero-energy (hourglass) modes, so no hourglass control, hourglass energy or tuning
//! coefficient is needed. The cost (four material evaluations per quad) is small next to
//! the solids: the head has a few shells per hundred solid elements.
//!
//! **Mass and stable step.** Lumped mass m_I = ρ t0 ∫ N_I dA (ρ t0 A0 / 3 per node of a
//! triangle, ρ t0 A0 / 4 per node of a parallelogram). Stable step Δt = L / c with the
//! in-plane dilatational (plane-stress P-wave) speed c = sqrt(E/((1 − ν²) ρ))
//! ([`MembraneMaterial::wave_speed`]) and L the smallest altitude: of the triangle
//! (2A / longest edge), or, for a quad, the smallest altitude of its four corner triangles
//! (h/√2 for a square of side h; conservative). Mass scaling treats a shell like a solid
//! element: its density is raised by (Δt*/(s Δt))² where it is below the target.
//!
//! **State.** The library's membrane materials (Ogden, HGO) are hyperelastic with no
//! Prony terms (no viscous history to keep). The per-shell state is the thickness stretch
//! λ3 at each integration point ([`super::SolverState::shell_thickness_stretch`], serde):
//! the current thickness t = λ3 t0, and the start of the next step's plane-stress solve
//! of the Ogden membrane (Newton from the previous λ3 converges in one or two iterations,
//! against about eight from the incompressible guess), so a snapshot carries it and a
//! resumed run is bit-identical. Bulk viscosity does not act on shells.
//!
//! **Failure.** A point whose current area element, oriented by the shell's current centre
//! normal, is ≤ 0 (a collapsed triangle, a folded quad), a material failure (the thickness
//! solve does not converge) or non-finite forces mark the shell; the solver's check returns
//! [`super::SolverError::InvertedShell`] or [`super::SolverError::NonFiniteShell`] naming
//! the shell, its structure and the time.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::error::{invalid, SolverError};
use crate::material::tensor::{to_sym6, Sym6};
use crate::material::{Membrane, MembraneMaterial};
use crate::mesh::FaceNodes;

/// Membrane shells on the solid nodes, with their materials and reference thicknesses.
#[derive(Debug, Clone, Default)]
pub struct Membranes {
    /// Shell nodes (triangles or quadrilaterals; indices into the solver mesh's nodes).
    pub shells: Vec<FaceNodes>,
    /// Membrane-material index of each shell into [`Self::materials`].
    pub material: Vec<u32>,
    /// Reference thickness t0 (m) of each shell, finite and > 0.
    pub thickness: Vec<f64>,
    /// Structure index of each shell into [`Self::structure_keys`] (names the shell in
    /// errors and per-structure sums).
    pub structure: Vec<u32>,
    /// Structure keys (e.g. `dura_mater`).
    pub structure_keys: Vec<String>,
    /// Membrane materials.
    pub materials: Vec<Membrane>,
    /// Material key of each entry of [`Self::materials`] (may be empty).
    pub material_keys: Vec<String>,
}

impl Membranes {
    /// Number of shells.
    pub fn len(&self) -> usize {
        self.shells.len()
    }
    /// True without shells.
    pub fn is_empty(&self) -> bool {
        self.shells.is_empty()
    }
    /// Structure key of shell `s` (`"?"` when out of range).
    pub fn structure_key(&self, s: usize) -> &str {
        self.structure
            .get(s)
            .and_then(|&i| self.structure_keys.get(i as usize))
            .map_or("?", String::as_str)
    }
}

/// Why a shell failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ShellFailure {
    /// A point's oriented area ratio ≤ 0 (collapsed or folded).
    Folded,
    /// The material could not evaluate the stress (thickness solve).
    Material,
    /// Non-finite forces.
    NonFinite,
}

/// Per-shell record of the last force evaluation (scratch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ShellRecord {
    /// Step of the first failure (u64::MAX: none).
    pub step: u64,
    /// The smallest oriented area ratio da/dA found at the failure.
    pub area_ratio: f64,
    /// Cause of the first failure.
    pub cause: Option<ShellFailure>,
    /// Area-weighted mean Cauchy stress (Pa, global frame, Sym6) of the last evaluation.
    pub stress: Sym6,
}

impl Default for ShellRecord {
    fn default() -> Self {
        Self {
            step: u64::MAX,
            area_ratio: 1.0,
            cause: None,
            stress: [0.0; 6],
        }
    }
}

/// Reference data of one shell.
#[derive(Debug, Clone)]
struct ShellRef {
    nodes: [u32; 4],
    /// 3 (triangle) or 4 (quad).
    n: usize,
    /// A0⁻¹ per integration point.
    a0inv: [Matrix2<f64>; 4],
    /// Reference area w_p det A0_p of each integration point (m²).
    da0: [f64; 4],
    /// Reference area (m²).
    area0: f64,
    /// Lumped-mass fractions ∫ N_I dA / A0.
    fraction: [f64; 4],
    /// A0⁻¹ at the centre (for the current wave speed).
    a0inv_centre: Matrix2<f64>,
}

/// ∂N_I/∂ξ_α of up to four nodes at up to four integration points.
type ShapeGrads = [[[f64; 2]; 4]; 4];
/// A point's frame: e1, e2, the unit normal and A_{aα} = e_a·g_α.
type Frame = (Vector3<f64>, Vector3<f64>, Vector3<f64>, Matrix2<f64>);

/// Shape-function derivatives ∂N_I/∂ξ_α, values N_I and weights of the integration
/// points: triangle (one point), quad (2×2 Gauss); with the number of points.
fn shape_derivatives(n: usize) -> (usize, ShapeGrads, [[f64; 4]; 4], [f64; 4]) {
    let mut dn = [[[0.0; 2]; 4]; 4];
    let mut nv = [[0.0; 4]; 4];
    if n == 3 {
        dn[0] = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]];
        nv[0] = [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0];
        (1, dn, nv, [0.5, 0.0, 0.0, 0.0])
    } else {
        let g = 1.0 / 3f64.sqrt();
        let pts = [[-g, -g], [g, -g], [g, g], [-g, g]];
        let corner = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        for (p, xi) in pts.iter().enumerate() {
            for (i, c) in corner.iter().enumerate() {
                let a = 1.0 + c[0] * xi[0];
                let b = 1.0 + c[1] * xi[1];
                nv[p][i] = 0.25 * a * b;
                dn[p][i] = [0.25 * c[0] * b, 0.25 * c[1] * a];
            }
        }
        (4, dn, nv, [1.0; 4])
    }
}

/// Tangents g_α at a point from the nodal coordinates.
#[inline]
fn tangents(x: &[[f64; 3]; 4], dn: &[[f64; 2]; 4], n: usize) -> (Vector3<f64>, Vector3<f64>) {
    let mut g1 = Vector3::zeros();
    let mut g2 = Vector3::zeros();
    for i in 0..n {
        let xi = Vector3::from(x[i]);
        g1 += xi * dn[i][0];
        g2 += xi * dn[i][1];
    }
    (g1, g2)
}

/// Orthonormal frame (e1, e2) and A_{aα} = e_a·g_α; `None` when g1 or g1 × g2 vanish.
#[inline]
fn frame(g1: &Vector3<f64>, g2: &Vector3<f64>) -> Option<Frame> {
    let l1 = g1.norm();
    let c = g1.cross(g2);
    let lc = c.norm();
    if !(l1 > 0.0 && lc > 0.0) {
        return None;
    }
    let e1 = g1 / l1;
    let nrm = c / lc;
    let e2 = nrm.cross(&e1);
    let a = Matrix2::new(l1, e1.dot(g2), 0.0, e2.dot(g2));
    Some((e1, e2, nrm, a))
}

/// Smallest altitude (m) of the triangle p0 p1 p2: 2A / longest edge (0 if degenerate).
fn tri_altitude(p: [Vector3<f64>; 3]) -> f64 {
    let a = (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
    let lmax = (p[1] - p[0])
        .norm()
        .max((p[2] - p[1]).norm())
        .max((p[0] - p[2]).norm());
    if lmax > 0.0 {
        a / lmax
    } else {
        0.0
    }
}

/// Characteristic length (m) of a shell with nodal coordinates `x` (n = 3 or 4): the
/// smallest altitude of the triangle, or the smallest of the altitudes of the quad's four
/// corner triangles (module doc).
pub fn characteristic_length(x: &[[f64; 3]], n: usize) -> f64 {
    let v: Vec<Vector3<f64>> = x[..n].iter().map(|p| Vector3::from(*p)).collect();
    if n == 3 {
        tri_altitude([v[0], v[1], v[2]])
    } else {
        (0..4)
            .map(|k| tri_altitude([v[k], v[(k + 1) % 4], v[(k + 2) % 4]]))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The membrane stress of `material` at `f`; for the Ogden membrane the plane-stress
/// thickness solve starts from the thickness stretch `guess` of the previous step
/// (Newton on x = ln λ3 for τ3(x) = τ̄3 + J p = 0 with the analytic derivative
/// Σ_i (2μ_i/α_i) α_i (4λ̄3^α_i + λ̄1^α_i + λ̄2^α_i)/9 + (2/D1)(2J² − J), to
/// |τ3| ≤ 1e-13 Σμ_i as the material's own solve; usually one or two iterations), falling
/// back to [`MembraneMaterial::membrane_stress`] (bracketed) when that does not converge in
/// 8 iterations. The stress is then the material's σ_a = (τ_a − τ_3)/J n_a⊗n_a. The HGO
/// membrane always uses its own solve.
fn membrane_stress_from(
    material: &Membrane,
    f: &Matrix2<f64>,
    guess: f64,
) -> Result<crate::material::MembraneStress, crate::material::MaterialError> {
    let Membrane::Ogden(m) = material else {
        return material.membrane_stress(f);
    };
    let c = f.transpose() * f;
    let (w, n) = crate::material::tensor::sym_eigen2(&c);
    let det = f.determinant();
    if !(w[0] > 0.0 && det > 0.0 && guess > 0.0 && guess.is_finite()) {
        return material.membrane_stress(f);
    }
    let o = m.ogden();
    let (mu, alpha, d1) = (o.mu(), o.alpha(), o.d1());
    let tol = 1e-13 * mu.iter().sum::<f64>();
    let (ln1, ln2) = (0.5 * w[0].ln(), 0.5 * w[1].ln());
    let mut x = guess.ln();
    let mut converged = false;
    for _ in 0..8 {
        let ln_j = ln1 + ln2 + x;
        let lb = [ln1 - ln_j / 3.0, ln2 - ln_j / 3.0, x - ln_j / 3.0];
        let (mut t3, mut dt3) = (0.0, 0.0);
        for (&mi, &a) in mu.iter().zip(alpha) {
            let k = 2.0 * mi / a;
            let p = [(a * lb[0]).exp(), (a * lb[1]).exp(), (a * lb[2]).exp()];
            t3 += k * (p[2] - (p[0] + p[1] + p[2]) / 3.0);
            dt3 += k * a * (4.0 / 9.0 * p[2] + (p[0] + p[1]) / 9.0);
        }
        let j = ln_j.exp();
        let g = t3 + 2.0 / d1 * (j * j - j);
        if g.abs() <= tol {
            converged = true;
            break;
        }
        let dg = dt3 + 2.0 / d1 * (2.0 * j * j - j);
        if !(dg > 0.0 && g.is_finite()) {
            break;
        }
        x -= g / dg;
    }
    if !converged {
        return material.membrane_stress(f);
    }
    let (tau, j) = m.principal_kirchhoff([ln1, ln2, x]);
    let mut s = Matrix2::zeros();
    for (a, &ta) in tau.iter().take(2).enumerate() {
        let na: Vector2<f64> = f * n.column(a) / w[a].sqrt();
        s += ((ta - tau[2]) / j) * na * na.transpose();
    }
    Ok(crate::material::MembraneStress {
        stress: s,
        thickness_stretch: x.exp(),
    })
}

/// Result of one shell evaluation.
pub(crate) struct ShellEval {
    /// Smallest oriented area ratio over the points.
    pub area_ratio: f64,
    /// Failure, if any.
    pub cause: Option<ShellFailure>,
    /// Area-weighted mean Cauchy stress (global Sym6).
    pub stress: Sym6,
}

/// The shells of a model with their reference data (set up once).
#[derive(Debug, Clone)]
pub(crate) struct ShellModel {
    pub set: Membranes,
    refs: Vec<ShellRef>,
    wave_speed: Vec<f64>,
    density: Vec<f64>,
    tri: (usize, ShapeGrads),
    quad: (usize, ShapeGrads),
}

impl ShellModel {
    /// Validates `set` against `nodes` (reference coordinates, m) and precomputes the
    /// reference frames, areas and mass fractions. Errors name the shell and its structure.
    pub fn new(set: Membranes, nodes: &[[f64; 3]]) -> Result<Self, SolverError> {
        let ns = set.shells.len();
        let nn = nodes.len();
        for (name, len) in [
            ("membranes.material", set.material.len()),
            ("membranes.thickness", set.thickness.len()),
            ("membranes.structure", set.structure.len()),
        ] {
            if len != ns {
                return Err(invalid(name, format!("has {len} entries for {ns} shells")));
            }
        }
        let (tri_np, tri_dn, tri_n, tri_w) = shape_derivatives(3);
        let (quad_np, quad_dn, quad_n, quad_w) = shape_derivatives(4);
        let mut refs = Vec::with_capacity(ns);
        for (s, conn) in set.shells.iter().enumerate() {
            let who = || format!("shell {s} ({})", set.structure_key(s));
            if set.structure[s] as usize >= set.structure_keys.len() {
                return Err(invalid(
                    format!("shell {s} structure"),
                    format!(
                        "index {} out of range ({} structure keys)",
                        set.structure[s],
                        set.structure_keys.len()
                    ),
                ));
            }
            if set.material[s] as usize >= set.materials.len() {
                return Err(invalid(
                    who(),
                    format!(
                        "material index {} out of range ({} membrane materials)",
                        set.material[s],
                        set.materials.len()
                    ),
                ));
            }
            let t = set.thickness[s];
            if !(t > 0.0 && t.is_finite()) {
                return Err(invalid(
                    who(),
                    format!("thickness {t} m must be finite and > 0"),
                ));
            }
            let c = conn.as_slice();
            for (k, &i) in c.iter().enumerate() {
                if i as usize >= nn {
                    return Err(invalid(
                        format!("{} node {k}", who()),
                        format!("index {i} out of range ({nn} nodes)"),
                    ));
                }
                if c[..k].contains(&i) {
                    return Err(invalid(who(), format!("node {i} appears twice")));
                }
            }
            let n = c.len();
            let mut ids = [c[0]; 4];
            ids[..n].copy_from_slice(c);
            let x: [[f64; 3]; 4] = std::array::from_fn(|k| nodes[ids[k] as usize]);
            let (np, dn, nv, w) = if n == 3 {
                (tri_np, &tri_dn, &tri_n, &tri_w)
            } else {
                (quad_np, &quad_dn, &quad_n, &quad_w)
            };
            // Orientation: the normal at the centre (quad) or of the triangle.
            let (c1, c2) = if n == 3 {
                tangents(&x, &dn[0], 3)
            } else {
                let centre = [[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]];
                tangents(&x, &centre, 4)
            };
            let n_ref = c1.cross(&c2);
            let mut r = ShellRef {
                nodes: ids,
                n,
                a0inv: [Matrix2::identity(); 4],
                da0: [0.0; 4],
                area0: 0.0,
                fraction: [0.0; 4],
                a0inv_centre: Matrix2::identity(),
            };
            match frame(&c1, &c2).and_then(|(_, _, _, a0)| a0.try_inverse()) {
                Some(m) => r.a0inv_centre = m,
                None => {
                    return Err(invalid(
                        who(),
                        "reference shell is degenerate (zero area at its centre)",
                    ))
                }
            }
            for p in 0..np {
                let (g1, g2) = tangents(&x, &dn[p], n);
                let ok = frame(&g1, &g2).filter(|_| g1.cross(&g2).dot(&n_ref) > 0.0);
                let Some((_, _, _, a0)) = ok else {
                    return Err(invalid(
                        who(),
                        "reference shell is degenerate or folded (zero or negative area at an integration point)",
                    ));
                };
                let det = a0.determinant();
                r.a0inv[p] = a0.try_inverse().ok_or_else(|| {
                    invalid(who(), "reference shell is degenerate (singular frame)")
                })?;
                r.da0[p] = w[p] * det;
                r.area0 += r.da0[p];
                for (fr, &ni) in r.fraction.iter_mut().zip(&nv[p]).take(n) {
                    *fr += ni * r.da0[p];
                }
            }
            for fr in r.fraction.iter_mut().take(n) {
                *fr /= r.area0;
            }
            refs.push(r);
        }
        let wave_speed = set.materials.iter().map(|m| m.wave_speed()).collect();
        let density = set.materials.iter().map(|m| m.density()).collect();
        Ok(Self {
            set,
            refs,
            wave_speed,
            density,
            tri: (tri_np, tri_dn),
            quad: (quad_np, quad_dn),
        })
    }

    /// Number of shells.
    pub fn len(&self) -> usize {
        self.refs.len()
    }

    /// Nodes of shell `s` (3 or 4 used).
    pub fn nodes(&self, s: usize) -> &[u32] {
        let r = &self.refs[s];
        &r.nodes[..r.n]
    }

    /// Reference area A0 (m²) of shell `s`.
    pub fn area0(&self, s: usize) -> f64 {
        self.refs[s].area0
    }

    /// Unscaled mass ρ t0 A0 (kg) of shell `s`.
    pub fn mass(&self, s: usize) -> f64 {
        self.density[self.set.material[s] as usize] * self.set.thickness[s] * self.refs[s].area0
    }

    /// Membrane-material index of shell `s`.
    pub fn material(&self, s: usize) -> usize {
        self.set.material[s] as usize
    }

    /// Lumped-mass fraction of each node of shell `s` (sums to 1).
    pub fn fractions(&self, s: usize) -> &[f64] {
        let r = &self.refs[s];
        &r.fraction[..r.n]
    }

    /// Unscaled stable step L / c (s) of shell `s` at displacement `u`: L from the current
    /// geometry, c = [`Self::current_wave_speed`].
    pub fn natural_step(&self, s: usize, nodes: &[[f64; 3]], u: &[[f64; 3]]) -> f64 {
        let x = self.current(s, nodes, u);
        characteristic_length(&x, self.refs[s].n) / self.current_wave_speed(s, &x)
    }

    /// In-plane dilatational wave speed (m/s) of shell `s` at its current coordinates `x`:
    /// the larger of the initial speed ([`MembraneMaterial::wave_speed`]) and the speed of
    /// the current state at the shell's centre, c_a² = J (M_a + max(σ_aa, 0)) / ρ over the
    /// two principal directions a, with the tangent M_a = ∂σ_aa/∂ε of a uniaxial in-plane
    /// increment F (I + ε N_a⊗N_a) (ε = 1e-6, the lateral stretch held: the plane-stress
    /// P-wave modulus, E/(1 − ν²) at rest), the stress term of a pre-stressed medium and
    /// the current density ρ/J (J = det F λ3). The Ogden membrane of the dura (α = 21.3)
    /// stiffens quickly (its tangent triples by 5 % stretch), so the step must follow it.
    pub fn current_wave_speed(&self, s: usize, x: &[[f64; 3]; 4]) -> f64 {
        let m = self.material(s);
        let c0 = self.wave_speed[m];
        let r = &self.refs[s];
        let material = &self.set.materials[m];
        let (c1, c2) = if r.n == 3 {
            tangents(x, &self.tri.1[0], 3)
        } else {
            let centre = [[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]];
            tangents(x, &centre, 4)
        };
        let Some((_, _, _, a)) = frame(&c1, &c2) else {
            return c0;
        };
        let f = a * r.a0inv_centre;
        let Ok(ms) = material.membrane_stress(&f) else {
            return c0;
        };
        let (_, dirs) = crate::material::tensor::sym_eigen2(&(f.transpose() * f));
        let j = f.determinant() * ms.thickness_stretch;
        let eps = 1e-6;
        let mut c2max = c0 * c0;
        for k in 0..2 {
            let na: Vector2<f64> = dirs.column(k).into_owned();
            let fp = f * (Matrix2::identity() + na * na.transpose() * eps);
            let Ok(mp) = material.membrane_stress(&fp) else {
                continue;
            };
            let cur = (f * na).normalize();
            let s0 = cur.dot(&(ms.stress * cur));
            let s1 = cur.dot(&(mp.stress * cur));
            let c2 = j * ((s1 - s0) / eps + s0.max(0.0)) / self.density[m];
            if c2.is_finite() {
                c2max = c2max.max(c2);
            }
        }
        c2max.sqrt()
    }

    #[inline]
    fn current(&self, s: usize, nodes: &[[f64; 3]], u: &[[f64; 3]]) -> [[f64; 3]; 4] {
        let r = &self.refs[s];
        std::array::from_fn(|k| {
            let i = r.nodes[k] as usize;
            let (x, d) = (nodes[i], u[i]);
            [x[0] + d[0], x[1] + d[1], x[2] + d[2]]
        })
    }

    /// Forces of shell `s` at displacement `u` into `out` (first 3 or 4 blocks; the rest
    /// zeroed), the thickness stretch of each point into `stretch`.
    pub fn element(
        &self,
        s: usize,
        nodes: &[[f64; 3]],
        u: &[[f64; 3]],
        stretch: &mut [f64; 4],
        out: &mut [[f64; 3]],
    ) -> ShellEval {
        out.fill([0.0; 3]);
        let r = &self.refs[s];
        let x = self.current(s, nodes, u);
        let (np, dn) = if r.n == 3 { &self.tri } else { &self.quad };
        let (c1, c2) = if r.n == 3 {
            tangents(&x, &dn[0], 3)
        } else {
            let centre = [[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]];
            tangents(&x, &centre, 4)
        };
        let n_c = c1.cross(&c2);
        let material = &self.set.materials[self.material(s)];
        let t0 = self.set.thickness[s];
        let mut ratio = f64::INFINITY;
        let mut mean = Matrix3::zeros();
        let mut area = 0.0;
        // Oriented area ratios first, so a folded shell gets no stress evaluation.
        let mut frames = [None; 4];
        for p in 0..*np {
            let (g1, g2) = tangents(&x, &dn[p], r.n);
            let fr = frame(&g1, &g2);
            let da = g1.cross(&g2).dot(&n_c).signum() * g1.cross(&g2).norm();
            let j = if fr.is_some() {
                da / r.da0[p] * if r.n == 3 { 0.5 } else { 1.0 }
            } else {
                0.0
            };
            ratio = ratio.min(j);
            frames[p] = fr;
        }
        if ratio.is_nan() || ratio <= 0.0 {
            return ShellEval {
                area_ratio: ratio,
                cause: Some(ShellFailure::Folded),
                stress: [0.0; 6],
            };
        }
        for p in 0..*np {
            let (e1, e2, _, a) = frames[p].expect("checked above");
            let f = a * r.a0inv[p];
            let ms = match membrane_stress_from(material, &f, stretch[p]) {
                Ok(ms) => ms,
                Err(_) => {
                    out.fill([0.0; 3]);
                    return ShellEval {
                        area_ratio: ratio,
                        cause: Some(ShellFailure::Material),
                        stress: [0.0; 6],
                    };
                }
            };
            stretch[p] = ms.thickness_stretch;
            let sig = ms.stress;
            let ainv_t = match a.try_inverse() {
                Some(m) => m.transpose(),
                None => {
                    return ShellEval {
                        area_ratio: 0.0,
                        cause: Some(ShellFailure::Folded),
                        stress: [0.0; 6],
                    }
                }
            };
            // w_p det A_p t_p: current area of the point times the current thickness.
            let w = r.da0[p] * f.determinant();
            let scale = w * t0 * ms.thickness_stretch;
            for i in 0..r.n {
                let grad = ainv_t * Vector2::new(dn[p][i][0], dn[p][i][1]);
                let sv = sig * grad;
                let fi = (e1 * sv[0] + e2 * sv[1]) * scale;
                out[i][0] += fi[0];
                out[i][1] += fi[1];
                out[i][2] += fi[2];
            }
            let frame3 = nalgebra::Matrix3x2::from_columns(&[e1, e2]);
            mean += frame3 * sig * frame3.transpose() * w;
            area += w;
        }
        if r.n == 3 {
            stretch[1] = stretch[0];
            stretch[2] = stretch[0];
            stretch[3] = stretch[0];
        }
        let finite = out.iter().all(|v| v.iter().all(|c| c.is_finite()));
        ShellEval {
            area_ratio: ratio,
            cause: (!finite).then_some(ShellFailure::NonFinite),
            stress: to_sym6(&(mean / area)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, MaterialLibrary};

    fn dura() -> Membrane {
        match MaterialLibrary::default().get("membrane").unwrap() {
            Material::Membrane(m) => m.clone(),
            Material::Solid(_) => panic!("membrane is a membrane material"),
        }
    }

    fn one(shell: FaceNodes, nodes: &[[f64; 3]], t: f64) -> ShellModel {
        ShellModel::new(
            Membranes {
                shells: vec![shell],
                material: vec![0],
                thickness: vec![t],
                structure: vec![0],
                structure_keys: vec!["dura_mater".into()],
                materials: vec![dura()],
                material_keys: vec!["membrane".into()],
            },
            nodes,
        )
        .unwrap()
    }

    /// Right triangle (0,0), (L,0), (0,L) stretched by λ along x: σ from the material at
    /// F = diag(λ, 1); node 1 gets f_x = t σ11 L/2 (t = λ3 t0) and node 2 f_y = t σ22 λL/2
    /// (f_I = t a σ ∇N_I with a = λL²/2, ∇N_1 = (1/(λL), 0), ∇N_2 = (0, 1/L)).
    #[test]
    fn triangle_stretch_forces_are_t_a_sigma_grad_n() {
        let (l, t0, lam) = (0.01, 1e-3, 1.03);
        let x = [[0.0, 0.0, 0.0], [l, 0.0, 0.0], [0.0, l, 0.0]];
        let m = one(FaceNodes::Tri([0, 1, 2]), &x, t0);
        let u: Vec<[f64; 3]> = x.iter().map(|p| [(lam - 1.0) * p[0], 0.0, 0.0]).collect();
        let mut st = [1.0; 4];
        let mut f = [[0.0; 3]; 4];
        let ev = m.element(0, &x, &u, &mut st, &mut f);
        assert!(ev.cause.is_none());
        let ms = dura()
            .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, 1.0))
            .unwrap();
        let t = t0 * ms.thickness_stretch;
        assert!((st[0] / ms.thickness_stretch - 1.0).abs() < 1e-14);
        let s11 = ms.stress[(0, 0)];
        let s22 = ms.stress[(1, 1)];
        assert!(s11 > 0.0 && s22 > 0.0);
        assert!((f[1][0] / (t * s11 * l / 2.0) - 1.0).abs() < 1e-12, "{f:?}");
        assert!((f[2][1] / (t * s22 * lam * l / 2.0) - 1.0).abs() < 1e-12);
        assert!(f[1][1].abs() < 1e-12 * f[1][0] && f[2][0].abs() < 1e-12 * f[1][0]);
        // Forces balance (no net force) and the stress record is σ.
        for k in 0..3 {
            let sum: f64 = f.iter().map(|v| v[k]).sum();
            assert!(sum.abs() < 1e-12 * f[1][0]);
        }
        assert!((ev.stress[0] / s11 - 1.0).abs() < 1e-12);
        assert!((ev.stress[1] / s22 - 1.0).abs() < 1e-12);
        assert!(ev.stress[2].abs() < 1e-9 * s11 && ev.stress[5].abs() < 1e-9 * s11);
        assert_eq!(ev.area_ratio, lam);
    }

    /// A quad (irregular, tilted in 3-D) under a rigid rotation has zero forces; under a
    /// rotated equibiaxial stretch λ its mean stress is σ(λ, λ) times the in-plane
    /// projector, with f summing to zero.
    #[test]
    fn quad_rotation_is_stress_free_and_stretch_is_objective() {
        let x = [
            [0.0, 0.0, 0.0],
            [0.011, 0.001, 0.002],
            [0.012, 0.009, 0.003],
            [-0.001, 0.010, 0.001],
        ];
        // Make it planar: project onto the plane through the first three nodes.
        let p: Vec<Vector3<f64>> = x.iter().map(|a| Vector3::from(*a)).collect();
        let nrm = (p[1] - p[0]).cross(&(p[2] - p[0])).normalize();
        let x: Vec<[f64; 3]> = p
            .iter()
            .map(|q| {
                let r = q - nrm * (q - p[0]).dot(&nrm);
                [r.x, r.y, r.z]
            })
            .collect();
        let m = one(FaceNodes::Quad([0, 1, 2, 3]), &x, 1e-3);
        let rot = nalgebra::Rotation3::from_euler_angles(0.7, -1.1, 2.3);
        for lam in [1.0, 1.02] {
            let u: Vec<[f64; 3]> = x
                .iter()
                .map(|q| {
                    let y = rot * (Vector3::from(*q) * lam);
                    [y.x - q[0], y.y - q[1], y.z - q[2]]
                })
                .collect();
            let mut st = [1.0; 4];
            let mut f = [[0.0; 3]; 4];
            let ev = m.element(0, &x, &u, &mut st, &mut f);
            assert!(ev.cause.is_none());
            let ms = dura()
                .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, lam))
                .unwrap();
            let s = ms.stress[(0, 0)];
            let fmax = f.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
            if lam == 1.0 {
                assert!(fmax < 1e-9, "rigid rotation gave forces {f:?}");
                assert!(ev.stress.iter().all(|c| c.abs() < 1e-6), "{:?}", ev.stress);
            } else {
                let n = rot * nrm;
                let proj = Matrix3::identity() - n * n.transpose();
                let want = to_sym6(&(proj * s));
                for (k, (g, w)) in ev.stress.iter().zip(&want).enumerate() {
                    assert!((g - w).abs() < 1e-9 * s, "{k}");
                }
                for k in 0..3 {
                    let sum: f64 = f.iter().map(|v| v[k]).sum();
                    assert!(sum.abs() < 1e-12 * fmax);
                }
                assert!(st.iter().all(|&l| (l - ms.thickness_stretch).abs() < 1e-12));
            }
        }
    }

    #[test]
    fn lengths_and_lumped_mass() {
        let h = 0.002;
        let sq = [[0.0, 0.0, 0.0], [h, 0.0, 0.0], [h, h, 0.0], [0.0, h, 0.0]];
        assert!((characteristic_length(&sq, 4) - h / 2f64.sqrt()).abs() < 1e-15);
        let eq = [
            [0.0, 0.0, 0.0],
            [h, 0.0, 0.0],
            [0.5 * h, 0.75f64.sqrt() * h, 0.0],
        ];
        assert!((characteristic_length(&eq, 3) - 0.75f64.sqrt() * h).abs() < 1e-15);
        // Trapezoid (0,0) (3,0) (2,1) (1,1) (× h): x_ξ = h(2 − η)/2, y_η = h/2, so
        // det J = h²(2 − η)/4, A = 2h², and ∫N_I dA = h² ∫∫ N_I (2 − η)/4 = 7h²/12 for the
        // long-edge nodes 0, 1 and 5h²/12 for the short-edge nodes 2, 3: fractions 7/24
        // and 5/24.
        let tz = [
            [0.0, 0.0, 0.0],
            [3.0 * h, 0.0, 0.0],
            [2.0 * h, h, 0.0],
            [h, h, 0.0],
        ];
        let m = one(FaceNodes::Quad([0, 1, 2, 3]), &tz, 1e-3);
        assert!((m.area0(0) / (2.0 * h * h) - 1.0).abs() < 1e-14);
        let fr = m.fractions(0);
        assert!((fr[0] - 7.0 / 24.0).abs() < 1e-14 && (fr[1] - 7.0 / 24.0).abs() < 1e-14);
        assert!((fr[2] - 5.0 / 24.0).abs() < 1e-14 && (fr[3] - 5.0 / 24.0).abs() < 1e-14);
        let rho = dura().density();
        assert!((m.mass(0) / (rho * 1e-3 * 2.0 * h * h) - 1.0).abs() < 1e-14);
        // Stable step L/c with the plane-stress wave speed.
        let zero = vec![[0.0; 3]; 4];
        let dt = m.natural_step(0, &tz, &zero);
        let want = characteristic_length(&tz, 4) / dura().wave_speed();
        assert!((dt / want - 1.0).abs() < 1e-5, "{dt} vs {want}");
        // At rest the current speed is the initial one (to the finite-difference error).
        // Stretched by λ = 1.05 in both directions: for the incompressible Ogden membrane
        // σ1 = (2μ/α)(λ1^α − (λ1λ2)^−α), so M1 + σ1 = 2μ(λ^α + λ^−2α) + σ1, against 4μ at
        // rest: (c/c0)² = (M1 + σ1)/(4μ) ≈ 1.54 for α = 21.28 (K/μ = 50 here: within 3 %).
        let mut x4 = [[0.0; 3]; 4];
        x4.copy_from_slice(&tz);
        let c_rest = m.current_wave_speed(0, &x4);
        assert!((c_rest / dura().wave_speed() - 1.0).abs() < 1e-5);
        let x5 = x4.map(|p| p.map(|c| 1.05 * c));
        let ratio = m.current_wave_speed(0, &x5) / dura().wave_speed();
        let (lam, al): (f64, f64) = (1.05, 21.28);
        let s1 = 2.0 / al * (lam.powf(al) - lam.powf(-2.0 * al));
        let want = ((2.0 * (lam.powf(al) + lam.powf(-2.0 * al)) + s1) / 4.0).sqrt();
        assert!((ratio / want - 1.0).abs() < 0.03, "{ratio} vs {want}");
    }

    #[test]
    fn collapsed_and_folded_shells_fail() {
        let l = 0.01;
        let x = [[0.0, 0.0, 0.0], [l, 0.0, 0.0], [0.0, l, 0.0]];
        let m = one(FaceNodes::Tri([0, 1, 2]), &x, 1e-3);
        // Node 2 moved onto the edge 0–1: zero area.
        let u = vec![[0.0; 3], [0.0; 3], [0.5 * l, -l, 0.0]];
        let mut st = [1.0; 4];
        let mut f = [[0.0; 3]; 4];
        let ev = m.element(0, &x, &u, &mut st, &mut f);
        assert_eq!(ev.cause, Some(ShellFailure::Folded));
        assert!(ev.area_ratio <= 0.0);
        // A quad whose node 2 is pulled across the diagonal 1–3 (a bow tie).
        let q = [[0.0, 0.0, 0.0], [l, 0.0, 0.0], [l, l, 0.0], [0.0, l, 0.0]];
        let m = one(FaceNodes::Quad([0, 1, 2, 3]), &q, 1e-3);
        let u = vec![[0.0; 3], [0.0; 3], [-0.8 * l, -0.8 * l, 0.0], [0.0; 3]];
        let ev = m.element(0, &q, &u, &mut st, &mut f);
        assert_eq!(ev.cause, Some(ShellFailure::Folded));
        assert!(f.iter().flatten().all(|&c| c == 0.0));
        // Bad input: a repeated node, a zero thickness, a degenerate reference shell.
        let bad = |shell: FaceNodes, t: f64, nodes: &[[f64; 3]]| {
            ShellModel::new(
                Membranes {
                    shells: vec![shell],
                    material: vec![0],
                    thickness: vec![t],
                    structure: vec![0],
                    structure_keys: vec!["falx_cerebri".into()],
                    materials: vec![dura()],
                    material_keys: vec![],
                },
                nodes,
            )
            .unwrap_err()
            .to_string()
        };
        assert!(bad(FaceNodes::Tri([0, 1, 1]), 1e-3, &x).contains("appears twice"));
        assert!(bad(FaceNodes::Tri([0, 1, 2]), 0.0, &x).contains("thickness"));
        let line = [[0.0, 0.0, 0.0], [l, 0.0, 0.0], [2.0 * l, 0.0, 0.0]];
        let e = bad(FaceNodes::Tri([0, 1, 2]), 1e-3, &line);
        assert!(
            e.contains("shell 0 (falx_cerebri)") && e.contains("degenerate"),
            "{e}"
        );
    }
}
