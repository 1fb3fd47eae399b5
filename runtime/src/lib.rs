//! nimbus-runtime: voxel fields and volume files, traversal, lights,
//! integrators, film and scenes.

pub mod field;
pub mod info;
pub mod io;
pub mod traversal;
