//! Label volumes: masks of labels, merging, painting, and label-aware smoothing and
//! resampling.
//!
//! # Label-aware smoothing and resampling
//!
//! Smoothing or resampling a label volume cannot interpolate the ids themselves. Instead,
//! for every label `l` present, its indicator `χ_l` (1 on `l`, 0 elsewhere) is smoothed by a
//! Gaussian `G_σ` and sampled trilinearly at the target voxel centres `x`, and each target
//! voxel takes the arg-max
//!
//! ```text
//! L(x) = argmax_l  (G_σ * χ_l)(x)            ties → the lower id
//! ```
//!
//! Labels are processed one at a time (ascending id) against a running pair of target-grid
//! volumes (best value `f32`, best label `u8`), so memory is two target-size volumes plus
//! one smoothed indicator, never one volume per label. Each indicator is smoothed only on
//! its bounding box grown by `⌈6σ/s_a⌉ + 5` voxels (beyond which the smoothed indicator is
//! below the filter's tail, `≈ 10⁻⁴`, and cannot win an arg-max since the smoothed
//! indicators sum to 1), and the smoothed indicator is evaluated only on the lines the
//! target sampling reads (the separable passes run x, y, z; the y pass only on the sampled
//! x-columns, the z pass only on the sampled (x, y) columns; bit-identical to smoothing the
//! whole box), so the cost is about the sum of the labels' padded bounding-box volumes
//! (one pass), plus a fraction `≈ 2/r` of it for a downsampling ratio `r`.

use nalgebra::{Matrix4, Vector4};
use rayon::prelude::*;
use serde::Serialize;

use super::filters::{check_sigma, Kernel1d, LANE_BLOCK};
use crate::image::{ImageError, LabelVolume, Mask, Volume};

/// The mask of voxels labelled `id`.
pub fn label_mask<T: Copy + PartialEq>(labels: &Volume<T>, id: T) -> Mask {
    labels.map(|&l| l == id)
}

/// `labels` with every id in `from` replaced by `to` (e.g. white + grey matter → brain, as
/// in paper Fig. 7).
pub fn merge_labels<T: Copy + PartialEq>(labels: &Volume<T>, from: &[T], to: T) -> Volume<T> {
    labels.map(|&l| if from.contains(&l) { to } else { l })
}

/// Paint `id` into `labels` at every voxel of `mask` whose current label `c` satisfies
/// `may_overwrite(c)` (e.g. `|c| c == 0` paints into background only). Returns the number
/// of voxels changed. Fails with [`ImageError::GridMismatch`] if the grids differ.
pub fn paint<T: Copy + PartialEq>(
    labels: &mut Volume<T>,
    mask: &Mask,
    id: T,
    may_overwrite: impl Fn(T) -> bool,
) -> Result<usize, ImageError> {
    labels.require_same_grid(mask, "paint")?;
    let mut n = 0;
    for (l, &m) in labels.data_mut().iter_mut().zip(mask.data()) {
        if m && *l != id && may_overwrite(*l) {
            *l = id;
            n += 1;
        }
    }
    Ok(n)
}

/// Options of [`resample_labels`].
#[derive(Clone, Debug, PartialEq)]
pub struct ResampleOptions {
    /// Gaussian sigma (m) of the indicator smoothing; `None` = half the largest of the old
    /// and new spacings. `Some(0.0)` = no smoothing (trilinear indicators only).
    pub sigma_m: Option<f64>,
    /// If a label present in the input would vanish or lose more than `tolerance` of its
    /// volume, add its *ridge* voxels: the
    /// target voxels where its sampled smoothed indicator is at least half its maximum and
    /// a local maximum along some axis (`≥` both neighbours, `>` at least one; so a thin
    /// sheet comes back as a one-voxel sheet, a thin tube as a line). Rescued
    /// voxels are never taken from another rescued label nor from a label's last voxel, so
    /// every input label keeps ≥ 1 voxel unless the target grid has too few voxels.
    pub preserve_thin: bool,
    /// Relative volume change beyond which a label is flagged in the report (default 0.2).
    pub tolerance: f64,
}

impl Default for ResampleOptions {
    fn default() -> Self {
        Self {
            sigma_m: None,
            preserve_thin: false,
            tolerance: 0.2,
        }
    }
}

/// What resampling did to one label.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LabelChange {
    /// The label id.
    pub label: u8,
    /// Voxels before.
    pub voxels_before: usize,
    /// Voxels after.
    pub voxels_after: usize,
    /// Volume before, m³.
    pub volume_before_m3: f64,
    /// Volume after, m³.
    pub volume_after_m3: f64,
    /// `(after − before) / before`.
    pub relative_change: f64,
    /// Present before, absent after.
    pub vanished: bool,
    /// Vanished, or `|relative_change|` above the tolerance.
    pub flagged: bool,
    /// Voxels were given back by [`ResampleOptions::preserve_thin`].
    pub rescued: bool,
}

/// The outcome of [`resample_labels`]: the target grid and, per input label, its volume
/// before and after.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResampleReport {
    /// Target dims.
    pub dims: [usize; 3],
    /// Target spacing, m.
    pub spacing: [f64; 3],
    /// Sigma used, m.
    pub sigma_m: f64,
    /// Relative volume-change tolerance used for flagging.
    pub tolerance: f64,
    /// One entry per label present in the input, ascending id.
    pub labels: Vec<LabelChange>,
}

impl ResampleReport {
    /// The flagged labels (vanished or changed by more than the tolerance).
    pub fn flagged(&self) -> Vec<&LabelChange> {
        self.labels.iter().filter(|c| c.flagged).collect()
    }

    /// Ids of the labels that vanished.
    pub fn vanished(&self) -> Vec<u8> {
        self.labels
            .iter()
            .filter(|c| c.vanished)
            .map(|c| c.label)
            .collect()
    }
}

