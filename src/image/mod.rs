//! The image toolkit: voxel volumes, NIfTI I/O, image-space operations and STL voxelisation.
//!
//! This is where a HeadModel model lives before it is meshed (paper §2.1.2–2.1.3): a
//! pre-segmented label volume that users edit with thresholds, flood fills, Booleans,
//! morphology, filters and voxelised CAD parts.

mod error;
pub mod ops;
pub mod volume;

pub use error::ImageError;
pub use volume::{axis_aligned_affine, GreyVolume, LabelVolume, LabelVolume16, Mask, Volume};
