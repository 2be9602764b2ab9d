//! Connectivity: flood fill, region growing, connected components, cavity filling.
//!
//! All of these are graph searches over the voxel grid with the neighbourhood of a
//! [`Connectivity`]; each voxel is pushed at most once, so they are linear in the voxel
//! count. They run on one thread (they are memory-bound and cheap).

use super::boolean::check_range;
use super::Connectivity;
use crate::image::{GreyVolume, ImageError, Mask, Volume};

/// Neighbour enumeration on a grid, with a fast path for interior voxels.
struct Neighbours {
    dims: [usize; 3],
    coff: Vec<[isize; 3]>,
    loff: Vec<isize>,
}

impl Neighbours {
    fn new(dims: [usize; 3], coff: Vec<[isize; 3]>) -> Self {
        let (nx, ny) = (dims[0] as isize, dims[1] as isize);
        let loff = coff
            .iter()
            .map(|o| o[0] + nx * (o[1] + ny * o[2]))
            .collect();
        Self { dims, coff, loff }
    }

    /// Call `f` on the linear index of every in-grid neighbour of voxel `idx`.
    #[inline]
    fn for_each(&self, idx: usize, mut f: impl FnMut(usize)) {
        let [nx, ny, nz] = self.dims;
        let i = idx % nx;
        let j = (idx / nx) % ny;
        let k = idx / (nx * ny);
        if i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz {
            for &o in &self.loff {
                f((idx as isize + o) as usize);
            }
        } else {
            for o in &self.coff {
                let (a, b, c) = (i as isize + o[0], j as isize + o[1], k as isize + o[2]);
                if a >= 0
                    && b >= 0
                    && c >= 0
                    && (a as usize) < nx
                    && (b as usize) < ny
                    && (c as usize) < nz
                {
                    f(a as usize + nx * (b as usize + ny * c as usize));
                }
            }
        }
    }

    /// Visit everything reachable from the voxels already on `stack`; `visit(n)` must mark
    /// `n` and return true if `n` is to be entered (false if already seen or not allowed).
    /// Returns the number of voxels entered (the stacked seeds included).
    fn grow(&self, stack: &mut Vec<usize>, mut visit: impl FnMut(usize) -> bool) -> usize {
        let mut count = stack.len();
        while let Some(idx) = stack.pop() {
            self.for_each(idx, |n| {
                if visit(n) {
                    stack.push(n);
                    count += 1;
                }
            });
        }
        count
    }
}

fn check_seed<T>(v: &Volume<T>, seed: [usize; 3]) -> Result<usize, ImageError> {
    let d = v.dims();
    if seed[0] >= d[0] || seed[1] >= d[1] || seed[2] >= d[2] {
        return Err(ImageError::InvalidArgument {
            name: "seed".into(),
            reason: format!("voxel {seed:?} lies outside the grid of dims {d:?}"),
        });
    }
    Ok(v.index(seed[0], seed[1], seed[2]))
}

/// The connected component (under `conn`) of `mask` that contains voxel `seed`.
///
/// Fails if `seed` lies outside the grid or `mask` is false there.
pub fn flood_fill(mask: &Mask, seed: [usize; 3], conn: Connectivity) -> Result<Mask, ImageError> {
    let s = check_seed(mask, seed)?;
    if !mask.data()[s] {
        return Err(ImageError::InvalidArgument {
            name: "seed".into(),
            reason: format!("voxel {seed:?} is not set in the mask to flood-fill"),
        });
    }
    let mut out = mask.like(false);
    let src = mask.data();
    let o = out.data_mut();
    o[s] = true;
    let mut stack = vec![s];
    Neighbours::new(mask.dims(), conn.offsets()).grow(&mut stack, |n| {
        if src[n] && !o[n] {
            o[n] = true;
            true
        } else {
            false
        }
    });
    Ok(out)
}

