//! Smoothing and rank filters: recursive Gaussian, box mean, median and binary majority.

use rayon::prelude::*;

use super::check_nonneg;
use super::lines::for_each_line;
use crate::image::{GreyVolume, ImageError, Mask, Volume};

/// Below this many voxels of sigma along an axis a sampled, normalised FIR Gaussian
/// (radius `⌈4σ⌉`, at most 17 taps) is used: as cheap as the recursion and exact.
const IIR_MIN_SIGMA_VOXELS: f64 = 2.0;

/// The Young & van Vliet (1995) recursion coefficients `(B, a1, a2, a3)` for the shape
/// parameter `q`: the causal pass is `w[n] = B x[n] + a1 w[n−1] + a2 w[n−2] + a3 w[n−3]`,
/// the anti-causal pass the same recurrence run backwards on `w`, with
/// `b0 = 1.57825 + 2.44413q + 1.4281q² + 0.422205q³`, `b1 = 2.44413q + 2.85619q² +
/// 1.26661q³`, `b2 = −(1.4281q² + 1.26661q³)`, `b3 = 0.422205q³`, `a_k = b_k/b0`,
/// `B = 1 − a1 − a2 − a3` (unit DC gain).
fn yvv_coefficients(q: f64) -> (f64, f64, f64, f64) {
    let q2 = q * q;
    let q3 = q2 * q;
    let b0 = 1.57825 + 2.44413 * q + 1.4281 * q2 + 0.422205 * q3;
    let b1 = 2.44413 * q + 2.85619 * q2 + 1.26661 * q3;
    let b2 = -(1.4281 * q2 + 1.26661 * q3);
    let b3 = 0.422205 * q3;
    let (a1, a2, a3) = (b1 / b0, b2 / b0, b3 / b0);
    (1.0 - (a1 + a2 + a3), a1, a2, a3)
}

/// Variance (voxels²) of the impulse response of the causal + anti-causal pair, in closed
/// form: for the causal response `h` with generating function `B / (1 − Σ a_k e^{kt})`,
/// the cumulants give `mean = Σ k a_k / B` and `var = Σ k² a_k / B + mean²`; the
/// anti-causal pass adds the same variance.
fn yvv_variance(q: f64) -> f64 {
    let (b, a1, a2, a3) = yvv_coefficients(q);
    let m1 = (a1 + 2.0 * a2 + 3.0 * a3) / b;
    let m2 = (a1 + 4.0 * a2 + 9.0 * a3) / b;
    2.0 * (m2 + m1 * m1)
}

