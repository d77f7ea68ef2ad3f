//! File boundaries: atomic writes, the HDF5 ground truth, the JSON report.

pub mod atomic;
pub mod report;
pub mod truth;
