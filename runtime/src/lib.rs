//! nimbus-runtime: voxel fields and volume files, traversal, lights,
//! integrators, film and scenes.

pub mod bvh;
pub mod camera;
pub mod field;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod io;
pub mod lights;
pub mod math;
pub mod media;
pub mod output;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod shapes;
pub mod sky;
