//! Binary morphology with a Euclidean ball, built on the exact distance transform.
//!
//! The structuring element is the lattice ball `B_r = {b : Σ_a s_a² b_a² ≤ r²}` (radius `r`
//! in metres, `s` the grid spacing, so anisotropic grids get a physically round ball).
//! With `D_M(p)` the distance from voxel `p` to the nearest voxel of `M` ([`edt_squared`]):
//!
//! ```text
//! dilate(M, r) = { p : D_M(p) ≤ r }
//! erode(M, r)  = { p : D_{¬M ∪ outside}(p) > r }   (outside the volume = background)
//! open(M, r)   = dilate(erode(M, r), r)
//! close(M, r)  = erode'(dilate(M, r), r)           (erode' : outside = foreground)
//! ```
//!
//! Border convention: [`erode`] treats everything outside the volume as background, like
//! `scipy.ndimage.binary_erosion(border_value=0)`, so objects touching the border erode
//! from it. [`close`] instead erodes with the outside treated as foreground (the effect of
//! padding the volume before closing and cropping after), so closing is extensive
//! (`M ⊆ close(M)`) even for objects that touch the border. The comparison `≤ r` carries a relative tolerance of
//! `1e-9` so that lattice points at exactly `r` are inside the ball despite rounding.
//! Cost: one or two EDTs, linear in the voxel count.
//!
//! [`edt_squared`]: super::edt_squared

use super::distance::squared_distance_in_place;
use super::{check_nonneg, edt_squared};
use crate::image::{ImageError, Mask};

fn r2_limit(r: f64) -> f64 {
    r * r * (1.0 + 1e-9)
}

/// Voxels within Euclidean distance `r_m` (metres) of `mask`: the dilation by the ball of
/// radius `r_m`. `r_m = 0` returns `mask`. Fails if `r_m` is negative or not finite.
pub fn dilate(mask: &Mask, r_m: f64) -> Result<Mask, ImageError> {
    check_nonneg("dilation radius", r_m)?;
    let lim = r2_limit(r_m);
    Ok(edt_squared(mask).map(|&d| d <= lim))
}

/// Voxels of `mask` with no background voxel (and no point outside the volume) within
/// Euclidean distance `r_m` (metres): the erosion by the ball of radius `r_m`, with the
/// outside of the volume as background (see the module documentation). `r_m = 0` returns
/// `mask`. Fails if `r_m` is negative or not finite.
pub fn erode(mask: &Mask, r_m: f64) -> Result<Mask, ImageError> {
    check_nonneg("erosion radius", r_m)?;
    Ok(erode_impl(mask, r_m, true))
}

fn erode_impl(mask: &Mask, r_m: f64, outside_is_background: bool) -> Mask {
    let lim = r2_limit(r_m);
    let mut d = mask.map(|&m| if m { f64::INFINITY } else { 0.0 });
    squared_distance_in_place(&mut d);
    let dims = mask.dims();
    let s = mask.spacing();
    let mut out = mask.clone();
    let o = out.data_mut();
    for (idx, (o, &dbg)) in o.iter_mut().zip(d.data()).enumerate() {
        if !*o {
            continue;
        }
        let mut d2 = dbg;
        if outside_is_background {
            // The nearest point outside the grid is the nearest face's outer neighbour.
            let c = [
                idx % dims[0],
                (idx / dims[0]) % dims[1],
                idx / (dims[0] * dims[1]),
            ];
            for a in 0..3 {
                let steps = (c[a] + 1).min(dims[a] - c[a]) as f64;
                d2 = d2.min((steps * s[a]).powi(2));
            }
        }
        *o = d2 > lim;
    }
    out
}

/// Morphological opening `dilate(erode(mask, r_m), r_m)`: removes parts thinner than the
/// ball of radius `r_m` (metres). Anti-extensive and idempotent. Fails like [`erode`].
pub fn open(mask: &Mask, r_m: f64) -> Result<Mask, ImageError> {
    check_nonneg("opening radius", r_m)?;
    dilate(&erode_impl(mask, r_m, true), r_m)
}

/// Morphological closing: fills gaps and dents narrower than the ball of radius `r_m`
/// (metres). The erosion step treats the outside as foreground, so `mask ⊆ close(mask)`
/// even at the border. Idempotent. Fails like [`dilate`].
pub fn close(mask: &Mask, r_m: f64) -> Result<Mask, ImageError> {
    check_nonneg("closing radius", r_m)?;
    Ok(erode_impl(&dilate(mask, r_m)?, r_m, false))
}

#[cfg(test)]
mod tests {
    use super::super::boolean::{difference, union};
    use super::super::test_util::{mask_from, Rng};
    use super::*;

    fn ball_offsets(s: [f64; 3], r: f64) -> Vec<[isize; 3]> {
        let n = 4isize;
        let mut v = Vec::new();
        for dk in -n..=n {
            for dj in -n..=n {
                for di in -n..=n {
                    let d2 = (di as f64 * s[0]).powi(2)
                        + (dj as f64 * s[1]).powi(2)
                        + (dk as f64 * s[2]).powi(2);
                    if d2 <= r * r * (1.0 + 1e-9) {
                        v.push([di, dj, dk]);
                    }
                }
            }
        }
        v
    }

