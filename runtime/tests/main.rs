//! The runtime's tests, one binary: each file beside this one is a module
//! (each was a test binary of its own before issue 28, 43 of them), and
//! the `*_common/` folders are the helpers they share within the
//! runtime. Helpers shared across crates (paths to the shared
//! references, scratch directories, statistics, hashing) come from the
//! `nimbus-tests` support crate. Test data stays in `data/`.
//!
//! Run one file's tests with a filter: `cargo test -p nimbus-runtime --test
//! runtime transport_ms::`.

// Helpers shared by the modules below.
mod cloud64_common;
mod field_common;
mod render_common;
mod transport_common;

mod adaptive_sampling;
mod adaptive_settings;
mod cloud64_accuracy;
mod crops_and_frames;
mod depth_aovs;
mod doc_pictures;
mod examples_render;
mod extremes_guard;
mod extremes_homogeneous;
mod extremes_inside;
mod extremes_voxels;
mod f3d_fuzz;
mod f3d_info;
mod f3d_reference;
mod f3d_roundtrip;
mod field_memory;
mod field_sampling;
mod filtered_noise;
mod light_groups;
mod phase_functions;
mod raw_cloud64;
mod raytype_render;
mod render_analytic;
mod render_lights;
mod render_scene_files;
mod shaded_phase;
mod shaded_scene;
mod shaded_volume;
mod transport_alpha;
mod transport_edge;
mod transport_emission;
mod transport_equiangular;
mod transport_march;
mod transport_media_light;
mod transport_ms;
mod transport_settings;
mod transport_sphere_light;
mod traversal;
mod vdb_cloud64;
mod vdb_corrupt;
mod vdb_fixtures;
mod vdb_import;
mod vdb_write;
mod velocity_blur;
mod volume_transform;
