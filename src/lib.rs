//! The `nimbus` library: the command-level logic that the `nimbus` command
//! line (`src/main.rs`, `src/cmd/`) and the Python package (`python/`)
//! share, so that both do one thing one way.
//!
//! - [`compile`]: the front end over files, source text and groups, with
//!   the diagnostics returned rather than printed;
//! - [`shade`]: evaluating a shader or group at points (`nimbus shade`);
//! - [`shader_tests`]: shader unit tests (`*_test.osl`) in the
//!   interpreter and the JIT (`nimbus test-shaders`);
//! - [`volume`]: volume files as `nimbus info --json` describes them, and
//!   writing Field3D files atomically;
//! - [`render`]: loading a scene (a file or TOML text) with the command
//!   line's overrides, rendering it with progress and cancellation, writing
//!   its EXR/PNG outputs, and the summary's figures (`nimbus render`);
//! - [`sim`]: running a solver preset and writing its frames as a
//!   VDB or Field3D sequence (`nimbus sim`);
//! - [`tasks`]: cutting a shot into farm tasks (frame ranges, crops, tile
//!   outputs);
//! - [`serve`]: the live shader editor (`nimbus serve`): the edited
//!   scene, its partial rebuilds, the page's controls and the HTTP server.
//!
//! Nothing here exits, and nothing prints but the live editor's warning
//! about a folder it cannot watch; errors are values. A module imports
//! only the modules listed before it.

pub mod compile;
pub mod shade;
pub mod shader_tests;
pub mod volume;
pub mod render;
pub mod sim;
pub mod tasks;
pub mod serve;
