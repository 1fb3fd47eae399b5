//! The Nimbus shader library: the root illumination shader, pattern nodes
//! (noise banks), and effect shaders (smoke, fire, ...), as OSL sources.
//!
//! The sources live in `shaders/lib/`; they are embedded at build time so a
//! binary finds them without a source tree, and [`library_dir`] names the
//! folder for tools that want to read them from disk (it is always on the
//! `#include` search path).

use std::path::PathBuf;

include!(concat!(env!("OUT_DIR"), "/sources.rs"));

/// The folder that holds the library's sources in this source tree.
pub fn library_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lib")
}

/// The embedded contents of the library file `name` (e.g. `"root_volume.osl"`).
pub fn source(name: &str) -> Option<&'static str> {
    SOURCES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// The folder that holds the library's shader groups in this source tree.
pub fn groups_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("groups")
}

/// The embedded contents of the library group `name` (e.g. `"fire.group"`).
pub fn group_source(name: &str) -> Option<&'static str> {
    GROUPS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}
