//! Interface smoothing of the hex route (Route 1, optional, [`HexSmoothing`]).
//!
//! The voxel mesh has staircase surfaces. This pass moves nodes toward the smooth
//! boundary while no element degrades below a scaled-Jacobian bound; labels and
//! connectivity are not touched.
//!
//! 1. **Classes.** A grid node has 8 voxels around it (off the grid = background 0). If
//!    they carry one label and one compartment it is *interior*; if they carry exactly two
//!    labels `a, b` (background included: a node of the outer surface has `b = 0`) and the
//!    foreground ones one compartment, it is an *interface* node of the pair; otherwise
//!    (junctions of three labels, compartment boundaries such as the falx) it is fixed.
//! 2. **Level.** `g(u) = Σ_v w(u − u_v) s_v`, `s_v = +1` for label `a`, `−1` for `b`, 0
//!    otherwise, over the voxel centres `u_v` (voxel coordinates) with the Gaussian weight
//!    `w(d) = Π_k exp(−d_k² / 2σ²)` truncated at `|d_k| ≤ 3σ`. Its zero level is the 0.5
//!    level of the smoothed indicator of `a` against `b`: on a flat interface it lies on
//!    the interface (by symmetry), on a staircase it rounds the steps. The gradient is
//!    `∂g/∂u_k = Σ_v w s_v (u_{v,k} − u_k)/σ²`, in the world `∇_x g = A⁻ᵀ ∇_u g`.
//!    Two such levels are used: the *coarse* one on the resampled grid (spacing `h`,
//!    `σ = sigma` voxels) gives the direction `n = ∇g/|∇g|` at the node's grid position;
//!    the *fine* one on the merged input label volume (`σ =` [`FINE_SIGMA`] input
//!    voxels) gives the interface point, so the nodes move toward the boundary of the
//!    image itself and not of its resampled, already coarsened copy.
//! 3. **Projection.** On the line `x₀ + t n`, `|t| ≤ max_move · h`, the fine level is
//!    normalised, `ĝ = g / Σ_v w |s_v|` (the balance of `a` against `b` among the voxels
//!    of the pair, blind to third labels), and counts only where at least 5 % of the
//!    Gaussian's weight lies on voxels of the pair. The interface point is the strict sign
//!    change of `ĝ` nearest to `t = 0`: 17 samples bracket it, 10 bisections refine it.
//!    With no sign change within reach (a corner of the staircase far from the boundary)
//!    the point is the end of the segment where `|ĝ|` is smaller, if smaller than at the
//!    node; a node with `ĝ = 0` (a flat face) or `ĝ` undefined stays. Each pass moves
//!    the node from where it is toward its point, tried at fractions 1, ½, ¼ and kept at
//!    the first where every hexahedron touching the node has scaled Jacobian (minimum
//!    over its 8 corners, [`hex8_scaled_jacobian`]) at least `min_scaled_jacobian`.
//!    With `protect_thin_layers`, *pinch* nodes (some label's voxels among the 8 split
//!    into parts that touch only along an edge or at a corner: the steps of a layer one
//!    element thick, checkerboards) are fixed, and so are the interface nodes sharing a
//!    hexahedron with one; otherwise both surfaces of such a layer would be smoothed
//!    through the pinch node and the layer would thin.
//! 4. **Relaxation** (`relax_interior`). Interior nodes with an interface node among their
//!    six edge neighbours move toward the mean of the six, under the same test.
//!
//! Passes (Gauss–Seidel in node order, projection then relaxation) are deterministic and
//! single-threaded; the cost is linear in the number of surface nodes times the kernel
//! size `(6σ + 1)³` (about 30 level evaluations per interface node, once).

use serde::Serialize;

use super::model::{Mesh, Solids, Star, HEX8_CORNER_EDGES};
use super::options::HexSmoothing;
use super::quality::hex8_scaled_jacobian;
use crate::image::LabelVolume;

