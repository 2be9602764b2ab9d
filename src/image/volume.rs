//! `Volume<T>`: a 3-D voxel grid with a voxel → world affine.
//!
//! Voxel `(i, j, k)` is stored at linear index `i + nx·(j + ny·k)` (x fastest, the NIfTI
//! order). The affine maps voxel *centres* to world coordinates in **metres** in the RAS
//! frame (+x right, +y anterior, +z superior):
//!
//! ```text
//! [x y z 1]ᵀ = A · [i j k 1]ᵀ
//! ```
//!
//! The spacing along voxel axis `a` is the Euclidean norm of column `a` of the 3×3 part of
//! `A`, so it is never stored twice. NIfTI files carry millimetres; the reader and writer
//! convert once at the edge.

use nalgebra::{Matrix4, Vector4};

use super::ImageError;

/// A dense 3-D voxel grid of `T` with a voxel-centre → world (metres, RAS) affine.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume<T> {
    dims: [usize; 3],
    affine: Matrix4<f64>,
    data: Vec<T>,
}

/// A label volume: one structure id per voxel (0 = background).
pub type LabelVolume = Volume<u8>;
/// A wide label volume for label sets with more than 255 entries.
pub type LabelVolume16 = Volume<u16>;
/// A greyscale (intensity, probability, distance …) volume.
pub type GreyVolume = Volume<f32>;
/// A binary mask.
pub type Mask = Volume<bool>;

/// The affine of an axis-aligned grid with spacing `spacing` (metres) whose voxel (0,0,0)
/// centre lies at `origin` (metres).
pub fn axis_aligned_affine(spacing: [f64; 3], origin: [f64; 3]) -> Matrix4<f64> {
    let mut a = Matrix4::identity();
    for d in 0..3 {
        a[(d, d)] = spacing[d];
        a[(d, 3)] = origin[d];
    }
    a
}

impl<T: Clone> Volume<T> {
    /// A volume of `dims` voxels, all equal to `fill`.
    ///
    /// Fails if a dimension is zero or the affine's 3×3 part is singular or not finite.
    pub fn new(dims: [usize; 3], affine: Matrix4<f64>, fill: T) -> Result<Self, ImageError> {
        let n = checked_len(dims)?;
        check_affine(&affine)?;
        Ok(Self {
            dims,
            affine,
            data: vec![fill; n],
        })
    }

    /// Apply `f` to every voxel, keeping the grid.
    pub fn map<U, F: Fn(&T) -> U>(&self, f: F) -> Volume<U> {
        Volume {
            dims: self.dims,
            affine: self.affine,
            data: self.data.iter().map(f).collect(),
        }
    }
}

impl<T> Volume<T> {
    /// A volume from its voxel data in x-fastest order.
    ///
    /// Fails if `data.len()` is not `nx·ny·nz`, a dimension is zero, or the affine is
    /// singular or not finite.
    pub fn from_vec(
        dims: [usize; 3],
        affine: Matrix4<f64>,
        data: Vec<T>,
    ) -> Result<Self, ImageError> {
        let n = checked_len(dims)?;
        check_affine(&affine)?;
        if data.len() != n {
            return Err(ImageError::InvalidArgument {
                name: "data".into(),
                reason: format!("has {} voxels but dims {:?} need {}", data.len(), dims, n),
            });
        }
        Ok(Self { dims, affine, data })
    }

    /// A volume on the same grid (dims and affine) as `self`, filled with `fill`.
    pub fn like<U: Clone>(&self, fill: U) -> Volume<U> {
        Volume {
            dims: self.dims,
            affine: self.affine,
            data: vec![fill; self.data.len()],
        }
    }

    /// Grid dimensions `[nx, ny, nz]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Always false: a volume has at least one voxel.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Voxel-centre → world affine (metres, RAS).
    pub fn affine(&self) -> &Matrix4<f64> {
        &self.affine
    }

    /// Replace the affine (e.g. after a rigid re-registration). Fails if singular.
    pub fn set_affine(&mut self, affine: Matrix4<f64>) -> Result<(), ImageError> {
        check_affine(&affine)?;
        self.affine = affine;
        Ok(())
    }

    /// Voxel spacing along each voxel axis, metres: the norms of the affine's columns.
    pub fn spacing(&self) -> [f64; 3] {
        let mut s = [0.0; 3];
        for (a, sa) in s.iter_mut().enumerate() {
            *sa = (0..3)
                .map(|r| self.affine[(r, a)].powi(2))
                .sum::<f64>()
                .sqrt();
        }
        s
    }

    /// Volume of one voxel, m³ (|det| of the 3×3 part of the affine).
    pub fn voxel_volume(&self) -> f64 {
        self.affine.fixed_view::<3, 3>(0, 0).determinant().abs()
    }

    /// The voxel data, x fastest.
    pub fn data(&self) -> &[T] {
        &self.data
    }

    /// The voxel data, mutable, x fastest.
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Take the data out.
    pub fn into_data(self) -> Vec<T> {
        self.data
    }

    /// Linear index of voxel `(i, j, k)`. Panics in debug builds if out of range.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        debug_assert!(i < self.dims[0] && j < self.dims[1] && k < self.dims[2]);
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Voxel indices `(i, j, k)` of linear index `idx`.
    #[inline]
    pub fn coords(&self, idx: usize) -> [usize; 3] {
        let nx = self.dims[0];
        let ny = self.dims[1];
        [idx % nx, (idx / nx) % ny, idx / (nx * ny)]
    }

    /// Whether signed voxel indices lie inside the grid.
    #[inline]
    pub fn contains(&self, i: isize, j: isize, k: isize) -> bool {
        i >= 0
            && j >= 0
            && k >= 0
            && (i as usize) < self.dims[0]
            && (j as usize) < self.dims[1]
            && (k as usize) < self.dims[2]
    }

