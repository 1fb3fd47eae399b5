//! The shipped shader library (`shaders/lib`) for the lang tests: read from
//! disk, because `lang` cannot depend on the shaders crate that embeds it,
//! and compiled with the library folder on the include path, as
//! `nimbus check` does. Also the sample points those tests evaluate at.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{Literal, Metadata, Module};
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;

pub fn lib_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib")
}

/// Every `.osl` of the library, in name order. At least 10, so a wrong
/// folder cannot make the library tests pass over nothing.
pub fn library_paths() -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(lib_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 10, "expected the shipped library, found {paths:?}");
    paths
}

/// Parses and checks one library shader; panics with the diagnostics on
/// any error. The checked IR is validated.
pub fn compile_file(path: &Path) -> Module {
    let text = std::fs::read_to_string(path).unwrap();
    let opts = FrontEndOptions { include_paths: vec![lib_dir()], ..FrontEndOptions::default() };
    let mut sm = SourceMap::new();
    let name = path.display().to_string();
    let (unit, diags) = parse_str(&mut sm, &name, &text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("{name}: parse failed: {diags:#?}"));
    let (module, diags) = nimbus_lang_transform::checked::check(&unit);
    assert!(diags.iter().all(|d| !d.is_error()), "{name}: {diags:#?}");
    let module = module.unwrap_or_else(|| panic!("{name}: no module"));
    nimbus_lang_front::validate::validate(&module).unwrap_or_else(|e| panic!("{name}: invalid IR {e:#?}"));
    module
}

/// The first `count` (at most 27) points of a 3x3x3 lattice over
/// [-1.1, 1.64] x [-0.4, 1.42] x [-2, 2.6], x fastest, looking along +z, at
/// times cycling through 0, 0.25, 0.5, 0.75.
pub fn sample_grid(count: usize) -> Vec<ShaderGlobals> {
    assert!(count <= 27, "the lattice has 27 points");
    (0..count)
        .map(|i| ShaderGlobals {
            P: [(i % 3) as f32 * 1.37 - 1.1, ((i / 3) % 3) as f32 * 0.91 - 0.4, (i / 9) as f32 * 2.3 - 2.0],
            I: [0.0, 0.0, 1.0],
            time: 0.25 * (i % 4) as f32,
            ..Default::default()
        })
        .collect()
}

/// The metadata value `name`, if given.
pub fn meta<'a>(m: &'a [Metadata], name: &str) -> Option<&'a Literal> {
    m.iter().find(|x| x.name == name).map(|x| &x.value)
}

/// A numeric (int or float) literal as f32.
pub fn literal_f32(l: &Literal) -> Option<f32> {
    match l {
        Literal::Int(i) => Some(*i as f32),
        Literal::Float(f) => Some(*f),
        _ => None,
    }
}

/// A numeric metadata value `name` as f32.
pub fn meta_f32(m: &[Metadata], name: &str) -> Option<f32> {
    meta(m, name).and_then(literal_f32)
}