/// The `q` whose recursion has impulse-response variance exactly `sigma²` (voxels), by
/// bisection (the variance increases with `q`). The paper's fitted `q(σ)` gives a
/// response 10–13 % wider than `σ` for σ ≥ 2 (measured), hence this calibration.
fn yvv_q(sigma: f64) -> f64 {
    let target = sigma * sigma;
    let (mut lo, mut hi) = (0.0, 2.0 * sigma + 5.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if yvv_variance(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// One axis of the Gaussian: recursive for `sigma ≥ IIR_MIN_SIGMA_VOXELS`, FIR below.
#[derive(Clone)]
pub(crate) enum Kernel1d {
    Iir { b: f64, a: [f64; 3], pad: usize },
    Fir { taps: Vec<f64> },
}

impl Kernel1d {
    fn new(sigma: f64) -> Self {
        if sigma >= IIR_MIN_SIGMA_VOXELS {
            let (b, a1, a2, a3) = yvv_coefficients(yvv_q(sigma));
            Kernel1d::Iir {
                b,
                a: [a1, a2, a3],
                pad: (6.0 * sigma).ceil() as usize + 4,
            }
        } else {
            let r = (4.0 * sigma).ceil().max(1.0) as usize;
            let mut taps: Vec<f64> = (0..=2 * r)
                .map(|t| {
                    let x = t as f64 - r as f64;
                    (-x * x / (2.0 * sigma * sigma)).exp()
                })
                .collect();
            let s: f64 = taps.iter().sum();
            taps.iter_mut().for_each(|t| *t /= s);
            Kernel1d::Fir { taps }
        }
    }

    /// The kernel [`gaussian`] applies along an axis of `n` voxels of spacing `spacing_m`
    /// for `sigma_m` (σ = `sigma_m / spacing_m` voxels), or `None` where it leaves that axis
    /// as it is (`sigma_m = 0`, σ < 10⁻³ voxel, or a single voxel).
    pub(crate) fn for_axis(sigma_m: f64, spacing_m: f64, n: usize) -> Option<Self> {
        let sigma = sigma_m / spacing_m;
        if sigma_m == 0.0 || sigma < 1e-3 || n == 1 {
            return None;
        }
        Some(Kernel1d::new(sigma))
    }

    /// Filter `line` in place with replicate (constant-extension) boundaries.
    pub(crate) fn apply(&self, line: &mut [f32], buf: &mut Vec<f64>) {
        let n = line.len();
        match self {
            Kernel1d::Iir { b, a, pad } => {
                // Causal pass over the line and `pad` replicated samples beyond its end; the
                // initial state x[0] is the exact steady state of a constant extension.
                buf.clear();
                let x0 = line[0] as f64;
                let xl = line[n - 1] as f64;
                let (mut w1, mut w2, mut w3) = (x0, x0, x0);
                let ext = line
                    .iter()
                    .map(|&x| x as f64)
                    .chain(std::iter::repeat_n(xl, *pad));
                for x in ext {
                    let w = b * x + a[0] * w1 + a[1] * w2 + a[2] * w3;
                    buf.push(w);
                    w3 = w2;
                    w2 = w1;
                    w1 = w;
                }
                // Anti-causal pass, started from the steady state at the padded end.
                let wl = buf[n + pad - 1];
                let (mut y1, mut y2, mut y3) = (wl, wl, wl);
                for t in (0..n + pad).rev() {
                    let y = b * buf[t] + a[0] * y1 + a[1] * y2 + a[2] * y3;
                    if t < n {
                        line[t] = y as f32;
                    }
                    y3 = y2;
                    y2 = y1;
                    y1 = y;
                }
            }
            Kernel1d::Fir { taps } => {
                // Replicate-padded copy, then a clamp-free dot product per output.
                let r = taps.len() / 2;
                buf.clear();
                buf.extend(std::iter::repeat_n(line[0] as f64, r));
                buf.extend(line.iter().map(|&x| x as f64));
                buf.extend(std::iter::repeat_n(line[n - 1] as f64, r));
                for (out, win) in line.iter_mut().zip(buf.windows(taps.len())) {
                    *out = win.iter().zip(taps).map(|(x, w)| x * w).sum::<f64>() as f32;
                }
            }
        }
    }
}

impl Kernel1d {
    /// [`Kernel1d::apply`] on each of the `lanes` interleaved lines of `data`: line `l` is
    /// `data[t·lanes + l]`, `t = 0..data.len()/lanes`. The same arithmetic, in the same
    /// order, per line as [`Kernel1d::apply`], so the result is bit-identical to filtering
    /// each line alone; running across lanes (blocks of [`LANE_BLOCK`]) lets the compiler
    /// vectorise what is one latency-bound recursion per line. `buf` is scratch.
    pub(crate) fn apply_lanes(&self, data: &mut [f32], lanes: usize, buf: &mut Vec<f64>) {
        if lanes == 0 || data.is_empty() {
            return;
        }
        debug_assert_eq!(data.len() % lanes, 0);
        let n = data.len() / lanes;
        for l0 in (0..lanes).step_by(LANE_BLOCK) {
            let bw = LANE_BLOCK.min(lanes - l0);
            match self {
                Kernel1d::Iir { b, a, pad } => {
                    // Rows of `buf` (each `bw` lanes): 3 of initial state x[0], then w[t]
                    // for t = 0..n+pad, then 3 of the anti-causal initial state; the
                    // anti-causal pass overwrites w[t] by y[t] going backwards.
                    let nb = n + pad;
                    buf.clear();
                    buf.resize((nb + 6) * bw, 0.0);
                    for r in 0..3 {
                        for (o, &x) in buf[r * bw..(r + 1) * bw].iter_mut().zip(&data[l0..l0 + bw])
                        {
                            *o = x as f64;
                        }
                    }
                    for t in 0..nb {
                        let r = t.min(n - 1) * lanes + l0;
                        let row = &data[r..r + bw];
                        let (past, now) = buf.split_at_mut((t + 3) * bw);
                        let (w3, rest) = past[t * bw..].split_at(bw);
                        let (w2, w1) = rest.split_at(bw);
                        for l in 0..bw {
                            now[l] = b * row[l] as f64 + a[0] * w1[l] + a[1] * w2[l] + a[2] * w3[l];
                        }
                    }
                    let (body, tail) = buf.split_at_mut((nb + 3) * bw);
                    let wl = &body[(nb + 2) * bw..];
                    for r in 0..3 {
                        tail[r * bw..(r + 1) * bw].copy_from_slice(wl);
                    }
                    for t in (0..nb).rev() {
                        let (now, future) = buf[(t + 3) * bw..(t + 7) * bw].split_at_mut(bw);
                        let (y1, rest) = future.split_at(bw);
                        let (y2, y3) = rest.split_at(bw);
                        for l in 0..bw {
                            now[l] = b * now[l] + a[0] * y1[l] + a[1] * y2[l] + a[2] * y3[l];
                        }
                        if t < n {
                            let o = &mut data[t * lanes + l0..t * lanes + l0 + bw];
                            for (o, &y) in o.iter_mut().zip(now.iter()) {
                                *o = y as f32;
                            }
                        }
                    }
                }
                Kernel1d::Fir { taps } => {
                    let r = taps.len() / 2;
                    buf.clear();
                    for t in 0..n {
                        buf.extend(
                            data[t * lanes + l0..t * lanes + l0 + bw]
                                .iter()
                                .map(|&x| x as f64),
                        );
                    }
                    let mut acc = [0.0f64; LANE_BLOCK];
                    for t in 0..n {
                        // `Sum for f64` folds from −0.0; so does this, tap by tap in order.
                        acc[..bw].fill(-0.0);
                        for (k, &wk) in taps.iter().enumerate() {
                            let src = (t + k).saturating_sub(r).min(n - 1);
                            let x = &buf[src * bw..(src + 1) * bw];
                            for l in 0..bw {
                                acc[l] += x[l] * wk;
                            }
                        }
                        let o = &mut data[t * lanes + l0..t * lanes + l0 + bw];
                        for (o, &v) in o.iter_mut().zip(&acc[..bw]) {
                            *o = v as f32;
                        }
                    }
                }
            }
        }
    }
}

/// Lines filtered together by [`Kernel1d::apply_lanes`] (its scratch is `(n + pad) ×` this
/// many `f64`).
pub(crate) const LANE_BLOCK: usize = 32;

/// Gaussian smoothing with standard deviation `sigma_m` (metres, isotropic in world space:
/// `sigma_m / s_a` voxels along axis `a`), separable along the three axes.
///
/// Along an axis with σ ≥ 2 voxels the recursive filter of Young & van Vliet (1995) is
/// used (a causal and an anti-causal third-order recursion, 14 flops per voxel per axis
/// whatever σ), with its shape parameter calibrated so that the impulse response has
/// variance exactly σ²; below 2 voxels a sampled Gaussian FIR (radius `⌈4σ⌉`, normalised to
/// unit sum). Both
/// run in f64 per line. Boundaries: replicate (the image is extended by its edge value),
/// exact for the causal pass and, for the anti-causal pass, accurate to the decay of the
/// recursive impulse response over the `6σ + 4` voxels of padding (≈ 3·10⁻⁴ of the peak).
/// Hence a constant image stays constant, and mass is preserved for content farther than
/// about `8σ` from the border (the recursion's exponential tail, unlike a true Gaussian's,
/// holds ≈ 10⁻⁴ of the mass beyond 6σ). `sigma_m = 0` returns
/// a copy. Fails if `sigma_m` is negative, not finite, or above ten times the volume's
/// largest extent.
pub fn gaussian(img: &GreyVolume, sigma_m: f64) -> Result<GreyVolume, ImageError> {
    check_sigma("gaussian sigma", img, sigma_m)?;
    let mut out = img.clone();
    gaussian_in_place(&mut out, sigma_m);
    Ok(out)
}

/// An error unless `sigma_m` is finite, `≥ 0` and at most ten times the largest physical
/// extent of `v`'s grid (beyond that the result is the mean and the padding would be huge).
pub(crate) fn check_sigma<T>(name: &str, v: &Volume<T>, sigma_m: f64) -> Result<(), ImageError> {
    check_nonneg(name, sigma_m)?;
    let d = v.dims();
    let s = v.spacing();
    let extent = (0..3).map(|a| d[a] as f64 * s[a]).fold(0.0, f64::max);
    if sigma_m > 10.0 * extent {
        return Err(ImageError::InvalidArgument {
            name: name.to_string(),
            reason: format!("{sigma_m} m exceeds ten times the volume's extent of {extent} m"),
        });
    }
    Ok(())
}

/// In-place [`gaussian`] on an already validated `sigma_m`.
pub(crate) fn gaussian_in_place(img: &mut GreyVolume, sigma_m: f64) {
    if sigma_m == 0.0 {
        return;
    }
    let dims = img.dims();
    let s = img.spacing();
    for (axis, &sa) in s.iter().enumerate() {
        let Some(k) = Kernel1d::for_axis(sigma_m, sa, dims[axis]) else {
            continue;
        };
        for_each_line(img.data_mut(), dims, axis, Vec::new, |buf, line| {
            k.apply(line, buf)
        });
    }
}

/// Gaussian smoothing of a mask: `gaussian(indicator(mask), sigma_m) ≥ 0.5`. Rounds corners
/// and removes features thinner than about σ. Fails like [`gaussian`].
pub fn gaussian_mask(mask: &Mask, sigma_m: f64) -> Result<Mask, ImageError> {
    let g = gaussian(&mask.map(|&m| if m { 1.0f32 } else { 0.0 }), sigma_m)?;
    Ok(g.map(|&v| v >= 0.5))
}

/// Box (moving-average) filter over the cube of `(2r+1)³` voxels, `r = radius_voxels`,
/// clipped to the volume: each output is the mean of the input voxels of the clipped cube.
/// Separable prefix sums in f64, so `O(N)` whatever `r` (the clipped cube is a product of
/// intervals, so per-axis normalisation by the clipped interval length gives exactly that
/// mean).
pub fn mean_filter(img: &GreyVolume, radius_voxels: usize) -> GreyVolume {
    let mut out = img.clone();
    if radius_voxels == 0 {
        return out;
    }
    let dims = img.dims();
    let r = radius_voxels;
    for axis in 0..3 {
        for_each_line(
            out.data_mut(),
            dims,
            axis,
            Vec::new,
            |p: &mut Vec<f64>, line: &mut [f32]| {
                let n = line.len();
                p.clear();
                p.push(0.0);
                let mut acc = 0.0;
                for &x in line.iter() {
                    acc += x as f64;
                    p.push(acc);
                }
                for (t, out) in line.iter_mut().enumerate() {
                    let lo = t.saturating_sub(r);
                    let hi = t.saturating_add(r).min(n - 1);
                    *out = ((p[hi + 1] - p[lo]) / (hi + 1 - lo) as f64) as f32;
                }
            },
        );
    }
    out
}

/// The largest radius [`median_filter`] accepts.
pub const MEDIAN_MAX_RADIUS: usize = 3;

/// Median filter over the cube of `(2r+1)³` voxels (`r = radius_voxels ≤ 3`) clipped to the
/// volume. The median of an even count (only at the border) is the mean of the two middle
/// values; values are ordered by `f32::total_cmp` (NaN sorts last). Method: along each
/// x-row the `(2r+1)²` values of every (y, z) window column are sorted once, and each
/// window's median is found by a (2r+1)-way merge walk over its sorted columns to the
/// middle, so the cost is `O(N·(2r+1)³)` comparisons (about 14·3 per voxel at `r = 1`,
/// 63·5 at `r = 2`) plus one small sort per column. z-slices run in parallel. Fails if `r > 3` (use [`mean_filter`] or
/// [`gaussian`] for wider smoothing, or [`majority_filter`] for masks).
pub fn median_filter(img: &GreyVolume, radius_voxels: usize) -> Result<GreyVolume, ImageError> {
    let r = radius_voxels;
    if r > MEDIAN_MAX_RADIUS {
        return Err(ImageError::InvalidArgument {
            name: "median radius".into(),
            reason: format!(
                "{r} voxels exceeds the maximum of {MEDIAN_MAX_RADIUS} (cost grows as (2r+1)³)"
            ),
        });
    }
    let mut out = img.clone();
    if r == 0 {
        return Ok(out);
    }
    let [nx, ny, nz] = img.dims();
    let src = img.data();
    let cap = (2 * r + 1) * (2 * r + 1);
    out.data_mut()
        .par_chunks_mut(nx * ny)
        .enumerate()
        .for_each_init(
            || vec![0.0f32; nx * cap],
            |cols: &mut Vec<f32>, (k, slice)| {
                let (k0, k1) = (k.saturating_sub(r), (k + r).min(nz - 1));
                for j in 0..ny {
                    let (j0, j1) = (j.saturating_sub(r), (j + r).min(ny - 1));
                    let clen = (j1 + 1 - j0) * (k1 + 1 - k0);
                    // Sort each (j, k)-column of the window once; it serves 2r+1 windows.
                    for i in 0..nx {
                        let col = &mut cols[i * clen..(i + 1) * clen];
                        let mut t = 0;
                        for kk in k0..=k1 {
                            for jj in j0..=j1 {
                                col[t] = src[i + nx * (jj + ny * kk)];
                                t += 1;
                            }
                        }
                        col.sort_unstable_by(|a, b| a.total_cmp(b));
                    }
                    for i in 0..nx {
                        let (i0, i1) = (i.saturating_sub(r), (i + r).min(nx - 1));
                        slice[i + nx * j] = merged_median(&cols[i0 * clen..(i1 + 1) * clen], clen);
                    }
                }
            },
        );
    Ok(out)
}

/// The median of the union of the sorted runs `runs[c·len..(c+1)·len]` (at most 7 runs),
/// by a k-way merge walk to the middle: the middle value, or for an even total the mean of
/// the two middle values.
fn merged_median(runs: &[f32], len: usize) -> f32 {
    let nr = runs.len() / len;
    let total = runs.len();
    let m = total / 2;
    let mut pos = [0usize; 2 * MEDIAN_MAX_RADIUS + 1];
    let (mut prev, mut cur) = (f32::NAN, f32::NAN);
    for _ in 0..=m {
        let mut best = usize::MAX;
        for c in 0..nr {
            if pos[c] < len
                && (best == usize::MAX
                    || runs[c * len + pos[c]]
                        .total_cmp(&runs[best * len + pos[best]])
                        .is_lt())
            {
                best = c;
            }
        }
        prev = cur;
        cur = runs[best * len + pos[best]];
        pos[best] += 1;
    }
    if total % 2 == 1 {
        cur
    } else {
        0.5 * (prev + cur)
    }
}

/// Binary median (majority vote) over the cube of `(2r+1)³` voxels clipped to the volume:
/// a voxel is set iff more than half of the window's voxels are set; an exact tie (possible
/// only in clipped windows at the border) keeps the voxel's value. Separable box counts,
/// `O(N)` whatever `r`.
pub fn majority_filter(mask: &Mask, radius_voxels: usize) -> Mask {
    if radius_voxels == 0 {
        return mask.clone();
    }
    let r = radius_voxels;
    let dims = mask.dims();
    let mut counts: Volume<u32> = mask.map(|&m| m as u32);
    for axis in 0..3 {
        for_each_line(
            counts.data_mut(),
            dims,
            axis,
            Vec::new,
            |p: &mut Vec<u32>, line: &mut [u32]| {
                let n = line.len();
                p.clear();
                p.push(0);
                let mut acc = 0;
                for &x in line.iter() {
                    acc += x;
                    p.push(acc);
                }
                for (t, out) in line.iter_mut().enumerate() {
                    *out = p[t.saturating_add(r).min(n - 1) + 1] - p[t.saturating_sub(r)];
                }
            },
        );
    }
    let clipped = |t: usize, n: usize| t.saturating_add(r).min(n - 1) + 1 - t.saturating_sub(r);
    let mut out = mask.clone();
    for (idx, (o, &c)) in out.data_mut().iter_mut().zip(counts.data()).enumerate() {
        let [i, j, k] = [
            idx % dims[0],
            (idx / dims[0]) % dims[1],
            idx / (dims[0] * dims[1]),
        ];
        let size = (clipped(i, dims[0]) * clipped(j, dims[1]) * clipped(k, dims[2])) as u32;
        if 2 * c != size {
            *o = 2 * c > size;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{mask_from, Rng};
    use super::*;
    use crate::image::axis_aligned_affine;

    fn impulse(dims: [usize; 3], s: [f64; 3], at: [usize; 3]) -> GreyVolume {
        let mut v = Volume::new(dims, axis_aligned_affine(s, [0.0; 3]), 0.0f32).unwrap();
        v.set(at[0], at[1], at[2], 1.0);
        v
    }

    /// Mass and per-axis variance (m²) of a volume about voxel `c`.
    fn moments(v: &GreyVolume, c: [usize; 3]) -> (f64, [f64; 3]) {
        let s = v.spacing();
        let mut mass = 0.0;
        let mut var = [0.0; 3];
        for idx in 0..v.len() {
            let p = v.coords(idx);
            let w = v.data()[idx] as f64;
            mass += w;
            for a in 0..3 {
                var[a] += w * ((p[a] as f64 - c[a] as f64) * s[a]).powi(2);
            }
        }
        (mass, var.map(|x| x / mass))
    }

    #[test]
    fn lanes_filter_bit_identically_to_single_lines() {
        // FIR (σ < 2 voxels) and recursive kernels; lane counts below, at and above a
        // block, not multiples of it; lines of 1 to 70 samples (shorter than the padding).
        let mut rng = Rng(7);
        for &sigma in &[0.3, 1.3, 1.999, 2.0, 5.5] {
            let k = Kernel1d::new(sigma);
            for &lanes in &[1, 5, LANE_BLOCK, LANE_BLOCK + 7, 3 * LANE_BLOCK + 1] {
                for &n in &[1, 2, 17, 70] {
                    let data: Vec<f32> = (0..n * lanes)
                        .map(|_| {
                            let u = rng.uniform();
                            // Mostly 0/1 like an indicator, some grey values.
                            if u < 0.4 {
                                0.0
                            } else if u < 0.8 {
                                1.0
                            } else {
                                (u * 3.0 - 1.0) as f32
                            }
                        })
                        .collect();
                    let mut together = data.clone();
                    let mut buf = Vec::new();
                    k.apply_lanes(&mut together, lanes, &mut buf);
                    for l in 0..lanes {
                        let mut line: Vec<f32> = (0..n).map(|t| data[t * lanes + l]).collect();
                        k.apply(&mut line, &mut buf);
                        for t in 0..n {
                            assert_eq!(
                                together[t * lanes + l].to_bits(),
                                line[t].to_bits(),
                                "σ {sigma}, {lanes} lanes, n {n}: lane {l} sample {t}"
                            );
                        }
                    }
                }
            }
        }
        // The per-axis kernel choice of `gaussian`.
        assert!(Kernel1d::for_axis(0.0, 1e-3, 10).is_none());
        assert!(Kernel1d::for_axis(1e-3, 1e-3, 1).is_none());
        assert!(Kernel1d::for_axis(1e-7, 1e-3, 10).is_none());
        assert!(matches!(
            Kernel1d::for_axis(1e-3, 1e-3, 10),
            Some(Kernel1d::Fir { .. })
        ));
        assert!(matches!(
            Kernel1d::for_axis(4e-3, 1e-3, 10),
            Some(Kernel1d::Iir { .. })
        ));
    }

    #[test]
    fn impulse_response_has_the_right_variance_and_mass() {
        // sigma 2.4 mm on (1, 0.8, 3) mm: 2.4, 3, 0.8 voxels (the last axis uses the FIR).
        for &(sigma, s) in &[
            (2.4e-3, [1e-3, 0.8e-3, 3e-3]),
            (1.2e-3, [1e-3; 3]),
            (5e-3, [1e-3, 1e-3, 2e-3]),
        ] {
            // At least 8σ from the impulse to the border: the recursive filter's exponential
            // tail holds ~3·10⁻⁴ of the mass beyond 6σ.
            let dims = [81, 81, 41];
            let c = [40, 40, 20];
            let g = gaussian(&impulse(dims, s, c), sigma).unwrap();
            let (mass, var) = moments(&g, c);
            assert!((mass - 1.0).abs() < 1e-4, "mass {mass}");
            for (a, v) in var.iter().enumerate() {
                let rel = v.sqrt() / sigma - 1.0;
                assert!(
                    rel.abs() < 0.03,
                    "sigma {sigma} axis {a}: measured σ off by {rel}"
                );
            }
            // Symmetric and peaked at the impulse.
            assert!((g.at(38, 40, 20) - g.at(42, 40, 20)).abs() < 1e-6);
            assert!(g.at(40, 40, 20) > g.at(41, 40, 20));
        }
    }

    #[test]
    fn constant_stays_constant_and_zero_sigma_is_identity() {
        let v = Volume::new(
            [20, 7, 9],
            axis_aligned_affine([1e-3, 2e-3, 0.5e-3], [0.0; 3]),
            3.25f32,
        )
        .unwrap();
        let g = gaussian(&v, 3e-3).unwrap();
        assert!(g.data().iter().all(|&x| (x - 3.25).abs() < 1e-5));
        let mut rng = Rng(3);
        let mut r = v.clone();
        r.data_mut()
            .iter_mut()
            .for_each(|x| *x = rng.uniform() as f32);
        assert_eq!(gaussian(&r, 0.0).unwrap(), r);
        assert!(gaussian(&r, -1.0).is_err());
        assert!(gaussian(&r, 1.0).is_err(), "sigma of 1 m on a 2 cm volume");
        // A linear ramp is preserved away from the border (the kernel is symmetric).
        let mut ramp =
            Volume::new([80, 1, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0.0f32).unwrap();
        ramp.data_mut()
            .iter_mut()
            .enumerate()
            .for_each(|(i, x)| *x = i as f32);
        let gr = gaussian(&ramp, 3e-3).unwrap();
        assert!((gr.at(40, 0, 0) - 40.0).abs() < 1e-3);
    }

    #[test]
    fn both_borders_are_handled_alike() {
        // Filtering the mirrored image gives the mirrored result: the anti-causal pass's
        // padded start matches the causal pass's exact constant extension.
        let mut rng = Rng(21);
        let n = 40;
        let mut v =
            Volume::new([n, 1, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0.0f32).unwrap();
        v.data_mut()
            .iter_mut()
            .for_each(|x| *x = rng.uniform() as f32);
        let mut m = v.clone();
        m.data_mut().reverse();
        for sigma in [3e-3, 7e-3] {
            let a = gaussian(&v, sigma).unwrap();
            let b = gaussian(&m, sigma).unwrap();
            for i in 0..n {
                assert!(
                    (a.at(i, 0, 0) - b.at(n - 1 - i, 0, 0)).abs() < 1e-4,
                    "sigma {sigma} at {i}"
                );
            }
        }
    }

    #[test]
    fn gaussian_mask_rounds_and_removes_thin_parts() {
        // A 9³ cube with a one-voxel-thick sheet attached.
        let m = mask_from([21, 21, 21], [1e-3; 3], |i, j, k| {
            [i, j, k].iter().all(|&x| (6..15).contains(&x)) || (k == 10 && (15..20).contains(&i))
        });
        let g = gaussian_mask(&m, 1.5e-3).unwrap();
        assert!(g.at(10, 10, 10) && g.at(7, 10, 10));
        assert!(!g.at(18, 10, 10), "thin sheet survives");
        assert!(!g.at(6, 6, 6), "corner not rounded");
    }

    #[test]
    fn mean_filter_hand_computed() {
        // 1-D line 0..5 in x: window radius 1, clipped at both ends.
        let mut v =
            Volume::new([5, 1, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0.0f32).unwrap();
        v.data_mut().copy_from_slice(&[0.0, 3.0, 6.0, 0.0, 9.0]);
        let m = mean_filter(&v, 1);
        let e = [1.5, 3.0, 3.0, 5.0, 4.5];
        for (a, b) in m.data().iter().zip(e) {
            assert!((a - b).abs() < 1e-6);
        }
        // 3-D: a single 27 at the centre of 3³ spreads to 1 everywhere with r = 1 at the
        // centre; the corner's clipped window has 8 voxels: 27/8.
        let c = impulse([3, 3, 3], [1e-3; 3], [1, 1, 1]).map(|&x| 27.0 * x);
        let m = mean_filter(&c, 1);
        assert!((m.at(1, 1, 1) - 1.0).abs() < 1e-6);
        assert!((m.at(0, 0, 0) - 27.0 / 8.0).abs() < 1e-5);
        assert!((m.at(1, 0, 0) - 27.0 / 12.0).abs() < 1e-5);
    }

    #[test]
    fn median_filter_removes_salt_and_keeps_edges() {
        let mut v =
            Volume::new([7, 7, 7], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0.0f32).unwrap();
        for idx in 0..v.len() {
            if v.coords(idx)[0] >= 4 {
                v.data_mut()[idx] = 10.0;
            }
        }
        v.set(1, 3, 3, 100.0); // salt
        let m = median_filter(&v, 1).unwrap();
        assert_eq!(m.at(1, 3, 3), 0.0);
        assert_eq!(m.at(3, 3, 3), 0.0); // 9 of 27 are 10
        assert_eq!(m.at(4, 3, 3), 10.0); // 18 of 27 are 10
                                         // Corner (0,0,0): clipped 2×2×2 window of zeros.
        assert_eq!(m.at(0, 0, 0), 0.0);
        // Even-count window: a 2×1×1 volume gives the mean of its two values.
        let two = Volume::from_vec(
            [2, 1, 1],
            axis_aligned_affine([1e-3; 3], [0.0; 3]),
            vec![1.0f32, 4.0],
        )
        .unwrap();
        assert_eq!(median_filter(&two, 1).unwrap().data(), &[2.5, 2.5]);
        assert!(median_filter(&v, 4).is_err());
    }

    #[test]
    fn median_filter_matches_brute_force() {
        let mut rng = Rng(31);
        let dims = [9, 7, 6];
        let mut v = Volume::new(dims, axis_aligned_affine([1e-3; 3], [0.0; 3]), 0.0f32).unwrap();
        // Few distinct values, so ties are frequent.
        v.data_mut()
            .iter_mut()
            .for_each(|x| *x = (rng.uniform() * 6.0).floor() as f32 - 2.0);
        for r in 1..=3 {
            let m = median_filter(&v, r).unwrap();
            for idx in 0..v.len() {
                let c = v.coords(idx);
                let mut w = Vec::new();
                for k in c[2].saturating_sub(r)..=(c[2] + r).min(dims[2] - 1) {
                    for j in c[1].saturating_sub(r)..=(c[1] + r).min(dims[1] - 1) {
                        for i in c[0].saturating_sub(r)..=(c[0] + r).min(dims[0] - 1) {
                            w.push(v.at(i, j, k));
                        }
                    }
                }
                w.sort_by(|a, b| a.total_cmp(b));
                let n = w.len();
                let e = if n % 2 == 1 {
                    w[n / 2]
                } else {
                    0.5 * (w[n / 2 - 1] + w[n / 2])
                };
                assert_eq!(m.data()[idx], e, "r = {r} at {c:?}");
            }
        }
    }

    #[test]
    fn majority_filter_is_the_binary_median() {
        let mut rng = Rng(9);
        let bits: Vec<bool> = (0..120).map(|_| rng.uniform() < 0.5).collect();
        let m = mask_from([6, 5, 4], [1e-3; 3], |i, j, k| bits[i + 6 * (j + 5 * k)]);
        let img = m.map(|&b| b as u8 as f32);
        let med = median_filter(&img, 1).unwrap();
        let maj = majority_filter(&m, 1);
        for idx in 0..m.len() {
            let v = med.data()[idx];
            let expect = if v == 0.5 { m.data()[idx] } else { v > 0.5 };
            assert_eq!(maj.data()[idx], expect, "voxel {:?}", m.coords(idx));
        }
    }
}