    /// The voxel at `(i, j, k)`; `None` outside the grid.
    pub fn get(&self, i: usize, j: usize, k: usize) -> Option<&T> {
        if i < self.dims[0] && j < self.dims[1] && k < self.dims[2] {
            Some(&self.data[self.index(i, j, k)])
        } else {
            None
        }
    }

    /// Mutable voxel at `(i, j, k)`; `None` outside the grid.
    pub fn get_mut(&mut self, i: usize, j: usize, k: usize) -> Option<&mut T> {
        if i < self.dims[0] && j < self.dims[1] && k < self.dims[2] {
            let idx = self.index(i, j, k);
            Some(&mut self.data[idx])
        } else {
            None
        }
    }

    /// World position (metres) of a (fractional) voxel coordinate.
    pub fn voxel_to_world(&self, v: [f64; 3]) -> [f64; 3] {
        let p = self.affine * Vector4::new(v[0], v[1], v[2], 1.0);
        [p[0], p[1], p[2]]
    }

    /// Fractional voxel coordinate of a world position (metres).
    pub fn world_to_voxel(&self, p: [f64; 3]) -> [f64; 3] {
        // The affine was checked invertible at construction.
        let inv = self
            .affine
            .try_inverse()
            .expect("affine checked invertible at construction");
        let v = inv * Vector4::new(p[0], p[1], p[2], 1.0);
        [v[0], v[1], v[2]]
    }

    /// Whether `other` has the same dims and (to 1e-9 m) the same affine.
    pub fn same_grid<U>(&self, other: &Volume<U>) -> bool {
        self.dims == other.dims
            && self
                .affine
                .iter()
                .zip(other.affine.iter())
                .all(|(a, b)| (a - b).abs() <= 1e-9)
    }

    /// An error unless `other` lies on the same grid; `what` names the operation.
    pub fn require_same_grid<U>(&self, other: &Volume<U>, what: &str) -> Result<(), ImageError> {
        if self.same_grid(other) {
            Ok(())
        } else {
            Err(ImageError::GridMismatch {
                operation: what.to_string(),
                left: self.dims,
                right: other.dims,
            })
        }
    }
}

impl<T: Copy> Volume<T> {
    /// The voxel at `(i, j, k)` by value. Panics if out of range.
    #[inline]
    pub fn at(&self, i: usize, j: usize, k: usize) -> T {
        self.data[self.index(i, j, k)]
    }

    /// Set the voxel at `(i, j, k)`. Panics if out of range.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, k: usize, v: T) {
        let idx = self.index(i, j, k);
        self.data[idx] = v;
    }
}

impl<T: Copy + PartialEq> Volume<T> {
    /// Number of voxels equal to `v`.
    pub fn count(&self, v: T) -> usize {
        self.data.iter().filter(|&&x| x == v).count()
    }
}

fn checked_len(dims: [usize; 3]) -> Result<usize, ImageError> {
    if dims.contains(&0) {
        return Err(ImageError::InvalidArgument {
            name: "dims".into(),
            reason: format!("{dims:?} has a zero dimension"),
        });
    }
    dims[0]
        .checked_mul(dims[1])
        .and_then(|n| n.checked_mul(dims[2]))
        .ok_or_else(|| ImageError::InvalidArgument {
            name: "dims".into(),
            reason: format!("{dims:?} overflows the voxel count"),
        })
}

fn check_affine(a: &Matrix4<f64>) -> Result<(), ImageError> {
    if !a.iter().all(|x| x.is_finite()) {
        return Err(ImageError::InvalidArgument {
            name: "affine".into(),
            reason: "has a non-finite entry".into(),
        });
    }
    let det = a.fixed_view::<3, 3>(0, 0).determinant();
    if det.abs() < 1e-30 {
        return Err(ImageError::InvalidArgument {
            name: "affine".into(),
            reason: format!("is singular (det of the 3×3 part = {det:e})"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_and_coords_round_trip() {
        let v = Volume::new([3, 4, 5], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0u8).unwrap();
        for idx in 0..v.len() {
            let [i, j, k] = v.coords(idx);
            assert_eq!(v.index(i, j, k), idx);
        }
        assert_eq!(v.index(2, 3, 4), 59);
    }

    #[test]
    fn spacing_and_world_mapping() {
        let v = Volume::new(
            [2, 2, 2],
            axis_aligned_affine([1e-3, 2e-3, 3e-3], [0.1, 0.2, 0.3]),
            0.0f32,
        )
        .unwrap();
        let s = v.spacing();
        assert!((s[0] - 1e-3).abs() < 1e-15 && (s[1] - 2e-3).abs() < 1e-15);
        assert!((v.voxel_volume() - 6e-9).abs() < 1e-20);
        let p = v.voxel_to_world([1.0, 1.0, 1.0]);
        assert!((p[0] - 0.101).abs() < 1e-12 && (p[2] - 0.303).abs() < 1e-12);
        let q = v.world_to_voxel(p);
        assert!((q[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn rejects_bad_grids() {
        let a = axis_aligned_affine([1e-3; 3], [0.0; 3]);
        assert!(Volume::new([0, 1, 1], a, 0u8).is_err());
        assert!(Volume::from_vec([2, 2, 2], a, vec![0u8; 7]).is_err());
        let mut s = a;
        s[(1, 1)] = 0.0;
        assert!(Volume::new([1, 1, 1], s, 0u8).is_err());
        let mut n = a;
        n[(0, 3)] = f64::NAN;
        assert!(Volume::new([1, 1, 1], n, 0u8).is_err());
    }
}
