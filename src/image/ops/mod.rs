//! Image-space operations on [`Volume`]s: the editing toolkit of paper §2.1.2.
//!
//! Families, one file each:
//!
//! * [`boolean`]: thresholds and mask Booleans (`threshold`, `union`, `intersection`,
//!   `difference`, `invert`).
//! * [`components`]: connectivity (`flood_fill`, `region_grow`, `label_components`,
//!   `keep_largest_component`, `remove_small_components`, `fill_cavities`,
//!   `fill_holes_slices`).
//! * [`distance`]: the exact Euclidean distance transform (`edt_squared`, `edt`) and
//!   `signed_distance`.
//! * [`morphology`]: ball-shaped `dilate`, `erode`, `open`, `close` built on the EDT.
//! * [`filters`]: recursive `gaussian`, `gaussian_mask`, box `mean_filter`, `median_filter`
//!   and the binary median `majority_filter`.
//! * [`labels`]: label-volume editing (`label_mask`, `merge_labels`, `paint`) and label-aware
//!   smoothing and resampling (`smooth_labels`, `resample_labels`).
//!
//! Conventions: every length argument (radius, sigma, spacing) is in **metres** unless its
//! name ends in `_voxels`; distances are measured with the grid spacing (the norms of the
//! affine's columns), which is the world Euclidean distance whenever the voxel axes are
//! orthogonal (always true for a NIfTI qform). All operations are linear (or `n log n`) in
//! the voxel count; parallel ones give bit-identical results for any thread count, because
//! every parallel task writes a disjoint part of the output from read-only input.
//!
//! [`Volume`]: super::Volume

pub mod boolean;
pub mod components;
pub mod distance;
pub mod filters;
pub mod labels;
mod lines;
pub mod morphology;

pub use boolean::{difference, intersection, invert, threshold, union};
pub use components::{
    fill_cavities, fill_holes_slices, flood_fill, keep_largest_component, label_components,
    region_grow, remove_small_components,
};
pub use distance::{edt, edt_squared, signed_distance};
pub use filters::{gaussian, gaussian_mask, majority_filter, mean_filter, median_filter};
pub use labels::{
    label_mask, merge_labels, paint, resample_labels, smooth_labels, LabelChange, ResampleOptions,
    ResampleReport,
};
pub use morphology::{close, dilate, erode, open};

use super::ImageError;

/// Which voxels count as neighbours of a voxel in connectivity operations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Connectivity {
    /// Face neighbours only (6 per voxel): offsets with `|di|+|dj|+|dk| = 1`.
    Six,
    /// Face and edge neighbours (18): offsets in `{-1,0,1}³` with `|di|+|dj|+|dk| ≤ 2`.
    Eighteen,
    /// Face, edge and corner neighbours (26): all of `{-1,0,1}³ \ {0}`.
    TwentySix,
}

impl Connectivity {
    /// The neighbour offsets `(di, dj, dk)`, in a fixed order (k slowest, i fastest).
    pub fn offsets(self) -> Vec<[isize; 3]> {
        let max = match self {
            Connectivity::Six => 1,
            Connectivity::Eighteen => 2,
            Connectivity::TwentySix => 3,
        };
        let mut v = Vec::with_capacity(26);
        for dk in -1isize..=1 {
            for dj in -1isize..=1 {
                for di in -1isize..=1 {
                    let l1 = di.abs() + dj.abs() + dk.abs();
                    if l1 >= 1 && l1 <= max {
                        v.push([di, dj, dk]);
                    }
                }
            }
        }
        v
    }
}

/// An error unless `x` is finite and `≥ 0`; `name` names the parameter.
pub(crate) fn check_nonneg(name: &str, x: f64) -> Result<(), ImageError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(ImageError::InvalidArgument {
            name: name.to_string(),
            reason: format!("must be a finite length ≥ 0 m, got {x}"),
        })
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use crate::image::{axis_aligned_affine, Volume};

    /// A deterministic pseudo-random generator (SplitMix64) for test data.
    pub struct Rng(pub u64);

    impl Rng {
        /// Next 64 random bits.
        pub fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in [0, 1).
        pub fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A mask from a predicate on voxel indices, on an axis-aligned grid.
    pub fn mask_from(
        dims: [usize; 3],
        spacing: [f64; 3],
        f: impl Fn(usize, usize, usize) -> bool,
    ) -> Volume<bool> {
        let mut m = Volume::new(dims, axis_aligned_affine(spacing, [0.0; 3]), false).unwrap();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    m.set(i, j, k, f(i, j, k));
                }
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connectivity_counts() {
        assert_eq!(Connectivity::Six.offsets().len(), 6);
        assert_eq!(Connectivity::Eighteen.offsets().len(), 18);
        assert_eq!(Connectivity::TwentySix.offsets().len(), 26);
        assert!(Connectivity::Six.offsets().contains(&[0, 0, -1]));
        assert!(!Connectivity::Eighteen.offsets().contains(&[1, 1, 1]));
    }

    /// Parallel operations give bit-identical results on 1 and 3 threads.
    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let mut rng = test_util::Rng(17);
        let dims = [23, 19, 17];
        let bits: Vec<bool> = (0..dims[0] * dims[1] * dims[2])
            .map(|_| rng.uniform() < 0.3)
            .collect();
        let m = test_util::mask_from(dims, [1e-3, 1.2e-3, 0.9e-3], |i, j, k| {
            bits[i + dims[0] * (j + dims[1] * k)]
        });
        let grey = m.map(|&b| if b { 1.0f32 } else { 0.0 });
        let labels = m.map(|&b| b as u8 * 3);
        let run = || {
            (
                edt_squared(&m),
                gaussian(&grey, 3e-3).unwrap(),
                median_filter(&grey, 1).unwrap(),
                mean_filter(&grey, 2),
                resample_labels(&labels, [2e-3; 3], &ResampleOptions::default())
                    .unwrap()
                    .0,
            )
        };
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let one = pool(1).install(run);
        let three = pool(3).install(run);
        assert!(one == three);
    }

    #[test]
    fn nonneg_check() {
        assert!(check_nonneg("r", 0.0).is_ok());
        assert!(check_nonneg("r", -1e-3).is_err());
        assert!(check_nonneg("r", f64::NAN).is_err());
        assert!(check_nonneg("r", f64::INFINITY).is_err());
    }
}
