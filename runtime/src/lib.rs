//! nimbus-runtime: from a scene file to an image.
//!
//! The modules are listed in the order data flows through them; each
//! imports only the ones above it (within a folder, a module and its
//! children may see each other).
//!
//! 1. Foundations: [`math`], [`geometry`] (rays, boxes), [`sampler`]
//!    (Sobol-Burley streams), [`phase`] (phase functions).
//! 2. Voxels: [`field`] (dense, sparse and MAC storage; mappings; coarse
//!    levels), [`io`] (lazy .f3d / .vdb / .raw readers; files loaded at a
//!    coarse level), [`info`] (what a file holds), [`traversal`]
//!    (occupied space: DDA over blocks, kd-trees over frustum buffers).
//! 3. What a scene holds: [`camera`], [`shapes`] + [`bvh`], [`media`]
//!    (homogeneous media and shaded volumes, [`media::volume`]), [`sky`],
//!    [`media_light`] (emitting media as a light), [`lights`],
//!    [`light_select`].
//! 4. [`settings`]: how to render, as plain data (presets, adaptive
//!    controls).
//! 5. [`scene_file`]: the TOML schema, its parsing and errors.
//! 6. [`build`]: the file becomes the render-ready [`build::Scene`].
//! 7. [`transport`]: the integrator and its estimators, one
//!    [`transport::PathSample`] per camera path.
//! 8. [`film`]: pixels accumulate path samples; adaptive stopping.
//! 9. [`render`]: tiles and passes over the film, progress reported to an
//!    observer (showing it is the caller's), the summary.
//! 10. [`output`]: EXR and PNG files, and proxies for layout.

pub mod math;
pub mod geometry;
pub mod sampler;
pub mod phase;

pub mod field;
pub mod io;
pub mod info;
pub mod traversal;

pub mod camera;
pub mod shapes;
pub mod bvh;
pub mod media;
pub mod sky;
pub mod media_light;
pub mod lights;
pub mod light_select;

pub mod settings;
pub mod scene_file;
pub mod build;
pub mod transport;
pub mod film;
pub mod render;
pub mod output;
