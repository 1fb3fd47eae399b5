//! Volume file readers and writers.

pub mod f3d;
pub mod raw;
pub mod vdb;