/// The connected region (under `conn`) around voxel `seed` of voxels with intensity
/// `lo ≤ v ≤ hi`: the flood fill of `threshold(img, lo, hi)` from `seed`, without
/// building the thresholded volume.
///
/// Fails if the range is invalid, `seed` lies outside the grid, or the seed's own
/// intensity is outside `[lo, hi]`.
pub fn region_grow(
    img: &GreyVolume,
    seed: [usize; 3],
    lo: f32,
    hi: f32,
    conn: Connectivity,
) -> Result<Mask, ImageError> {
    check_range(lo, hi)?;
    let s = check_seed(img, seed)?;
    let src = img.data();
    let inside = |v: f32| v >= lo && v <= hi;
    if !inside(src[s]) {
        return Err(ImageError::InvalidArgument {
            name: "seed".into(),
            reason: format!(
                "intensity {} at voxel {seed:?} is outside the growing range [{lo}, {hi}]",
                src[s]
            ),
        });
    }
    let mut out = img.like(false);
    let o = out.data_mut();
    o[s] = true;
    let mut stack = vec![s];
    Neighbours::new(img.dims(), conn.offsets()).grow(&mut stack, |n| {
        if !o[n] && inside(src[n]) {
            o[n] = true;
            true
        } else {
            false
        }
    });
    Ok(out)
}

/// Label the connected components of `mask` under `conn`.
///
/// Returns the label volume (0 = background, components numbered 1, 2, … in the order in
/// which their first voxel appears in storage order, x fastest, so the numbering is
/// deterministic) and `sizes`, where `sizes[l − 1]` is the voxel count of component `l`.
pub fn label_components(mask: &Mask, conn: Connectivity) -> (Volume<u32>, Vec<usize>) {
    let mut labels = mask.like(0u32);
    let mut sizes = Vec::new();
    let nb = Neighbours::new(mask.dims(), conn.offsets());
    let src = mask.data();
    let lab = labels.data_mut();
    let mut stack = Vec::new();
    for start in 0..src.len() {
        if !src[start] || lab[start] != 0 {
            continue;
        }
        let l = sizes.len() as u32 + 1;
        lab[start] = l;
        stack.push(start);
        let n = nb.grow(&mut stack, |n| {
            if src[n] && lab[n] == 0 {
                lab[n] = l;
                true
            } else {
                false
            }
        });
        sizes.push(n);
    }
    (labels, sizes)
}

/// The largest connected component of `mask` under `conn` (ties: the one whose first
/// voxel comes first in storage order). An empty mask gives an empty mask.
pub fn keep_largest_component(mask: &Mask, conn: Connectivity) -> Mask {
    let (labels, sizes) = label_components(mask, conn);
    let mut best = 0u32;
    let mut best_size = 0usize;
    for (l, &s) in sizes.iter().enumerate() {
        if s > best_size {
            best_size = s;
            best = l as u32 + 1;
        }
    }
    labels.map(|&l| l != 0 && l == best)
}

/// `mask` without the connected components (under `conn`) of fewer than `min_voxels`
/// voxels.
pub fn remove_small_components(mask: &Mask, conn: Connectivity, min_voxels: usize) -> Mask {
    let (labels, sizes) = label_components(mask, conn);
    labels.map(|&l| l != 0 && sizes[l as usize - 1] >= min_voxels)
}

/// Mark (in `outside`) every voxel reachable through background voxels of `mask` from the
/// background voxels accepted by `is_seed`, with neighbourhood `nb`.
fn outside_from(
    mask: &Mask,
    nb: &Neighbours,
    is_seed: impl Fn(usize, usize, usize) -> bool,
) -> Vec<bool> {
    let [nx, ny, nz] = mask.dims();
    let src = mask.data();
    let mut outside = vec![false; src.len()];
    let mut stack = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let idx = i + nx * (j + ny * k);
                if !src[idx] && is_seed(i, j, k) {
                    outside[idx] = true;
                    stack.push(idx);
                }
            }
        }
    }
    nb.grow(&mut stack, |n| {
        if !src[n] && !outside[n] {
            outside[n] = true;
            true
        } else {
            false
        }
    });
    outside
}

