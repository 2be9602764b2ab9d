//! The exact Euclidean distance transform and the signed distance of a mask.
//!
//! [`edt_squared`] computes, for every voxel `p`, the squared distance to the nearest voxel
//! centre where the mask is set,
//!
//! ```text
//! D(p) = min_{q : mask(q)} Σ_a s_a² (p_a − q_a)²      (m², s_a = spacing along axis a)
//! ```
//!
//! by the separable algorithm of Felzenszwalb & Huttenlocher (2012, "Distance transforms
//! of sampled functions"): the minimum over `q` splits into three 1-D problems
//! `D_a(p) = min_q s_a²(p − q)² + D_{a−1}(q)`, each solved exactly along every grid line as
//! the lower envelope of parabolas in `O(n)`. Total cost is linear in the voxel count; the
//! lines of each pass run in parallel, each computed from its own input values, so the
//! result is identical for any thread count.

use super::lines::for_each_line;
use crate::image::{Mask, Volume};

/// Per-task scratch of the 1-D lower-envelope transform.
#[derive(Default)]
struct EnvelopeScratch {
    f: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

/// In place: `line[p] ← min_q w·(p − q)² + line[q]` over the finite entries `q`
/// (all `+∞` if there are none).
fn envelope_line(line: &mut [f64], w: f64, sc: &mut EnvelopeScratch) {
    sc.f.clear();
    sc.f.extend_from_slice(line);
    sc.v.clear();
    sc.z.clear();
    let f = &sc.f;
    for (q, &fq) in f.iter().enumerate() {
        if !fq.is_finite() {
            continue;
        }
        let hq = fq + w * (q * q) as f64;
        loop {
            let Some(&p) = sc.v.last() else {
                sc.v.push(q);
                sc.z.push(f64::NEG_INFINITY);
                break;
            };
            // Abscissa where the parabola rooted at q overtakes the one rooted at p.
            let s = (hq - (f[p] + w * (p * p) as f64)) / (2.0 * w * (q - p) as f64);
            if s <= *sc.z.last().expect("z has one entry per v") {
                sc.v.pop();
                sc.z.pop();
            } else {
                sc.v.push(q);
                sc.z.push(s);
                break;
            }
        }
    }
    if sc.v.is_empty() {
        return; // the line was all +∞ and stays so
    }
    let mut k = 0;
    for (p, out) in line.iter_mut().enumerate() {
        while k + 1 < sc.v.len() && sc.z[k + 1] < p as f64 {
            k += 1;
        }
        let d = p as f64 - sc.v[k] as f64;
        *out = w * d * d + f[sc.v[k]];
    }
}

/// Squared Euclidean distance (m²) from every voxel centre to the nearest voxel centre where
/// `mask` is set, using the grid spacing; `0` on the mask, `+∞` everywhere if the mask is
/// empty. Exact (up to f64 rounding), linear time; see the module documentation.
pub fn edt_squared(mask: &Mask) -> Volume<f64> {
    let mut out = mask.map(|&m| if m { 0.0 } else { f64::INFINITY });
    squared_distance_in_place(&mut out);
    out
}

/// Run the three separable passes on a volume holding `0` at sites and `+∞` elsewhere (or,
/// more generally, any initial cost `f(q)`), giving `min_q |p − q|² + f(q)` in m².
pub(crate) fn squared_distance_in_place(v: &mut Volume<f64>) {
    let dims = v.dims();
    let s = v.spacing();
    for (axis, sa) in s.iter().enumerate() {
        let w = sa * sa;
        for_each_line(
            v.data_mut(),
            dims,
            axis,
            EnvelopeScratch::default,
            |sc, line| envelope_line(line, w, sc),
        );
    }
}

/// Euclidean distance (m) from every voxel centre to the nearest set voxel of `mask`:
/// `sqrt` of [`edt_squared`], stored as `f32` (`+∞` if the mask is empty).
pub fn edt(mask: &Mask) -> Volume<f32> {
    edt_squared(mask).map(|&d| d.sqrt() as f32)
}

/// Signed distance (m) to the boundary of `mask`: negative inside, positive outside.
///
/// With `D_in(p)` the distance to the nearest set voxel centre, `D_out(p)` the distance to
/// the nearest unset voxel centre and `h` the smallest grid spacing (the half-voxel
/// convention, which puts the boundary half-way between voxel centres):
///
/// ```text
/// φ(p) = D_in(p) − h/2      if mask(p) is false   (φ ≥ h/2 > 0)
/// φ(p) = −(D_out(p) − h/2)  if mask(p) is true    (φ ≤ −h/2 < 0)
/// ```
///
/// so `φ < 0` exactly on the mask, voxels on either side of a face have `∓h/2`, and
/// linear interpolation crosses zero half-way between their centres. On an isotropic grid
/// `φ` is within one voxel of the distance to the continuous boundary the mask samples; on
/// an anisotropic grid the half-voxel offset uses the smallest spacing, adding up to
/// `(s_max − s_min)/2`. If the mask is empty `φ = +∞` everywhere; if full, `−∞`.
pub fn signed_distance(mask: &Mask) -> Volume<f32> {
    let h = mask.spacing().iter().cloned().fold(f64::INFINITY, f64::min);
    let d_in = edt_squared(mask);
    let mut d_out = mask.map(|&m| if m { f64::INFINITY } else { 0.0 });
    squared_distance_in_place(&mut d_out);
    let mut out = mask.like(0.0f32);
    for (((o, &m), &di), &dout) in out
        .data_mut()
        .iter_mut()
        .zip(mask.data())
        .zip(d_in.data())
        .zip(d_out.data())
    {
        *o = if m {
            -(dout.sqrt() - 0.5 * h) as f32
        } else {
            (di.sqrt() - 0.5 * h) as f32
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{mask_from, Rng};
    use super::*;

    fn brute(mask: &Mask) -> Vec<f64> {
        let s = mask.spacing();
        let sites: Vec<[usize; 3]> = (0..mask.len())
            .filter(|&i| mask.data()[i])
            .map(|i| mask.coords(i))
            .collect();
        (0..mask.len())
            .map(|i| {
                let p = mask.coords(i);
                sites
                    .iter()
                    .map(|q| {
                        (0..3)
                            .map(|a| ((p[a] as f64 - q[a] as f64) * s[a]).powi(2))
                            .sum::<f64>()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    #[test]
    fn single_site_is_the_anisotropic_norm() {
        let s = [1e-3, 2e-3, 3e-3];
        let m = mask_from([5, 4, 3], s, |i, j, k| (i, j, k) == (1, 2, 0));
        let d = edt_squared(&m);
        for k in 0..3 {
            for j in 0..4 {
                for i in 0..5 {
                    let e = ((i as f64 - 1.0) * 1e-3).powi(2)
                        + ((j as f64 - 2.0) * 2e-3).powi(2)
                        + (k as f64 * 3e-3).powi(2);
                    assert!((d.at(i, j, k) - e).abs() <= 1e-18, "{i} {j} {k}");
                }
            }
        }
        // (4, 0, 2): 3² + (2·2)² + (2·3)² = 9 + 16 + 36 = 61 mm².
        assert!((d.at(4, 0, 2) - 61e-6).abs() < 1e-18);
    }

    #[test]
    fn matches_brute_force_on_random_masks() {
        let mut rng = Rng(7);
        for (trial, &p) in [0.002, 0.02, 0.1, 0.5, 0.9].iter().enumerate() {
            let dims = [7 + trial, 9, 6 + 2 * trial];
            let s = [0.7e-3, 1.3e-3, 2.1e-3];
            let bits: Vec<bool> = (0..dims[0] * dims[1] * dims[2])
                .map(|_| rng.uniform() < p)
                .collect();
            let m = mask_from(dims, s, |i, j, k| bits[i + dims[0] * (j + dims[1] * k)]);
            let d = edt_squared(&m);
            for (a, b) in d.data().iter().zip(brute(&m)) {
                if b.is_infinite() {
                    assert!(a.is_infinite());
                } else {
                    assert!((a - b).abs() <= 1e-12 * b.max(1e-6), "p = {p}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn empty_mask_is_infinite() {
        let m = mask_from([3, 3, 3], [1e-3; 3], |_, _, _| false);
        assert!(edt_squared(&m).data().iter().all(|d| d.is_infinite()));
        assert!(signed_distance(&m)
            .data()
            .iter()
            .all(|&d| d == f32::INFINITY));
    }

    #[test]
    fn edt_of_a_plane() {
        let m = mask_from([4, 4, 6], [1e-3, 1e-3, 0.5e-3], |_, _, k| k == 0);
        let d = edt(&m);
        assert!((d.at(3, 2, 5) - 2.5e-3).abs() < 1e-9);
    }

    #[test]
    fn sphere_signed_distance_within_one_voxel() {
        let h = 1e-3;
        let r = 6.3;
        let c = [10.2, 9.7, 10.0];
        let rho = |i: usize, j: usize, k: usize| {
            ((i as f64 - c[0]).powi(2) + (j as f64 - c[1]).powi(2) + (k as f64 - c[2]).powi(2))
                .sqrt()
        };
        let m = mask_from([21, 21, 21], [h; 3], |i, j, k| rho(i, j, k) <= r);
        let phi = signed_distance(&m);
        let mut worst: f64 = 0.0;
        for k in 0..21 {
            for j in 0..21 {
                for i in 0..21 {
                    let p = phi.at(i, j, k) as f64;
                    assert_eq!(p < 0.0, m.at(i, j, k));
                    worst = worst.max((p - (rho(i, j, k) - r) * h).abs());
                }
            }
        }
        assert!(worst <= h, "worst error {worst} m");
        // Neighbours across a face get ∓h/2.
        let (i, j, k) = (16usize, 10usize, 10usize);
        assert!(m.at(i, j, k) && !m.at(i + 1, j, k));
        assert!((phi.at(i, j, k) as f64 + 0.5 * h).abs() < 1e-9);
        assert!((phi.at(i + 1, j, k) as f64 - 0.5 * h).abs() < 1e-9);
    }
}
