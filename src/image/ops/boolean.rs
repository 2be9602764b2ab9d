//! Thresholds and mask Booleans.

use crate::image::{GreyVolume, ImageError, Mask};

/// The mask of voxels whose value `v` satisfies `lo ≤ v ≤ hi` (inclusive). NaN voxels are
/// never selected.
///
/// Fails if `lo` or `hi` is NaN or `lo > hi`.
pub fn threshold(img: &GreyVolume, lo: f32, hi: f32) -> Result<Mask, ImageError> {
    check_range(lo, hi)?;
    Ok(img.map(|&v| v >= lo && v <= hi))
}

/// An error unless `[lo, hi]` is a non-empty, NaN-free intensity range.
pub(crate) fn check_range(lo: f32, hi: f32) -> Result<(), ImageError> {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Err(ImageError::InvalidArgument {
            name: "threshold range".into(),
            reason: format!("[lo, hi] = [{lo}, {hi}] must satisfy lo ≤ hi and contain no NaN"),
        });
    }
    Ok(())
}

fn zip_masks(
    a: &Mask,
    b: &Mask,
    what: &str,
    f: impl Fn(bool, bool) -> bool,
) -> Result<Mask, ImageError> {
    a.require_same_grid(b, what)?;
    let mut out = a.clone();
    for (o, &y) in out.data_mut().iter_mut().zip(b.data()) {
        *o = f(*o, y);
    }
    Ok(out)
}

/// `a ∪ b` voxel-wise. Fails with [`ImageError::GridMismatch`] if the grids differ.
pub fn union(a: &Mask, b: &Mask) -> Result<Mask, ImageError> {
    zip_masks(a, b, "union", |x, y| x || y)
}

/// `a ∩ b` voxel-wise. Fails with [`ImageError::GridMismatch`] if the grids differ.
pub fn intersection(a: &Mask, b: &Mask) -> Result<Mask, ImageError> {
    zip_masks(a, b, "intersection", |x, y| x && y)
}

/// `a \ b = a ∩ ¬b` voxel-wise. Fails with [`ImageError::GridMismatch`] if the grids differ.
pub fn difference(a: &Mask, b: &Mask) -> Result<Mask, ImageError> {
    zip_masks(a, b, "difference", |x, y| x && !y)
}

/// The complement `¬a` on the same grid.
pub fn invert(a: &Mask) -> Mask {
    a.map(|&x| !x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{axis_aligned_affine, Volume};

    fn grid(data: Vec<bool>) -> Mask {
        Volume::from_vec([4, 1, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), data).unwrap()
    }

    #[test]
    fn threshold_is_inclusive_and_skips_nan() {
        let img = Volume::from_vec(
            [5, 1, 1],
            axis_aligned_affine([1e-3; 3], [0.0; 3]),
            vec![0.0, 1.0, 1.5, 2.0, f32::NAN],
        )
        .unwrap();
        let m = threshold(&img, 1.0, 2.0).unwrap();
        assert_eq!(m.data(), &[false, true, true, true, false]);
        assert!(threshold(&img, 2.0, 1.0).is_err());
        assert!(threshold(&img, f32::NAN, 1.0).is_err());
    }

    #[test]
    fn booleans_truth_tables() {
        let a = grid(vec![true, true, false, false]);
        let b = grid(vec![true, false, true, false]);
        assert_eq!(union(&a, &b).unwrap().data(), &[true, true, true, false]);
        assert_eq!(
            intersection(&a, &b).unwrap().data(),
            &[true, false, false, false]
        );
        assert_eq!(
            difference(&a, &b).unwrap().data(),
            &[false, true, false, false]
        );
        assert_eq!(invert(&a).data(), &[false, false, true, true]);
    }

    #[test]
    fn booleans_reject_other_grids() {
        let a = grid(vec![true; 4]);
        let b = Volume::new([2, 2, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), true).unwrap();
        assert!(matches!(
            union(&a, &b),
            Err(ImageError::GridMismatch { .. })
        ));
        let c = Volume::new([4, 1, 1], axis_aligned_affine([2e-3; 3], [0.0; 3]), true).unwrap();
        assert!(matches!(
            difference(&a, &c),
            Err(ImageError::GridMismatch { .. })
        ));
    }
}
