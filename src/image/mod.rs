//! The image toolkit: voxel volumes, NIfTI I/O, image-space operations and STL voxelisation.
//!
//! This is where a HeadModel model lives before it is meshed (paper §2.1.2–2.1.3): a
//! pre-segmented label volume that users edit with thresholds, flood fills, Booleans,
//! morphology, filters and voxelised CAD parts.

mod error;
pub mod nifti_io;
pub mod ops;
pub mod stl;
pub mod volume;

pub use error::ImageError;
pub use nifti_io::{
    read_grey, read_labels, read_labels_bytes, read_labels_u16, read_meta, write_grey,
    write_grey_with, write_labels, write_labels_u16, write_labels_with, AffineSource, NiftiMeta,
    NiftiWriteOptions,
};
pub use stl::{
    paint_mesh, read_stl, voxelise, voxelise_with, write_stl_binary, MeshError, OverwriteRule,
    StlUnits, Transform, TriMesh, VoxeliseMethod,
};
pub use volume::{axis_aligned_affine, GreyVolume, LabelVolume, LabelVolume16, Mask, Volume};