impl std::fmt::Display for ResampleReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "resampled to {:?} voxels of {:?} m, sigma {:e} m; flag beyond {:.0} %",
            self.dims,
            self.spacing,
            self.sigma_m,
            100.0 * self.tolerance
        )?;
        writeln!(
            f,
            "label  voxels_before  voxels_after  volume_before_m3  volume_after_m3  change"
        )?;
        for c in &self.labels {
            writeln!(
                f,
                "{:5}  {:13}  {:12}  {:16.6e}  {:15.6e}  {:+6.1} %{}{}",
                c.label,
                c.voxels_before,
                c.voxels_after,
                c.volume_before_m3,
                c.volume_after_m3,
                100.0 * c.relative_change,
                if c.vanished {
                    "  VANISHED"
                } else if c.flagged {
                    "  FLAGGED"
                } else {
                    ""
                },
                if c.rescued { " (rescued)" } else { "" },
            )?;
        }
        Ok(())
    }
}

/// Trilinear sampling table of one axis: target index → (old i0, old i1, weight of i1).
struct AxisMap {
    i0: Vec<usize>,
    i1: Vec<usize>,
    f: Vec<f32>,
}

impl AxisMap {
    /// Target voxel `t` sits at old fractional index `c + t·step`, clamped to the grid.
    fn new(n_old: usize, n_new: usize, c: f64, step: f64) -> Self {
        let mut m = AxisMap {
            i0: Vec::with_capacity(n_new),
            i1: Vec::with_capacity(n_new),
            f: Vec::with_capacity(n_new),
        };
        let top = (n_old - 1) as f64;
        for t in 0..n_new {
            let u = (c + t as f64 * step).clamp(0.0, top);
            let i0 = (u.floor() as usize).min(n_old.saturating_sub(2));
            let i1 = (i0 + 1).min(n_old - 1);
            m.i0.push(i0);
            m.i1.push(i1);
            m.f.push(if i1 == i0 {
                0.0
            } else {
                (u - i0 as f64) as f32
            });
        }
        m
    }

    /// The contiguous target range whose samples lie within old indices `[lo, hi]`.
    fn range(&self, lo: usize, hi: usize) -> (usize, usize) {
        let start = self.i0.partition_point(|&x| x < lo);
        let end = self.i1.partition_point(|&x| x <= hi);
        (start, end.max(start))
    }
}

/// A smoothed indicator, known only where the target grid samples it: on the old-grid
/// indices `idx[a]` (ascending) of each axis that trilinear sampling of the target voxels
/// `t ∈ range[a]` reads, stored `data[(iy·|idx_z| + iz)·|idx_x| + ix]`.
struct Crop {
    /// Target index range `[start, end)` per axis whose samples lie in the padded box.
    range: [(usize, usize); 3],
    /// Per axis and target `t` (offset by `range[a].0`): positions in `idx[a]` of the old
    /// indices `i0`, `i1` of the [`AxisMap`].
    pos: [Vec<[u32; 2]>; 3],
    /// Lengths of the needed index lists `idx[a]`.
    n: [usize; 3],
    data: Vec<f32>,
}

impl Crop {
    /// Trilinear sample at target voxel `t` (inside `range`), the same arithmetic as on
    /// the full smoothed box.
    #[inline]
    fn sample(&self, maps: &[AxisMap; 3], t: [usize; 3]) -> f32 {
        let [nx, _, nz] = self.n;
        let [px, py, pz] = [0, 1, 2].map(|a| self.pos[a][t[a] - self.range[a].0]);
        let [x0, x1] = px.map(|p| p as usize);
        let [y0, y1] = py.map(|p| p as usize);
        let [z0, z1] = pz.map(|p| p as usize);
        let (fx, fy, fz) = (maps[0].f[t[0]], maps[1].f[t[1]], maps[2].f[t[2]]);
        let d = &self.data;
        let at = |x: usize, y: usize, z: usize| d[x + nx * (z + nz * y)];
        let lerp = |a: f32, b: f32, w: f32| a + w * (b - a);
        let c00 = lerp(at(x0, y0, z0), at(x1, y0, z0), fx);
        let c10 = lerp(at(x0, y1, z0), at(x1, y1, z0), fx);
        let c01 = lerp(at(x0, y0, z1), at(x1, y0, z1), fx);
        let c11 = lerp(at(x0, y1, z1), at(x1, y1, z1), fx);
        lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
    }
}

/// Voxel counts and bounding boxes of every label (`bbox[l] = [min, max]` voxel index
/// per axis; `[usize::MAX; 3], [0; 3]` for an absent label). Rows are read as runs of
/// equal labels; z-slices in parallel, merged by sums and min/max (exact, any order).
fn label_stats(labels: &LabelVolume) -> ([usize; 256], Vec<[[usize; 3]; 2]>) {
    let [nx, ny, _] = labels.dims();
    let empty = || ([0usize; 256], vec![[[usize::MAX; 3], [0usize; 3]]; 256]);
    let merge = |(mut c, mut b): ([usize; 256], Vec<[[usize; 3]; 2]>),
                 (c2, b2): ([usize; 256], Vec<[[usize; 3]; 2]>)| {
        for l in 0..256 {
            c[l] += c2[l];
            for a in 0..3 {
                b[l][0][a] = b[l][0][a].min(b2[l][0][a]);
                b[l][1][a] = b[l][1][a].max(b2[l][1][a]);
            }
        }
        (c, b)
    };
    labels
        .data()
        .par_chunks(nx * ny)
        .enumerate()
        .fold(empty, |(mut counts, mut bbox), (k, slice)| {
            for (j, row) in slice.chunks_exact(nx).enumerate() {
                let mut i = 0;
                while i < nx {
                    let l = row[i];
                    let start = i;
                    while i < nx && row[i] == l {
                        i += 1;
                    }
                    let l = l as usize;
                    counts[l] += i - start;
                    let b = &mut bbox[l];
                    for (a, (lo, hi)) in [(start, i - 1), (j, j), (k, k)].into_iter().enumerate() {
                        b[0][a] = b[0][a].min(lo);
                        b[1][a] = b[1][a].max(hi);
                    }
                }
            }
            (counts, bbox)
        })
        .reduce(empty, merge)
}