/// Gaussian sigma of the level on the input label volume, in its voxels.
pub const FINE_SIGMA: f64 = 0.7;
/// Fraction of the Gaussian's total weight `(2π)^{3/2} σ³` that must lie on voxels of
/// the pair for the normalised level to count as defined.
const MIN_MASS: f64 = 0.05;
/// Samples of the line search for the interface point, over `[−max_move h, max_move h]`.
const SEARCH_SAMPLES: usize = 17;
/// Bisections of the bracketing interval (its length shrinks by 2¹⁰).
const BISECTIONS: usize = 10;

/// What the smoothing did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HexSmoothingReport {
    /// The bound every touched hexahedron kept.
    pub min_scaled_jacobian_bound: f64,
    /// Smallest scaled Jacobian of the mesh before smoothing.
    pub min_scaled_jacobian_before: f64,
    /// Smallest scaled Jacobian after.
    pub min_scaled_jacobian_after: f64,
    /// Interface and outer-surface nodes (candidates for projection).
    pub interface_nodes: usize,
    /// Interface nodes that moved.
    pub interface_moved: usize,
    /// Interior nodes that moved (relaxation).
    pub interior_moved: usize,
    /// Fixed nodes (junctions, compartment boundaries).
    pub fixed_nodes: usize,
    /// Passes run.
    pub passes: usize,
    /// Mesh volume per structure id before smoothing (m³), ascending id.
    pub volume_before_m3: Vec<(u8, f64)>,
}

/// Whether some label of the 2×2×2 voxels around a grid node (`lab[o]`, `o = x + 2y +
/// 4z`) is split into several face-connected parts within the block: the node pinches a
/// layer (its voxels touch there only along an edge or at a corner).
fn pinched(lab: &[u8; 8]) -> bool {
    let mut seen = [false; 8];
    let mut parts = [0u8; 256];
    for start in 0..8 {
        if seen[start] {
            continue;
        }
        let l = lab[start];
        parts[l as usize] += 1;
        if parts[l as usize] > 1 {
            return true;
        }
        // Flood the face-connected part of `l` from `start` (neighbours differ in one bit).
        let mut stack = [0usize; 8];
        let mut n = 1;
        stack[0] = start;
        seen[start] = true;
        while n > 0 {
            n -= 1;
            let o = stack[n];
            for bit in [1, 2, 4] {
                let q = o ^ bit;
                if !seen[q] && lab[q] == l {
                    seen[q] = true;
                    stack[n] = q;
                    n += 1;
                }
            }
        }
    }
    false
}

/// Whether every hexahedron of `star` has scaled Jacobian ≥ `bound` with node `v` at `x`.
fn star_ok(
    v: usize,
    x: [f64; 3],
    star: &[u32],
    conn: &[[u32; 8]],
    nodes: &[[f64; 3]],
    bound: f64,
) -> bool {
    star.iter().all(|&e| {
        let c = conn[e as usize];
        let p: [[f64; 3]; 8] = std::array::from_fn(|i| {
            if c[i] as usize == v {
                x
            } else {
                nodes[c[i] as usize]
            }
        });
        hex8_scaled_jacobian(&p) >= bound
    })
}

