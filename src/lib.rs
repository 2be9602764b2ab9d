//! HeadModel: an open, adaptable, image-based finite-element model of the human head.
//!
//! The model is a pre-segmented label volume of the head ([`image`], [`anatomy`]) that is
//! edited in image space and meshed on the fly. See `README.md` for the pipeline and status.
//!
//! Units are SI throughout (m, kg, s, Pa); the frame is RAS (+x right, +y anterior,
//! +z superior) as in MNI space.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod anatomy;
pub mod cosim;
pub mod geom;
pub mod image;
pub mod injury;
pub mod material;
pub mod mesh;
pub mod plot;
pub mod scenario;
pub mod solver;