/// The padded box `[lo, hi]` (old grid, inclusive) on which the indicator of a label with
/// bounding box `bbox` is smoothed: `⌈6σ/s_a⌉ + 5` voxels of margin, clipped to the grid.
fn padded_box(
    dims: [usize; 3],
    s: [f64; 3],
    bbox: [[usize; 3]; 2],
    sigma_m: f64,
) -> ([usize; 3], [usize; 3]) {
    let mut lo = [0; 3];
    let mut hi = [0; 3];
    for a in 0..3 {
        let pad = (6.0 * sigma_m / s[a]).ceil() as usize + 5;
        lo[a] = bbox[0][a].saturating_sub(pad);
        hi[a] = (bbox[1][a] + pad).min(dims[a] - 1);
    }
    (lo, hi)
}

/// The indicator of `l` smoothed by `sigma_m` on its padded box ([`padded_box`]), evaluated
/// only where the target grid of `maps` samples it; `None` when no target voxel samples
/// the box.
///
/// The Gaussian is separable and its passes run x, then y, then z, each on whole lines of
/// the box as [`gaussian`](super::gaussian) does, so each value is bit-identical to
/// smoothing the whole box; but the y pass runs only on the x-columns that sampling reads
/// (`idx_x`, about `2 n'_x` of `n_x` when downsampling), and the z pass only on the
/// `(idx_x, idx_y)` columns, so the cost is about `N_box (1 + 2/r + 4/r²)` line-filter
/// steps for a downsampling ratio `r ≥ 2` instead of `3 N_box`. Lines of the indicator with
/// no voxel of `l` are zero and skipped (the filter maps zeros to zeros exactly). The y and
/// z passes filter whole rows of lines at once ([`Kernel1d::apply_lanes`]). z-slices (x and
/// y passes) and y-rows (z pass) run in parallel, each value computed by one task.
fn smoothed_samples(
    labels: &LabelVolume,
    l: u8,
    bbox: [[usize; 3]; 2],
    sigma_m: f64,
    maps: &[AxisMap; 3],
) -> Option<Crop> {
    let dims = labels.dims();
    let s = labels.spacing();
    let (lo, hi) = padded_box(dims, s, bbox, sigma_m);
    let range = [0, 1, 2].map(|a| maps[a].range(lo[a], hi[a]));
    if range.iter().any(|r| r.1 <= r.0) {
        return None;
    }
    // The old indices sampling reads (relative to `lo`), and each target's positions in them.
    let mut idx: [Vec<usize>; 3] = Default::default();
    let mut pos: [Vec<[u32; 2]>; 3] = Default::default();
    for a in 0..3 {
        let (t0, t1) = range[a];
        let m = &maps[a];
        let mut v: Vec<usize> = (t0..t1)
            .flat_map(|t| [m.i0[t] - lo[a], m.i1[t] - lo[a]])
            .collect();
        v.sort_unstable();
        v.dedup();
        let find = |i: usize| v.binary_search(&i).expect("a sampled index") as u32;
        pos[a] = (t0..t1)
            .map(|t| [find(m.i0[t] - lo[a]), find(m.i1[t] - lo[a])])
            .collect();
        idx[a] = v;
    }
    let cd = [0, 1, 2].map(|a| hi[a] + 1 - lo[a]);
    let n = [idx[0].len(), idx[1].len(), idx[2].len()];
    let k = [0, 1, 2].map(|a| Kernel1d::for_axis(sigma_m, s[a], cd[a]));
    let src = labels.data();
    // x and y passes per z-slice: `b[(z·n_y + iy)·n_x + ix]`.
    let mut b = vec![0.0f32; cd[2] * n[1] * n[0]];
    b.par_chunks_mut(n[1] * n[0]).enumerate().for_each_init(
        || {
            (
                Vec::<usize>::with_capacity(cd[1]),
                vec![0.0f32; cd[0] * LANE_BLOCK],
                vec![0.0f32; cd[1] * n[0]],
                Vec::<f64>::new(),
            )
        },
        |(rows, lanes, slab, buf), (z, out)| {
            // `l` occurs only within its bounding box: the x-span `xb` of a row (relative
            // to `lo`), and rows whose y and z lie in the box.
            let xb = bbox[0][0] - lo[0]..bbox[1][0] + 1 - lo[0];
            let row_at = |y: usize| {
                let base = lo[0] + dims[0] * (lo[1] + y + dims[1] * (lo[2] + z));
                &src[base + xb.start..base + xb.end]
            };
            rows.clear();
            if (bbox[0][2]..=bbox[1][2]).contains(&(lo[2] + z)) {
                let yb = bbox[0][1] - lo[1]..bbox[1][1] + 1 - lo[1];
                rows.extend(yb.filter(|&y| row_at(y).contains(&l)));
            }
            if rows.is_empty() {
                return;
            }
            slab.fill(0.0);
            // x pass: up to LANE_BLOCK rows at once, transposed to `lanes[x·w + j]`.
            for group in rows.chunks(LANE_BLOCK) {
                let w = group.len();
                let t = &mut lanes[..cd[0] * w];
                t.fill(0.0);
                for (j, &y) in group.iter().enumerate() {
                    for (x, &v) in xb.clone().zip(row_at(y)) {
                        t[x * w + j] = if v == l { 1.0 } else { 0.0 };
                    }
                }
                if let Some(kx) = &k[0] {
                    kx.apply_lanes(t, w, buf);
                }
                for (j, &y) in group.iter().enumerate() {
                    let dst = &mut slab[y * n[0]..(y + 1) * n[0]];
                    for (o, &i) in dst.iter_mut().zip(&idx[0]) {
                        *o = t[i * w + j];
                    }
                }
            }
            if let Some(ky) = &k[1] {
                ky.apply_lanes(slab, n[0], buf);
            }
            for (iy, &y) in idx[1].iter().enumerate() {
                out[iy * n[0]..(iy + 1) * n[0]].copy_from_slice(&slab[y * n[0]..(y + 1) * n[0]]);
            }
        },
    );
    // z pass per sampled y: `data[(iy·n_z + iz)·n_x + ix]`.
    let mut data = vec![0.0f32; n[1] * n[2] * n[0]];
    data.par_chunks_mut(n[2] * n[0]).enumerate().for_each_init(
        || (vec![0.0f32; cd[2] * n[0]], Vec::<f64>::new()),
        |(col, buf), (iy, out)| {
            for z in 0..cd[2] {
                let r = (z * n[1] + iy) * n[0];
                col[z * n[0]..(z + 1) * n[0]].copy_from_slice(&b[r..r + n[0]]);
            }
            if col.iter().all(|&v| v == 0.0) {
                return;
            }
            if let Some(kz) = &k[2] {
                kz.apply_lanes(col, n[0], buf);
            }
            for (iz, &z) in idx[2].iter().enumerate() {
                out[iz * n[0]..(iz + 1) * n[0]].copy_from_slice(&col[z * n[0]..(z + 1) * n[0]]);
            }
        },
    );
    Some(Crop {
        range,
        pos,
        n,
        data,
    })
}