/// `mask` with its cavities filled: every background voxel not 6-connected through
/// background to the volume border becomes foreground. (Background regions are taken
/// 6-connected, the dual of a 26-connected foreground, so a diagonal gap in a wall does not
/// let the outside leak in.)
pub fn fill_cavities(mask: &Mask) -> Mask {
    let [nx, ny, nz] = mask.dims();
    let nb = Neighbours::new(mask.dims(), Connectivity::Six.offsets());
    let outside = outside_from(mask, &nb, |i, j, k| {
        i == 0 || j == 0 || k == 0 || i + 1 == nx || j + 1 == ny || k + 1 == nz
    });
    let mut out = mask.clone();
    for (o, &x) in out.data_mut().iter_mut().zip(&outside) {
        *o = !x;
    }
    out
}

/// Per-slice 2-D hole filling: in every slice perpendicular to voxel axis `axis`, fill the
/// background regions not 4-connected (in the slice) to the slice's border. Useful for
/// tubes open at both ends (e.g. the spinal canal), which [`fill_cavities`] leaves open.
///
/// Fails if `axis > 2`.
pub fn fill_holes_slices(mask: &Mask, axis: usize) -> Result<Mask, ImageError> {
    if axis > 2 {
        return Err(ImageError::InvalidArgument {
            name: "axis".into(),
            reason: format!("must be 0, 1 or 2, got {axis}"),
        });
    }
    let d = mask.dims();
    let offsets: Vec<[isize; 3]> = Connectivity::Six
        .offsets()
        .into_iter()
        .filter(|o| o[axis] == 0)
        .collect();
    let nb = Neighbours::new(d, offsets);
    let outside = outside_from(mask, &nb, |i, j, k| {
        let c = [i, j, k];
        (0..3).any(|a| a != axis && (c[a] == 0 || c[a] + 1 == d[a]))
    });
    let mut out = mask.clone();
    for (o, &x) in out.data_mut().iter_mut().zip(&outside) {
        *o = !x;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::test_util::mask_from;
    use super::*;
    use crate::image::axis_aligned_affine;

    const S: [f64; 3] = [1e-3; 3];

    #[test]
    fn components_and_connectivity() {
        // A 2×2×1 block at the origin, a voxel touching it by an edge, one by a corner only,
        // and a far voxel.
        let m = mask_from([6, 6, 6], S, |i, j, k| {
            (i < 2 && j < 2 && k == 0)
                || (i, j, k) == (2, 2, 0)
                || (i, j, k) == (3, 3, 1)
                || (i, j, k) == (5, 5, 5)
        });
        let (l6, s6) = label_components(&m, Connectivity::Six);
        assert_eq!(s6, vec![4, 1, 1, 1]);
        // Scan order: block first (index 0), then (2,2,0), then (3,3,1), then (5,5,5).
        assert_eq!(l6.at(0, 0, 0), 1);
        assert_eq!(l6.at(2, 2, 0), 2);
        assert_eq!(l6.at(3, 3, 1), 3);
        assert_eq!(l6.at(5, 5, 5), 4);
        assert_eq!(l6.at(4, 0, 0), 0);
        let (_, s18) = label_components(&m, Connectivity::Eighteen);
        assert_eq!(s18, vec![5, 1, 1]);
        let (l26, s26) = label_components(&m, Connectivity::TwentySix);
        assert_eq!(s26, vec![6, 1]);
        assert_eq!(l26.at(3, 3, 1), 1);
    }

    #[test]
    fn largest_and_small_components() {
        let m = mask_from([8, 3, 3], S, |i, j, k| {
            j == 1 && k == 1 && (i < 3 || (5..7).contains(&i))
        });
        let big = keep_largest_component(&m, Connectivity::Six);
        assert_eq!(big.count(true), 3);
        assert!(big.at(0, 1, 1) && !big.at(5, 1, 1));
        let kept = remove_small_components(&m, Connectivity::Six, 3);
        assert_eq!(kept, big);
        let all = remove_small_components(&m, Connectivity::Six, 2);
        assert_eq!(all, m);
        let empty = mask_from([2, 2, 2], S, |_, _, _| false);
        assert_eq!(
            keep_largest_component(&empty, Connectivity::Six).count(true),
            0
        );
    }

    #[test]
    fn flood_fill_and_errors() {
        let m = mask_from([5, 5, 1], S, |i, _, _| i != 2);
        let left = flood_fill(&m, [0, 4, 0], Connectivity::TwentySix).unwrap();
        assert_eq!(left.count(true), 10);
        assert!(left.at(1, 0, 0) && !left.at(3, 0, 0));
        assert!(flood_fill(&m, [2, 0, 0], Connectivity::Six).is_err());
        assert!(flood_fill(&m, [0, 5, 0], Connectivity::Six).is_err());
    }

    #[test]
    fn region_grow_on_a_ramp() {
        // Intensity = i; a dip at i = 5 separates the ramp.
        let mut img = Volume::new([8, 2, 2], axis_aligned_affine(S, [0.0; 3]), 0.0f32).unwrap();
        for k in 0..2 {
            for j in 0..2 {
                for i in 0..8 {
                    img.set(i, j, k, if i == 5 { -10.0 } else { i as f32 });
                }
            }
        }
        let r = region_grow(&img, [2, 0, 0], 1.0, 7.0, Connectivity::Six).unwrap();
        // i = 1..=4 in all 4 rows.
        assert_eq!(r.count(true), 16);
        assert!(!r.at(0, 0, 0) && r.at(4, 1, 1) && !r.at(6, 0, 0));
        assert!(region_grow(&img, [0, 0, 0], 1.0, 7.0, Connectivity::Six).is_err());
        assert!(region_grow(&img, [2, 0, 0], 7.0, 1.0, Connectivity::Six).is_err());
    }

    #[test]
    fn cavities_closed_and_open() {
        // A hollow 5³ shell (inner 3³ cavity) inside a 7³ grid.
        let shell = |i: usize, j: usize, k: usize| {
            let c = [i, j, k];
            c.iter().all(|&x| (1..=5).contains(&x)) && c.iter().any(|&x| x == 1 || x == 5)
        };
        let m = mask_from([7, 7, 7], S, shell);
        let f = fill_cavities(&m);
        assert_eq!(f.count(true), 125);
        assert!(f.at(3, 3, 3) && !f.at(0, 0, 0));
        // Drill a hole through the wall at (3,3,1): the cavity now touches the outside.
        let mut open = m.clone();
        open.set(3, 3, 1, false);
        assert_eq!(fill_cavities(&open), open);
        // A diagonal gap does not connect 6-connected background.
        let mut diag = m.clone();
        diag.set(1, 1, 1, false);
        assert_eq!(fill_cavities(&diag).count(true), 124);
    }

    #[test]
    fn slice_hole_filling_fills_an_open_tube() {
        // A square tube along z, open at both ends.
        let m = mask_from([5, 5, 4], S, |i, j, _| {
            (1..=3).contains(&i) && (1..=3).contains(&j) && (i != 2 || j != 2)
        });
        assert_eq!(fill_cavities(&m), m);
        let f = fill_holes_slices(&m, 2).unwrap();
        assert_eq!(f.count(true), 36);
        assert!(f.at(2, 2, 0) && f.at(2, 2, 3));
        // Along x the slices see no closed hole.
        assert_eq!(fill_holes_slices(&m, 0).unwrap(), m);
        assert!(fill_holes_slices(&m, 3).is_err());
    }
}
