//! The structure table (paper Table 1) and the default head.

pub mod structures;

pub use structures::{MembraneRule, Structure, StructureError, StructureTable};
pub mod default_head;
pub mod primitives;

pub use default_head::{
    build_default_head, BuiltHead, HeadError, HeadInputs, HeadOptions, TARGET_BREADTH,
    TARGET_LENGTH, TEMPLATE_BREADTH, TEMPLATE_LENGTH,
};
pub mod inspect;

pub use inspect::{inspect, write_montage, HeadReport};

use crate::image::{read_labels_bytes, ImageError, LabelVolume};

/// The committed default head (1 mm label volume, ids of the structure table), embedded.
pub const DEFAULT_HEAD_NII_GZ: &[u8] = include_bytes!("../../resources/default_head.nii.gz");
/// The committed default head's compartment volume, embedded.
pub const DEFAULT_COMPARTMENTS_NII_GZ: &[u8] =
    include_bytes!("../../resources/default_head_compartments.nii.gz");

/// The embedded default head: (labels, compartments).
pub fn default_head() -> Result<(LabelVolume, LabelVolume), ImageError> {
    Ok((
        read_labels_bytes("resources/default_head.nii.gz", DEFAULT_HEAD_NII_GZ)?,
        read_labels_bytes(
            "resources/default_head_compartments.nii.gz",
            DEFAULT_COMPARTMENTS_NII_GZ,
        )?,
    ))
}