/// The per-label arg-max on the target grid described by `maps`; returns the target labels
/// and the ids rescued. `rescue_below = Some(f)`: rescue (add ridge voxels to) every label
/// that ends with no voxel or fewer than `f ×` its input voxel count.
fn relabel(
    labels: &LabelVolume,
    dims: [usize; 3],
    maps: &[AxisMap; 3],
    sigma_m: f64,
    rescue_below: Option<f64>,
) -> (Vec<u8>, Vec<u8>) {
    let (counts, bbox) = label_stats(labels);
    let n = dims[0] * dims[1] * dims[2];
    let nxy = dims[0] * dims[1];
    let mut best_val = vec![f32::NEG_INFINITY; n];
    let mut best_lab = vec![0u8; n];
    for l in 0..=255u8 {
        if counts[l as usize] == 0 {
            continue;
        }
        let Some(crop) = smoothed_samples(labels, l, bbox[l as usize], sigma_m, maps) else {
            continue;
        };
        let r = crop.range;
        best_val
            .par_chunks_mut(nxy)
            .zip(best_lab.par_chunks_mut(nxy))
            .enumerate()
            .filter(|(k, _)| *k >= r[2].0 && *k < r[2].1)
            .for_each(|(k, (bv, bl))| {
                for j in r[1].0..r[1].1 {
                    for i in r[0].0..r[0].1 {
                        let v = crop.sample(maps, [i, j, k]);
                        let idx = i + dims[0] * j;
                        if v > bv[idx] {
                            bv[idx] = v;
                            bl[idx] = l;
                        }
                    }
                }
            });
    }
    drop(best_val);
    let mut rescued = Vec::new();
    let Some(fraction) = rescue_below else {
        return (best_lab, rescued);
    };
    let mut after = [0usize; 256];
    for &l in &best_lab {
        after[l as usize] += 1;
    }
    let mut taken = vec![false; 0];
    for l in 0..=255u8 {
        let (before, now) = (counts[l as usize], after[l as usize]);
        if before == 0 || (now > 0 && now as f64 >= fraction * before as f64) {
            continue;
        }
        if taken.is_empty() {
            taken = vec![false; n];
        }
        let Some(crop) = smoothed_samples(labels, l, bbox[l as usize], sigma_m, maps) else {
            continue;
        };
        let r = crop.range;
        let bd = [r[0].1 - r[0].0, r[1].1 - r[1].0, r[2].1 - r[2].0];
        let mut vals = Vec::with_capacity(bd[0] * bd[1] * bd[2]);
        for k in r[2].0..r[2].1 {
            for j in r[1].0..r[1].1 {
                for i in r[0].0..r[0].1 {
                    vals.push(crop.sample(maps, [i, j, k]));
                }
            }
        }
        let max = vals.iter().copied().fold(0.0f32, f32::max);
        if max <= 0.0 {
            continue;
        }
        // A neighbour outside the target grid replicates `v`; one outside the box but in
        // the grid lies beyond the filter's reach, value 0.
        let at = |c: [isize; 3], v: f32| -> f32 {
            if (0..3)
                .any(|a| c[a] + (r[a].0 as isize) < 0 || c[a] + r[a].0 as isize >= dims[a] as isize)
            {
                v
            } else if (0..3).all(|a| c[a] >= 0 && (c[a] as usize) < bd[a]) {
                vals[c[0] as usize + bd[0] * (c[1] as usize + bd[1] * c[2] as usize)]
            } else {
                0.0
            }
        };
        for (bi, &v) in vals.iter().enumerate() {
            if v < 0.5 * max {
                continue;
            }
            let c = [
                (bi % bd[0]) as isize,
                ((bi / bd[0]) % bd[1]) as isize,
                (bi / (bd[0] * bd[1])) as isize,
            ];
            // A ridge: a local maximum along some axis, strict on at least one side.
            let ridge = (0..3).any(|a| {
                let mut m = c;
                let mut p = c;
                m[a] -= 1;
                p[a] += 1;
                let (lm, lp) = (at(m, v), at(p, v));
                v >= lm && v >= lp && (v > lm || v > lp)
            });
            if !ridge {
                continue;
            }
            let g = (c[0] as usize + r[0].0)
                + dims[0] * ((c[1] as usize + r[1].0) + dims[1] * (c[2] as usize + r[2].0));
            let owner = best_lab[g] as usize;
            if taken[g] || after[owner] <= 1 {
                continue;
            }
            after[owner] -= 1;
            after[l as usize] += 1;
            best_lab[g] = l;
            taken[g] = true;
        }
        if after[l as usize] > now {
            rescued.push(l);
        }
    }
    (best_lab, rescued)
}

