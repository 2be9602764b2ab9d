//! The structure table (paper Table 1) and the default head.