/// The smoothed two-label level `g` of the labels `lut[grid]`, its gradient in voxel
/// coordinates and the weight on `a` or `b` voxels, `Σ w |s_v|`, at `u` (module
/// documentation, step 2), `sigma` in voxels.
pub(crate) fn level(
    grid: &LabelVolume,
    lut: &[u8; 256],
    a: u8,
    b: u8,
    sigma: f64,
    u: [f64; 3],
) -> (f64, [f64; 3], f64) {
    let dims = grid.dims();
    let data = grid.data();
    let r = 3.0 * sigma;
    let lo = u.map(|x| (x - r).ceil());
    let n = (2.0 * r).floor() as usize + 2;
    // Separable weights per axis: w_k(i) and their derivative factors (u_v − u)/σ².
    let mut w = [[0.0f64; 16]; 3];
    let mut dw = [[0.0f64; 16]; 3];
    let mut idx = [[usize::MAX; 16]; 3];
    let n = n.min(16);
    for k in 0..3 {
        for i in 0..n {
            let c = lo[k] + i as f64;
            let d = c - u[k];
            if d.abs() > r {
                continue;
            }
            w[k][i] = (-0.5 * d * d / (sigma * sigma)).exp();
            dw[k][i] = d / (sigma * sigma);
            if c >= 0.0 && (c as usize) < dims[k] {
                idx[k][i] = c as usize;
            }
        }
    }
    let (mut g, mut dg, mut mass) = (0.0, [0.0; 3], 0.0);
    for kz in 0..n {
        if w[2][kz] == 0.0 {
            continue;
        }
        for ky in 0..n {
            if w[1][ky] == 0.0 {
                continue;
            }
            for kx in 0..n {
                let wx = w[0][kx];
                if wx == 0.0 {
                    continue;
                }
                let inside = idx[0][kx] != usize::MAX
                    && idx[1][ky] != usize::MAX
                    && idx[2][kz] != usize::MAX;
                let l = if inside {
                    lut[data[idx[0][kx] + dims[0] * (idx[1][ky] + dims[1] * idx[2][kz])] as usize]
                } else {
                    0
                };
                let s = if l == a {
                    1.0
                } else if l == b {
                    -1.0
                } else {
                    continue;
                };
                let ww = s * wx * w[1][ky] * w[2][kz];
                mass += ww.abs();
                g += ww;
                dg[0] += ww * dw[0][kx];
                dg[1] += ww * dw[1][ky];
                dg[2] += ww * dw[2][kz];
            }
        }
    }
    (g, dg, mass)
}