/// Label-aware smoothing on the same grid: each voxel takes the label whose
/// Gaussian-smoothed (sigma `sigma_m`, metres) indicator is largest there (ties → lower
/// id); see the module documentation. Thin structures (thinner than about σ) may vanish;
/// use [`resample_labels`] with the same spacing for a report and `preserve_thin`.
/// Fails if `sigma_m` is negative, not finite or above ten times the volume's extent.
pub fn smooth_labels(labels: &LabelVolume, sigma_m: f64) -> Result<LabelVolume, ImageError> {
    check_sigma("label smoothing sigma", labels, sigma_m)?;
    let dims = labels.dims();
    let maps = [0, 1, 2].map(|a| AxisMap::new(dims[a], dims[a], 0.0, 1.0));
    let (data, _) = relabel(labels, dims, &maps, sigma_m, None);
    Volume::from_vec(dims, *labels.affine(), data)
}

/// The largest target grid [`resample_labels`] will build, in voxels.
pub const RESAMPLE_MAX_VOXELS: usize = 1 << 30;

/// Label-aware resampling to voxel spacing `new_spacing` (metres, per voxel axis).
///
/// Target grid: `n'_a = max(1, round(n_a s_a / s'_a))` voxels along each axis, the same
/// direction cosines, and the origin placed so that the box of voxel edges is centred on
/// the old one; it is preserved exactly when `n_a s_a / s'_a` is an integer, otherwise the
/// extent differs by less than `s'_a/2` at each side. Target voxel `t` samples the old
/// fractional index `u = −½ + (n_a s_a − n'_a s'_a)/(2 s_a) + (t + ½) s'_a / s_a`
/// (clamped to the grid: replicate boundary).
///
/// Labels: the per-label smoothed-indicator arg-max of the module documentation, with
/// sigma `options.sigma_m` (default half the largest old or new spacing, which suppresses
/// aliasing when downsampling and rounds staircases when upsampling). The report lists,
/// per input label, voxels and volume (m³) before and after, and flags labels that vanished
/// or changed volume by more than `options.tolerance`; `options.preserve_thin` rescues
/// vanishing or shrinking labels (see [`ResampleOptions`]).
///
/// Fails if a spacing is not finite and positive, sigma (as for [`smooth_labels`]) or
/// tolerance is invalid, or the
/// target grid would exceed [`RESAMPLE_MAX_VOXELS`].
pub fn resample_labels(
    labels: &LabelVolume,
    new_spacing: [f64; 3],
    options: &ResampleOptions,
) -> Result<(LabelVolume, ResampleReport), ImageError> {
    for (a, &s) in new_spacing.iter().enumerate() {
        if !(s.is_finite() && s > 0.0) {
            return Err(ImageError::InvalidArgument {
                name: "new_spacing".into(),
                reason: format!("axis {a} spacing must be finite and > 0 m, got {s}"),
            });
        }
    }
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(ImageError::InvalidArgument {
            name: "tolerance".into(),
            reason: format!("must be a finite fraction ≥ 0, got {}", options.tolerance),
        });
    }
    let dims = labels.dims();
    let s = labels.spacing();
    let smax = s
        .iter()
        .chain(new_spacing.iter())
        .cloned()
        .fold(0.0, f64::max);
    let sigma_m = options.sigma_m.unwrap_or(0.5 * smax);
    check_sigma("resampling sigma", labels, sigma_m)?;
    let mut nd = [0usize; 3];
    let mut c = [0.0; 3];
    let mut total = 1.0f64;
    for a in 0..3 {
        let extent = dims[a] as f64 * s[a];
        let n = (extent / new_spacing[a]).round().max(1.0);
        total *= n;
        if total > RESAMPLE_MAX_VOXELS as f64 {
            return Err(ImageError::InvalidArgument {
                name: "new_spacing".into(),
                reason: format!(
                    "{new_spacing:?} m would give more than {RESAMPLE_MAX_VOXELS} voxels for a grid of {dims:?} voxels of {s:?} m"
                ),
            });
        }
        nd[a] = n as usize;
        c[a] = -0.5 + (extent - n * new_spacing[a]) / (2.0 * s[a]) + 0.5 * new_spacing[a] / s[a];
    }
    let maps = [0, 1, 2].map(|a| AxisMap::new(dims[a], nd[a], c[a], new_spacing[a] / s[a]));
    let a = labels.affine();
    let mut na = Matrix4::identity();
    for col in 0..3 {
        for row in 0..3 {
            na[(row, col)] = a[(row, col)] / s[col] * new_spacing[col];
        }
    }
    let o = a * Vector4::new(c[0], c[1], c[2], 1.0);
    for row in 0..3 {
        na[(row, 3)] = o[row];
    }
    // Rescue labels whose volume would fall below (1 − tolerance) of the input's.
    let rescue_below = options.preserve_thin.then(|| {
        (1.0 - options.tolerance) * labels.voxel_volume()
            / (na.fixed_view::<3, 3>(0, 0).determinant().abs())
    });
    let (data, rescued) = relabel(labels, nd, &maps, sigma_m, rescue_below);
    let out = Volume::from_vec(nd, na, data)?;

    let (before, _) = label_stats(labels);
    let mut after = [0usize; 256];
    for &l in out.data() {
        after[l as usize] += 1;
    }
    let (vb, va) = (labels.voxel_volume(), out.voxel_volume());
    let changes = (0..256)
        .filter(|&l| before[l] > 0)
        .map(|l| {
            let volume_before_m3 = before[l] as f64 * vb;
            let volume_after_m3 = after[l] as f64 * va;
            let relative_change = (volume_after_m3 - volume_before_m3) / volume_before_m3;
            let vanished = after[l] == 0;
            LabelChange {
                label: l as u8,
                voxels_before: before[l],
                voxels_after: after[l],
                volume_before_m3,
                volume_after_m3,
                relative_change,
                vanished,
                flagged: vanished || relative_change.abs() > options.tolerance,
                rescued: rescued.contains(&(l as u8)),
            }
        })
        .collect();
    let report = ResampleReport {
        dims: nd,
        spacing: out.spacing(),
        sigma_m,
        tolerance: options.tolerance,
        labels: changes,
    };
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::axis_aligned_affine;

    fn vol(dims: [usize; 3], s: [f64; 3], f: impl Fn(usize, usize, usize) -> u8) -> LabelVolume {
        let mut v = Volume::new(dims, axis_aligned_affine(s, [0.01, -0.02, 0.03]), 0u8).unwrap();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    v.set(i, j, k, f(i, j, k));
                }
            }
        }
        v
    }

    /// Labels 0..=5 in blobs, a one-voxel sheet and scattered voxels (deterministic).
    fn phantom(dims: [usize; 3], s: [f64; 3]) -> LabelVolume {
        let mut rng = super::super::test_util::Rng(11);
        let noise: Vec<f64> = (0..dims[0] * dims[1] * dims[2])
            .map(|_| rng.uniform())
            .collect();
        vol(dims, s, |i, j, k| {
            let (x, y, z) = (i as f64, j as f64, k as f64);
            let r2 = (x - 12.0).powi(2) + (y - 10.0).powi(2) + (z - 9.0).powi(2);
            if noise[i + dims[0] * (j + dims[1] * k)] < 0.01 {
                5
            } else if k == 4 && i > 3 {
                4
            } else if r2 < 25.0 {
                2
            } else if r2 < 49.0 {
                3
            } else if i > 20 {
                1
            } else {
                0
            }
        })
    }

    #[test]
    fn label_stats_counts_and_boxes() {
        let v = phantom([29, 23, 19], [1e-3; 3]);
        let (counts, bbox) = label_stats(&v);
        let mut c = [0usize; 256];
        let mut b = vec![[[usize::MAX; 3], [0usize; 3]]; 256];
        for idx in 0..v.len() {
            let l = v.data()[idx] as usize;
            let p = v.coords(idx);
            c[l] += 1;
            for a in 0..3 {
                b[l][0][a] = b[l][0][a].min(p[a]);
                b[l][1][a] = b[l][1][a].max(p[a]);
            }
        }
        assert_eq!(counts, c);
        assert_eq!(bbox, b);
        assert_eq!(bbox[4], [[4, 0, 4], [28, 22, 4]]);
        assert!(counts[6..].iter().all(|&n| n == 0) && bbox[6][0] == [usize::MAX; 3]);
    }

    /// The indicator of `l` smoothed on the whole padded box (the definition): the box's
    /// low corner, dims and values.
    fn reference_box(
        labels: &LabelVolume,
        l: u8,
        bbox: [[usize; 3]; 2],
        sigma_m: f64,
    ) -> ([usize; 3], [usize; 3], Vec<f32>) {
        let (lo, hi) = padded_box(labels.dims(), labels.spacing(), bbox, sigma_m);
        let cd = [0, 1, 2].map(|a| hi[a] + 1 - lo[a]);
        let mut data = vec![0.0f32; cd[0] * cd[1] * cd[2]];
        for z in 0..cd[2] {
            for y in 0..cd[1] {
                for x in 0..cd[0] {
                    let v = labels.at(lo[0] + x, lo[1] + y, lo[2] + z);
                    data[x + cd[0] * (y + cd[1] * z)] = if v == l { 1.0 } else { 0.0 };
                }
            }
        }
        let affine = axis_aligned_affine(labels.spacing(), [0.0; 3]);
        let mut box_vol = Volume::from_vec(cd, affine, data).unwrap();
        super::super::filters::gaussian_in_place(&mut box_vol, sigma_m);
        (lo, cd, box_vol.into_data())
    }

    /// Trilinear sample of a [`reference_box`] at target voxel `t`.
    fn reference_sample(
        (lo, cd, d): &([usize; 3], [usize; 3], Vec<f32>),
        maps: &[AxisMap; 3],
        t: [usize; 3],
    ) -> f32 {
        let at = |x: usize, y: usize, z: usize| d[x + cd[0] * (y + cd[1] * z)];
        let lerp = |a: f32, b: f32, w: f32| a + w * (b - a);
        let [x0, y0, z0] = [0, 1, 2].map(|a| maps[a].i0[t[a]] - lo[a]);
        let [x1, y1, z1] = [0, 1, 2].map(|a| maps[a].i1[t[a]] - lo[a]);
        let (fx, fy, fz) = (maps[0].f[t[0]], maps[1].f[t[1]], maps[2].f[t[2]]);
        let c00 = lerp(at(x0, y0, z0), at(x1, y0, z0), fx);
        let c10 = lerp(at(x0, y1, z0), at(x1, y1, z0), fx);
        let c01 = lerp(at(x0, y0, z1), at(x1, y0, z1), fx);
        let c11 = lerp(at(x0, y1, z1), at(x1, y1, z1), fx);
        lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
    }

    #[test]
    fn sampled_smoothing_is_bit_identical_to_smoothing_the_whole_box() {
        // Anisotropic 1 × 1.2 × 0.9 mm voxels; same grid, down by 2, 3.3 and 8 mm, up to
        // 0.6 mm; σ from none through the FIR (< 2 voxels) to the recursion.
        let s = [1e-3, 1.2e-3, 0.9e-3];
        let v = phantom([29, 23, 19], s);
        let dims = v.dims();
        let (counts, bbox) = label_stats(&v);
        for (target, sigma_m) in [
            (None, 1.5e-3),
            (None, 3e-3),
            (Some(2e-3), 0.0),
            (Some(2e-3), 1e-3),
            (Some(3.3e-3), 1.65e-3),
            (Some(8e-3), 4e-3),
            (Some(0.6e-3), 0.6e-3),
        ] {
            let maps = [0, 1, 2].map(|a| match target {
                None => AxisMap::new(dims[a], dims[a], 0.0, 1.0),
                Some(h) => {
                    let n = ((dims[a] as f64 * s[a] / h).round() as usize).max(1);
                    let c = -0.5
                        + (dims[a] as f64 * s[a] - n as f64 * h) / (2.0 * s[a])
                        + 0.5 * h / s[a];
                    AxisMap::new(dims[a], n, c, h / s[a])
                }
            });
            for l in 0..6u8 {
                assert!(counts[l as usize] > 0, "label {l} is in the phantom");
                let b = bbox[l as usize];
                let crop = smoothed_samples(&v, l, b, sigma_m, &maps).expect("sampled");
                let whole = reference_box(&v, l, b, sigma_m);
                let mut sampled = 0;
                for k in crop.range[2].0..crop.range[2].1 {
                    for j in crop.range[1].0..crop.range[1].1 {
                        for i in crop.range[0].0..crop.range[0].1 {
                            let got = crop.sample(&maps, [i, j, k]);
                            let want = reference_sample(&whole, &maps, [i, j, k]);
                            assert_eq!(
                                got.to_bits(),
                                want.to_bits(),
                                "label {l}, target {target:?}, σ {sigma_m}: {i} {j} {k}"
                            );
                            sampled += 1;
                        }
                    }
                }
                assert!(sampled > 0);
            }
        }
        // A box no target voxel samples: a label in the first x-plane, the target grid's
        // x range shifted away by a map that starts beyond the box.
        let maps = [
            AxisMap::new(dims[0], 2, 27.0, 1.0),
            AxisMap::new(dims[1], dims[1], 0.0, 1.0),
            AxisMap::new(dims[2], dims[2], 0.0, 1.0),
        ];
        assert!(smoothed_samples(&v, 4, [[0, 0, 4], [0, 22, 4]], 0.0, &maps).is_none());
    }

    #[test]
    fn mask_merge_and_paint() {
        let v = vol([4, 1, 1], [1e-3; 3], |i, _, _| [0, 3, 4, 3][i]);
        assert_eq!(label_mask(&v, 3).data(), &[false, true, false, true]);
        let m = merge_labels(&v, &[3, 4], 7);
        assert_eq!(m.data(), &[0, 7, 7, 7]);
        let mut p = v.clone();
        let mask = Volume::from_vec([4, 1, 1], *v.affine(), vec![true, true, true, false]).unwrap();
        // Paint 9 over background and label 4 only.
        let n = paint(&mut p, &mask, 9, |c| c == 0 || c == 4).unwrap();
        assert_eq!(n, 2);
        assert_eq!(p.data(), &[9, 3, 9, 3]);
        let other = Volume::new([2, 2, 1], *v.affine(), true).unwrap();
        assert!(paint(&mut p, &other, 1, |_| true).is_err());
    }

    #[test]
    fn smoothing_keeps_a_plane_and_removes_an_isolated_voxel() {
        let v = vol([12, 10, 10], [1e-3; 3], |i, j, k| {
            if (i, j, k) == (2, 5, 5) {
                3
            } else if i < 6 {
                1
            } else {
                2
            }
        });
        let s = smooth_labels(&v, 1.5e-3).unwrap();
        assert!(s.same_grid(&v));
        for k in 0..10 {
            for j in 0..10 {
                for i in 0..12 {
                    assert_eq!(s.at(i, j, k), if i < 6 { 1 } else { 2 }, "{i} {j} {k}");
                }
            }
        }
        assert_eq!(smooth_labels(&v, 0.0).unwrap(), v);
        assert!(smooth_labels(&v, -1.0).is_err());
    }

    #[test]
    fn ties_go_to_the_lower_id_and_are_reported() {
        // Two 1 mm voxels [2, 1] resampled to one 2 mm voxel centred between them, no
        // smoothing: both indicators sample to exactly 0.5.
        let v = vol([2, 1, 1], [1e-3; 3], |i, _, _| [2, 1][i]);
        let opts = ResampleOptions {
            sigma_m: Some(0.0),
            ..Default::default()
        };
        let (r, rep) = resample_labels(&v, [2e-3, 1e-3, 1e-3], &opts).unwrap();
        assert_eq!(r.dims(), [1, 1, 1]);
        assert_eq!(r.data(), &[1]);
        assert_eq!(rep.vanished(), vec![2]);
        let l1 = &rep.labels[0];
        assert_eq!((l1.label, l1.voxels_before, l1.voxels_after), (1, 1, 1));
        assert!(
            (l1.volume_after_m3 - 2e-9).abs() < 1e-20 && (l1.relative_change - 1.0).abs() < 1e-9
        );
        assert!(l1.flagged);
        assert_eq!(rep.flagged().len(), 2);
    }

    #[test]
    fn target_grid_geometry() {
        // A rotated, shifted 10×10×10 grid of 1 mm voxels.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let mut a = Matrix4::identity();
        a[(0, 0)] = c * 1e-3;
        a[(1, 0)] = s * 1e-3;
        a[(0, 1)] = -s * 1e-3;
        a[(1, 1)] = c * 1e-3;
        a[(2, 2)] = 1e-3;
        a[(0, 3)] = 0.05;
        a[(1, 3)] = -0.01;
        a[(2, 3)] = 0.002;
        let v = Volume::new([10, 10, 10], a, 4u8).unwrap();
        let (r, _) =
            resample_labels(&v, [2e-3, 2e-3, 2.5e-3], &ResampleOptions::default()).unwrap();
        assert_eq!(r.dims(), [5, 5, 4]);
        let rs = r.spacing();
        assert!((rs[0] - 2e-3).abs() < 1e-15 && (rs[2] - 2.5e-3).abs() < 1e-15);
        // The corner of the voxel-edge box is preserved.
        let p = v.voxel_to_world([-0.5; 3]);
        let q = r.voxel_to_world([-0.5; 3]);
        let far_p = v.voxel_to_world([9.5; 3]);
        let far_q = r.voxel_to_world([4.5, 4.5, 3.5]);
        for d in 0..3 {
            assert!((p[d] - q[d]).abs() < 1e-12 && (far_p[d] - far_q[d]).abs() < 1e-12);
        }
        assert!(r.data().iter().all(|&l| l == 4));
        // Not divisible: 10 mm → 3 voxels of 3 mm, centred.
        let (r3, _) = resample_labels(&v, [3e-3; 3], &ResampleOptions::default()).unwrap();
        assert_eq!(r3.dims(), [3, 3, 3]);
        let (cp, cq) = (v.voxel_to_world([4.5; 3]), r3.voxel_to_world([1.0; 3]));
        for d in 0..3 {
            assert!((cp[d] - cq[d]).abs() < 1e-12);
        }
        assert!(resample_labels(&v, [0.0, 1e-3, 1e-3], &ResampleOptions::default()).is_err());
        assert!(resample_labels(&v, [1e-9; 3], &ResampleOptions::default()).is_err());
    }

    #[test]
    fn sphere_volume_survives_down_and_up_sampling() {
        let r = 8.0;
        let c = 15.5;
        let v = vol([32, 32, 32], [1e-3; 3], |i, j, k| {
            let d2 = (i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2);
            (d2 <= r * r) as u8 * 5
        });
        let exact = 4.0 / 3.0 * std::f64::consts::PI * (r * 1e-3).powi(3);
        let (down, rep) = resample_labels(&v, [2e-3; 3], &ResampleOptions::default()).unwrap();
        assert_eq!(down.dims(), [16, 16, 16]);
        let l5 = rep.labels.iter().find(|c| c.label == 5).unwrap();
        assert!((l5.volume_before_m3 / exact - 1.0).abs() < 0.03);
        assert!(
            l5.relative_change.abs() < 0.06,
            "change {}",
            l5.relative_change
        );
        assert!(!l5.flagged);
        let (up, rep_up) = resample_labels(&down, [1e-3; 3], &ResampleOptions::default()).unwrap();
        assert_eq!(up.dims(), [32, 32, 32]);
        assert!(rep_up.labels[1].relative_change.abs() < 0.06);
        assert_eq!(up.at(16, 16, 16), 5);
        assert_eq!(up.at(0, 0, 0), 0);
    }

    #[test]
    fn preserve_thin_keeps_a_curved_membrane() {
        // A 1 mm spherical membrane (label 6, radius 10 mm) between labels 3 and 4.
        let c = 15.5;
        let v = vol([32, 32, 32], [1e-3; 3], |i, j, k| {
            let rho =
                ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2)).sqrt();
            if rho < 10.0 {
                4
            } else if rho < 11.0 {
                6
            } else {
                3
            }
        });
        let (_, plain) = resample_labels(&v, [2e-3; 3], &ResampleOptions::default()).unwrap();
        let m = |r: &ResampleReport| r.labels.iter().find(|c| c.label == 6).unwrap().clone();
        assert!(m(&plain).relative_change < -0.2 && m(&plain).flagged);
        let opts = ResampleOptions {
            preserve_thin: true,
            ..Default::default()
        };
        let (out, kept) = resample_labels(&v, [2e-3; 3], &opts).unwrap();
        let k6 = m(&kept);
        assert!(
            k6.rescued && k6.relative_change > -0.2,
            "change {}",
            k6.relative_change
        );
        // The membrane still separates inside from outside: no 6-neighbour pair 3–4.
        for idx in 0..out.len() {
            let [i, j, k] = out.coords(idx);
            if out.data()[idx] != 4 {
                continue;
            }
            for d in [[1, 0, 0], [0, 1, 0], [0, 0, 1]] {
                for sgn in [-1isize, 1] {
                    let q = [
                        i as isize + sgn * d[0],
                        j as isize + sgn * d[1],
                        k as isize + sgn * d[2],
                    ];
                    if out.contains(q[0], q[1], q[2]) {
                        assert_ne!(out.at(q[0] as usize, q[1] as usize, q[2] as usize), 3);
                    }
                }
            }
        }
    }

    #[test]
    fn preserve_thin_rescues_a_sheet() {
        // A one-voxel sheet of label 5 at k = 14 in label 1, resampled to 3 mm: no target
        // centre (old k = 1, 4, …, 13, 16, …) falls on it.
        let v = vol(
            [30, 30, 30],
            [1e-3; 3],
            |_, _, k| if k == 14 { 5 } else { 1 },
        );
        let (plain, rep) = resample_labels(&v, [3e-3; 3], &ResampleOptions::default()).unwrap();
        assert_eq!(plain.count(5), 0);
        assert_eq!(rep.vanished(), vec![5]);
        let opts = ResampleOptions {
            preserve_thin: true,
            ..Default::default()
        };
        let (kept, rep) = resample_labels(&v, [3e-3; 3], &opts).unwrap();
        // The whole target plane nearest the sheet (k' = 4, old k = 13) becomes label 5.
        assert_eq!(kept.count(5), 100);
        for j in 0..10 {
            for i in 0..10 {
                assert_eq!(kept.at(i, j, 4), 5);
            }
        }
        let l5 = rep.labels.iter().find(|c| c.label == 5).unwrap();
        assert!(l5.rescued && !l5.vanished && l5.flagged);
        assert!(rep.vanished().is_empty());
    }
}