    #[test]
    fn dilating_a_point_gives_the_lattice_ball() {
        let m = mask_from([9, 9, 9], [1e-3; 3], |i, j, k| (i, j, k) == (4, 4, 4));
        for (r, n) in [(0.0, 1), (1e-3, 7), (1.5e-3, 19), (1.75e-3, 27), (2e-3, 33)] {
            assert_eq!(dilate(&m, r).unwrap().count(true), n, "r = {r}");
        }
        // Anisotropic (1, 2, 1) mm, r = 1.5 mm: centre, ±x, ±z, and the four (±1, 0, ±1).
        let a = mask_from([5, 5, 5], [1e-3, 2e-3, 1e-3], |i, j, k| {
            (i, j, k) == (2, 2, 2)
        });
        assert_eq!(dilate(&a, 1.5e-3).unwrap().count(true), 9);
        assert!(dilate(&m, -1.0).is_err());
        assert!(erode(&m, f64::NAN).is_err());
    }

    #[test]
    fn erosion_of_cubes_and_the_border() {
        let cube = mask_from([9, 9, 9], [1e-3; 3], |i, j, k| {
            [i, j, k].iter().all(|&x| (2..7).contains(&x))
        });
        let e = erode(&cube, 1e-3).unwrap();
        assert_eq!(e.count(true), 27);
        assert!(e.at(3, 3, 3) && !e.at(2, 4, 4));
        // A full volume erodes from the border (outside = background).
        let full = mask_from([5, 5, 5], [1e-3; 3], |_, _, _| true);
        let ef = erode(&full, 1e-3).unwrap();
        assert_eq!(ef.count(true), 27);
        assert!(!ef.at(0, 2, 2) && ef.at(1, 1, 1));
        assert_eq!(erode(&full, 0.0).unwrap(), full);
    }

    #[test]
    fn dilate_and_erode_match_brute_force() {
        let mut rng = Rng(11);
        let dims = [8, 7, 6];
        let s = [1e-3, 1.5e-3, 0.8e-3];
        for &(p, r) in &[(0.1, 1.6e-3), (0.7, 1.6e-3), (0.85, 2.3e-3)] {
            let bits: Vec<bool> = (0..dims[0] * dims[1] * dims[2])
                .map(|_| rng.uniform() < p)
                .collect();
            let m = mask_from(dims, s, |i, j, k| bits[i + dims[0] * (j + dims[1] * k)]);
            let ball = ball_offsets(s, r);
            let d = dilate(&m, r).unwrap();
            let e = erode(&m, r).unwrap();
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let mut any = false;
                        let mut all = true;
                        for b in &ball {
                            let q = [i as isize + b[0], j as isize + b[1], k as isize + b[2]];
                            let inside = m.contains(q[0], q[1], q[2]);
                            let v = inside && m.at(q[0] as usize, q[1] as usize, q[2] as usize);
                            any |= v;
                            all &= v;
                        }
                        assert_eq!(d.at(i, j, k), any, "dilate at {i} {j} {k}");
                        assert_eq!(e.at(i, j, k), all, "erode at {i} {j} {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn open_and_close_properties() {
        let mut rng = Rng(5);
        let dims = [10, 9, 8];
        let bits: Vec<bool> = (0..dims[0] * dims[1] * dims[2])
            .map(|_| rng.uniform() < 0.55)
            .collect();
        let m = mask_from(dims, [1e-3; 3], |i, j, k| {
            bits[i + dims[0] * (j + dims[1] * k)]
        });
        let r = 1.5e-3;
        let o = open(&m, r).unwrap();
        let c = close(&m, r).unwrap();
        assert_eq!(
            difference(&o, &m).unwrap().count(true),
            0,
            "opening is anti-extensive"
        );
        assert_eq!(
            difference(&m, &c).unwrap().count(true),
            0,
            "closing is extensive"
        );
        assert_eq!(open(&o, r).unwrap(), o, "opening is idempotent");
        assert_eq!(close(&c, r).unwrap(), c, "closing is idempotent");
        assert_eq!(union(&o, &c).unwrap(), c);
    }

    #[test]
    fn close_bridges_a_gap_and_open_cuts_a_spike() {
        // Two slabs with a one-voxel gap at i = 4; both touch the border.
        let slabs = mask_from([9, 5, 5], [1e-3; 3], |i, _, _| i != 4);
        let c = close(&slabs, 1e-3).unwrap();
        assert_eq!(c.count(true), 9 * 25);
        // A 3×3×3 cube with a one-voxel spike: opening with r = 1 mm (the 6-cross).
        let spiky = mask_from([11, 7, 7], [1e-3; 3], |i, j, k| {
            ((2..5).contains(&i) && (2..5).contains(&j) && (2..5).contains(&k))
                || (j == 3 && k == 3 && (5..9).contains(&i))
        });
        let o = open(&spiky, 1e-3).unwrap();
        assert!(!o.at(7, 3, 3) && !o.at(8, 3, 3));
        assert!(o.at(3, 3, 3) && o.at(2, 3, 3));
    }
}
