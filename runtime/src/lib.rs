//! nimbus-runtime: voxel fields and volume files, traversal, lights,
//! integrators, film and scenes.
//!
//! Fields and files: [`field`] (dense, sparse, MAC storage; mappings),
//! [`io`] (lazy .f3d / .vdb / .raw readers), [`info`]. Occupied space:
//! [`traversal`]. The renderer: [`scene`] (TOML), [`camera`], [`sampler`],
//! [`shapes`] + [`bvh`], [`lights`] + [`sky`], [`media`] + [`media_light`],
//! [`integrator`],
//! [`film`] + [`output`], [`render`] (tiles, progress, summary). Shaded
//! heterogeneous volumes: [`volume`].

pub mod adaptive;
pub mod bvh;
pub mod camera;
pub mod field;
pub mod film;
pub mod geometry;
pub mod info;
pub mod integrator;
pub mod io;
pub mod light_select;
pub mod lights;
pub mod math;
pub mod media;
pub mod media_light;
pub mod output;
pub mod phase;
pub mod proxy;
pub mod quality;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod shapes;
pub mod sky;
pub mod traversal;
pub mod volume;