/// Smooth the hex `mesh` built on `grid` (and `comp`) in place (module documentation).
/// The caller builds the facets afterwards, so their normals and areas follow the moved
/// nodes.
pub(crate) fn smooth_hex(
    mesh: &mut Mesh,
    grid: &LabelVolume,
    comp: Option<&LabelVolume>,
    fine: (&LabelVolume, &[u8; 256]),
    opts: &HexSmoothing,
) -> HexSmoothingReport {
    let Solids::Hex8(conn) = &mesh.solids else {
        unreachable!("smooth_hex runs on a hex mesh")
    };
    let conn = conn.clone();
    let nv = mesh.nodes.len();
    let before: Vec<f64> = (0..conn.len())
        .map(|e| hex8_scaled_jacobian(&mesh.hex_corners(e)))
        .collect();
    let min_before = before.iter().copied().fold(f64::INFINITY, f64::min);
    let mut vol = [0.0f64; 256];
    for e in 0..conn.len() {
        vol[mesh.structure[e] as usize] += mesh.element_volume(e);
    }
    let volume_before_m3: Vec<(u8, f64)> = (1..256)
        .filter(|&l| vol[l] > 0.0)
        .map(|l| (l as u8, vol[l]))
        .collect();

    let aff = grid.affine();
    let a3 = aff.fixed_view::<3, 3>(0, 0).into_owned();
    let inv = a3
        .try_inverse()
        .expect("the grid's affine was checked invertible when it was built");
    let inv_t = inv.transpose();
    let t3 = aff.fixed_view::<3, 1>(0, 3).into_owned();
    let to_voxel = |x: [f64; 3]| -> [f64; 3] {
        let r = inv * (nalgebra::Vector3::from(x) - t3);
        [r[0], r[1], r[2]]
    };
    let dims = grid.dims();
    let data = grid.data();
    // Classes: 0 interior, 1 interface of pair[v], 2 fixed.
    let mut class = vec![2u8; nv];
    let mut pair = vec![[0u8; 2]; nv];
    let mut pinch = vec![false; nv];
    let home = mesh.nodes.clone();
    for v in 0..nv {
        // Grid corner (i, j, k) sits at voxel coordinates (i − ½, j − ½, k − ½).
        let u = to_voxel(home[v]);
        let g = u.map(|x| (x + 0.5).round() as isize);
        let (mut ls, mut nl) = ([0u8; 3], 0usize);
        let mut lab = [0u8; 8];
        let mut comps = None;
        let mut comp_mixed = false;
        for (o, slot) in lab.iter_mut().enumerate() {
            let q = [
                g[0] - 1 + (o & 1) as isize,
                g[1] - 1 + ((o >> 1) & 1) as isize,
                g[2] - 1 + ((o >> 2) & 1) as isize,
            ];
            let inside = (0..3).all(|k| q[k] >= 0 && (q[k] as usize) < dims[k]);
            let vi =
                inside.then(|| q[0] as usize + dims[0] * (q[1] as usize + dims[1] * q[2] as usize));
            let l = vi.map_or(0, |vi| data[vi]);
            *slot = l;
            if nl < 3 && !ls[..nl].contains(&l) {
                ls[nl] = l;
                nl += 1;
            }
            if let (Some(vi), Some(c), true) = (vi, comp, l != 0) {
                let cv = c.data()[vi];
                match comps {
                    None => comps = Some(cv),
                    Some(x) if x != cv => comp_mixed = true,
                    _ => {}
                }
            }
        }
        if comp_mixed {
            continue;
        }
        if opts.protect_thin_layers && pinched(&lab) {
            pinch[v] = true;
            continue;
        }
        match nl {
            1 => class[v] = 0,
            2 => {
                class[v] = 1;
                // The foreground label first (a ≠ 0), so g > 0 inside `a`.
                pair[v] = if ls[0] == 0 {
                    [ls[1], 0]
                } else {
                    [ls[0], ls[1]]
                };
            }
            _ => {}
        }
    }
    let star = Star::new(nv, &conn);
    // Interface nodes sharing an element with a pinch node stay too: where a layer one
    // element thick steps, its voxels meet at the node only along an edge or a corner,
    // and smoothing both of its surfaces through that node would thin the layer.
    let pinch_ring: Vec<bool> = (0..nv)
        .map(|v| {
            opts.protect_thin_layers
                && class[v] == 1
                && star
                    .of(v)
                    .iter()
                    .any(|&e| conn[e as usize].iter().any(|&w| pinch[w as usize]))
        })
        .collect();
    for v in 0..nv {
        if pinch_ring[v] {
            class[v] = 2;
        }
    }
    // Interior nodes with an interface edge neighbour.
    let neighbours = |v: usize| -> Vec<u32> {
        let mut n: Vec<u32> = Vec::with_capacity(24);
        for &e in star.of(v) {
            let c = conn[e as usize];
            let local = c
                .iter()
                .position(|&w| w as usize == v)
                .expect("v is a corner of its star");
            n.extend(HEX8_CORNER_EDGES[local].iter().map(|&m| c[m]));
        }
        n
    };
    let band: Vec<bool> = (0..nv)
        .map(|v| {
            opts.relax_interior
                && class[v] == 0
                && neighbours(v).iter().any(|&w| class[w as usize] == 1)
        })
        .collect();

    // The grid spacing is h, so σ in voxels is the fraction `sigma` itself.
    let sigma = opts.sigma;
    let max_move = {
        // max_move · h in metres, from the affine's column norms (spacing h).
        let h = (0..3).map(|k| a3.column(k).norm()).fold(0.0, f64::max);
        opts.max_move * h
    };
    let bound = opts.min_scaled_jacobian;
    let mut moved = vec![false; nv];
    let nodes = &mut mesh.nodes;
    let try_move = |v: usize, target: [f64; 3], nodes: &mut Vec<[f64; 3]>| -> bool {
        let origin = nodes[v];
        for frac in [1.0, 0.5, 0.25] {
            let y = [0, 1, 2].map(|k| origin[k] + frac * (target[k] - origin[k]));
            if y == origin {
                return false;
            }
            if star_ok(v, y, star.of(v), &conn, nodes, bound) {
                nodes[v] = y;
                return true;
            }
        }
        false
    };
    // Targets of the interface nodes (module documentation, step 3).
    let identity: [u8; 256] = std::array::from_fn(|l| l as u8);
    let (fine_grid, fine_lut) = fine;
    let fa = fine_grid.affine();
    let fine_inv = fa
        .fixed_view::<3, 3>(0, 0)
        .into_owned()
        .try_inverse()
        .expect("the label volume's affine was checked invertible when it was read");
    let ft = fa.fixed_view::<3, 1>(0, 3).into_owned();
    let to_fine = |x: [f64; 3]| -> [f64; 3] {
        let r = fine_inv * (nalgebra::Vector3::from(x) - ft);
        [r[0], r[1], r[2]]
    };
    let mut target: Vec<Option<[f64; 3]>> = vec![None; nv];
    let min_mass = MIN_MASS * (2.0 * std::f64::consts::PI).powf(1.5) * FINE_SIGMA.powi(3);
    for v in 0..nv {
        if class[v] != 1 {
            continue;
        }
        let [a, b] = pair[v];
        let x0 = home[v];
        let (_, du, _) = level(grid, &identity, a, b, sigma, to_voxel(x0));
        let gx = inv_t * nalgebra::Vector3::from(du);
        let gn = gx.norm();
        if gn == 0.0 {
            continue;
        }
        let n = gx / gn;
        let at = |t: f64| [0, 1, 2].map(|k| x0[k] + t * n[k]);
        // The normalised fine level ĝ = g / Σ w |s|, undefined (None) where less than
        // MIN_MASS of the kernel's weight lies on `a` or `b` voxels.
        let f = |t: f64| {
            let (g, _, m) = level(fine_grid, fine_lut, a, b, FINE_SIGMA, to_fine(at(t)));
            (m > min_mass).then(|| g / m)
        };
        let ts: [f64; SEARCH_SAMPLES] = std::array::from_fn(|k| {
            max_move * (2.0 * k as f64 / (SEARCH_SAMPLES - 1) as f64 - 1.0)
        });
        let fs = ts.map(f);
        let mid = SEARCH_SAMPLES / 2;
        let Some(f_mid) = fs[mid] else {
            continue;
        };
        if f_mid == 0.0 {
            continue; // already on the interface (a flat face)
        }
        // The strict sign change between consecutive defined samples nearest to t = 0.
        let mut best: Option<(f64, f64, f64)> = None;
        let defined: Vec<(f64, f64)> = ts
            .iter()
            .zip(fs.iter())
            .filter_map(|(&t, f)| f.map(|f| (t, f)))
            .collect();
        for w in defined.windows(2) {
            let ((ta, fa), (tb, fb)) = (w[0], w[1]);
            if fa * fb >= 0.0 {
                continue;
            }
            let m = 0.5 * (ta + tb);
            if best.is_none_or(|b| m.abs() < (0.5 * (b.0 + b.1)).abs()) {
                best = Some((ta, tb, fa));
            }
        }
        let Some((mut t0, mut t1, f0)) = best else {
            // No sign change within reach: toward the end of smaller |ĝ|, if smaller.
            let ends = [0, SEARCH_SAMPLES - 1];
            let end = ends
                .iter()
                .filter_map(|&k| fs[k].map(|f| (k, f.abs())))
                .min_by(|p, q| p.1.total_cmp(&q.1));
            if let Some((k, fk)) = end {
                if fk < f_mid.abs() {
                    target[v] = Some(at(ts[k]));
                }
            }
            continue;
        };
        let pos0 = f0 > 0.0;
        for _ in 0..BISECTIONS {
            let tm = 0.5 * (t0 + t1);
            let Some(x) = f(tm) else {
                break;
            };
            if x == 0.0 {
                (t0, t1) = (tm, tm);
                break;
            } else if (x > 0.0) == pos0 {
                t0 = tm;
            } else {
                t1 = tm;
            }
        }
        target[v] = Some(at(0.5 * (t0 + t1)));
    }
    for _ in 0..opts.passes {
        for v in 0..nv {
            let Some(x) = target[v] else {
                continue;
            };
            if nodes[v] != x && try_move(v, x, nodes) {
                moved[v] = true;
            }
        }
        for v in 0..nv {
            if !band[v] {
                continue;
            }
            let nb = neighbours(v);
            let mut c = [0.0; 3];
            for &w in &nb {
                for k in 0..3 {
                    c[k] += nodes[w as usize][k] / nb.len() as f64;
                }
            }
            if try_move(v, c, nodes) {
                moved[v] = true;
            }
        }
    }
    let min_after = (0..conn.len())
        .map(|e| hex8_scaled_jacobian(&mesh.hex_corners(e)))
        .fold(f64::INFINITY, f64::min);
    HexSmoothingReport {
        min_scaled_jacobian_bound: bound,
        min_scaled_jacobian_before: min_before,
        min_scaled_jacobian_after: min_after,
        interface_nodes: class.iter().filter(|&&c| c == 1).count(),
        interface_moved: (0..nv).filter(|&v| moved[v] && class[v] == 1).count(),
        interior_moved: (0..nv).filter(|&v| moved[v] && class[v] == 0).count(),
        fixed_nodes: class.iter().filter(|&&c| c == 2).count(),
        passes: opts.passes,
        volume_before_m3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinch_nodes_are_found() {
        // A flat interface (x < ½: label 1) and a T-junction of three labels: no pinch.
        assert!(!pinched(&[1, 2, 1, 2, 1, 2, 1, 2]));
        assert!(!pinched(&[1, 2, 1, 2, 3, 3, 3, 3]));
        // A step of a one-voxel layer (label 2 at o = 0 and o = 3, diagonal in z = 0 and
        // z = 1): pinched; a checkerboard of two labels too.
        assert!(pinched(&[2, 1, 3, 2, 2, 1, 3, 2]));
        assert!(pinched(&[1, 2, 2, 1, 2, 1, 1, 2]));
        // One voxel of a label at a corner is one part: no pinch.
        assert!(!pinched(&[5, 0, 0, 0, 0, 0, 0, 0]));
    }

    #[test]
    fn level_is_antisymmetric_across_a_flat_interface() {
        // Label 1 for i < 4, label 2 for i ≥ 4 on an 8 × 8 × 8 grid: the interface is
        // u_x = 3.5, where g = 0 by symmetry; g > 0 on the label-1 side, ∂g/∂u_x < 0.
        let mut d = vec![0u8; 512];
        for (n, x) in d.iter_mut().enumerate() {
            *x = if n % 8 < 4 { 1 } else { 2 };
        }
        let g = LabelVolume::from_vec([8; 3], nalgebra::Matrix4::identity(), d).unwrap();
        let id: [u8; 256] = std::array::from_fn(|l| l as u8);
        let (v, dv, _) = level(&g, &id, 1, 2, 0.7, [3.5, 3.5, 3.5]);
        assert!(v.abs() < 1e-12, "{v}");
        assert!(
            dv[0] < 0.0 && dv[1].abs() < 1e-12 && dv[2].abs() < 1e-12,
            "{dv:?}"
        );
        let (v1, _, _) = level(&g, &id, 1, 2, 0.7, [3.0, 3.5, 3.5]);
        let (v2, _, _) = level(&g, &id, 1, 2, 0.7, [4.0, 3.5, 3.5]);
        assert!(v1 > 0.0 && (v1 + v2).abs() < 1e-12, "{v1} {v2}");
        // The analytic gradient matches a central difference.
        let e = 1e-6;
        let (gp, _, _) = level(&g, &id, 1, 2, 0.7, [3.2 + e, 3.4, 3.6]);
        let (gm, _, _) = level(&g, &id, 1, 2, 0.7, [3.2 - e, 3.4, 3.6]);
        let (_, d, _) = level(&g, &id, 1, 2, 0.7, [3.2, 3.4, 3.6]);
        assert!(((gp - gm) / (2.0 * e) - d[0]).abs() < 1e-6 * d[0].abs().max(1.0));
    }
}
