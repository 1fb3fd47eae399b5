//! The IR builder ([`super::ir_builder`]) and helpers that validate a
//! built module and run it in the reference interpreter.

#![allow(dead_code)]

pub use super::ir_builder::*;

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs, ShaderResult, Value};
use nimbus_lang_front::ir::Module;

/// Validates, then runs with default options.
pub fn run(m: &Module, inputs: &ShaderInputs) -> ShaderResult {
    run_with(m, inputs, &nimbus_lang_front::globals::ShaderGlobals::default(), &InterpOptions::default())
}

pub fn run_with(
    m: &Module,
    inputs: &ShaderInputs,
    globals: &nimbus_lang_front::globals::ShaderGlobals,
    opts: &InterpOptions,
) -> ShaderResult {
    if let Err(errors) = nimbus_lang_front::validate::validate(m) {
        panic!("invalid IR: {errors:#?}\n{}", nimbus_lang_front::dump::dump_module(m));
    }
    interp::run_shader(m, inputs, globals, opts).unwrap_or_else(|e| panic!("interpreter error: {e}"))
}

pub fn out<'a>(r: &'a ShaderResult, name: &str) -> &'a Value {
    r.output(name).unwrap_or_else(|| panic!("no output {name}"))
}
