//! modelDescription.xml generation for HeadModel.
//!
//! Empty until the FMU issue (issue 7) lands.
