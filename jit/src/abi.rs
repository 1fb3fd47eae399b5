//! The native calling convention of a compiled shader, and the memory
//! layouts it reads and writes.
//!
//! A compiled shader is one function with the C ABI
//!
//! ```text
//! extern "C" fn(globals: *const ShaderGlobals,
//!               params:  *const u8,          // the packed parameter block
//!               out:     *mut u8,            // the packed outputs
//!               ci:      *mut ClosureValue,  // the shader's Ci
//!               ctx:     *mut ExecContext)   // budget and counters
//! ```
//!
//! [`ShaderFn`] is that type. All pointers must be valid for the sizes the
//! [`Layout`] states (`params_size`, `out_size`), aligned to 4 bytes, and
//! `ctx` must not be shared by two evaluations running at the same time
//! (one `ExecContext` per thread).
//!
//! # Parameter block (`params`)
//!
//! - Bytes `0..arg_count`: one *given* flag per shader parameter, in
//!   declaration order. A non-zero flag means "the value at this
//!   parameter's offset is the parameter's value" (a connection, a bound
//!   field or an instance value put it there). A zero flag means "run the
//!   parameter's default code"; the value bytes are then ignored (generated
//!   code may load them and discard them: they need not be initialised,
//!   but like the whole block they must be readable).
//! - Then, from offset `round_up(arg_count, 4)`, each parameter's value at
//!   [`ArgLayout::offset`], 4-byte aligned, in the value layout below.
//!   Output parameters have a slot too (OSL lets an instance value set an
//!   output's initial value).
//!
//! # Outputs (`out`)
//!
//! The final value of each `output` parameter at [`ArgLayout::out_offset`],
//! packed in declaration order. Written on every evaluation, including one
//! that stopped on the loop budget (the outputs then hold the values they had
//! when the shader stopped).
//!
//! # Value layout
//!
//! Every scalar is 4 bytes, so every value is 4-byte aligned and has no
//! padding: `int` is an `i32`; `float` an `f32`; `color point vector normal`
//! three `f32`; `matrix` sixteen `f32` row-major; `string` an `i32` id in the
//! compiled shader's string table (see `CompiledShader::string_id`);
//! `closure color` a [`ClosureValue`] (`#[repr(C)]`, all 4-byte fields); a
//! struct its fields in order; an array `n` consecutive elements.
//!
//! # `Ci`
//!
//! The shader's `Ci` starts as the empty closure and `*ci` holds its final
//! value on return (every word of the `ClosureValue`, on every path out,
//! budget stops included), so the caller need not initialise it. Whether
//! the shader clears `*ci` on entry, writes it whole on its first store, or
//! keeps `Ci` in registers and writes it once at the end is its own
//! business (`lower/entry.rs`): the caller must not rely on `*ci` during
//! the call.
//!
//! # `ExecContext`
//!
//! The caller sets `loop_budget` (loop iterations allowed per evaluation,
//! summed over all loops of the shader and the functions it calls). The
//! shader resets `budget_left` from it on entry. The counters only ever
//! grow; they are the caller's to read and reset. `log` is null or points
//! to the thread's [`MessageLog`], which receives `printf`/`warning`/
//! `error` output (fields appended at the end of the struct, so the offsets
//! of the older fields are unchanged).
//!
//! Imports `error` and `log` of the crate (stages after it may import it).

use nimbus_lang::closure::ClosureValue;
use nimbus_lang::ir;
use nimbus_lang::types::{BaseType, Type};

use crate::error::JitError;
use crate::log::MessageLog;

/// The renderer state a shader reads: the interpreter's `#[repr(C)]`
/// struct, so both read the same fields at the same offsets.
pub use nimbus_lang::globals::ShaderGlobals;

/// Byte offset of a global's value inside [`ShaderGlobals`]; `None` for
/// `Ci`, which has its own pointer.
pub fn global_offset(g: ir::Global) -> Option<u32> {
    use std::mem::offset_of;
    let o = match g {
        ir::Global::P => offset_of!(ShaderGlobals, P),
        ir::Global::I => offset_of!(ShaderGlobals, I),
        ir::Global::N => offset_of!(ShaderGlobals, N),
        ir::Global::Ng => offset_of!(ShaderGlobals, Ng),
        ir::Global::U => offset_of!(ShaderGlobals, u),
        ir::Global::V => offset_of!(ShaderGlobals, v),
        ir::Global::DPdu => offset_of!(ShaderGlobals, dPdu),
        ir::Global::DPdv => offset_of!(ShaderGlobals, dPdv),
        ir::Global::Time => offset_of!(ShaderGlobals, time),
        ir::Global::Dtime => offset_of!(ShaderGlobals, dtime),
        ir::Global::DPdtime => offset_of!(ShaderGlobals, dPdtime),
        ir::Global::Ps => offset_of!(ShaderGlobals, Ps),
        ir::Global::DPdx => offset_of!(ShaderGlobals, dPdx),
        ir::Global::DPdy => offset_of!(ShaderGlobals, dPdy),
        ir::Global::DPdz => offset_of!(ShaderGlobals, dPdz),
        ir::Global::RayType => offset_of!(ShaderGlobals, raytype),
        ir::Global::Ci => return None,
    };
    Some(o as u32)
}

/// Per-thread execution state: the loop budget, the safety counters and
/// the message log.
#[repr(C)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ExecContext {
    /// Loop iterations allowed per evaluation (all loops together).
    pub loop_budget: u64,
    /// Iterations left in the current evaluation (set by the shader).
    pub budget_left: u64,
    /// Dynamic indices that were out of range and clamped.
    pub index_clamps: u64,
    /// Non-finite (NaN or infinite) float components found in the outputs
    /// and in `Ci` at the end of evaluations, one per component.
    pub nonfinite_results: u64,
    /// Evaluations stopped because the loop budget ran out.
    pub budget_stops: u64,
    /// `printf`/`warning`/`error` calls executed (kept or not).
    pub messages: u64,
    /// Where messages go: null (only counted) or a [`MessageLog`] used by
    /// this context alone for as long as it is set (see `crate::log` and `crate::message`).
    pub log: *mut MessageLog,
}

impl Default for ExecContext {
    fn default() -> Self {
        ExecContext {
            loop_budget: 0,
            budget_left: 0,
            index_clamps: 0,
            nonfinite_results: 0,
            budget_stops: 0,
            messages: 0,
            log: std::ptr::null_mut(),
        }
    }
}

// SAFETY: the only non-Send field is `log`, which the contract makes
// exclusive to this context; `MessageLog` itself is `Send`.
unsafe impl Send for ExecContext {}

impl ExecContext {
    /// Default loop budget: generous for real shaders (fBm octaves, ray
    /// marches in a shader), small enough that a runaway loop costs
    /// milliseconds, not a hang.
    pub const DEFAULT_LOOP_BUDGET: u64 = 1 << 20;

    pub fn new(loop_budget: u64) -> ExecContext {
        ExecContext { loop_budget, ..ExecContext::default() }
    }

    pub(crate) fn offset_budget_left() -> i32 {
        std::mem::offset_of!(ExecContext, budget_left) as i32
    }
    pub(crate) fn offset_loop_budget() -> i32 {
        std::mem::offset_of!(ExecContext, loop_budget) as i32
    }
    pub(crate) fn offset_index_clamps() -> i32 {
        std::mem::offset_of!(ExecContext, index_clamps) as i32
    }
    pub(crate) fn offset_budget_stops() -> i32 {
        std::mem::offset_of!(ExecContext, budget_stops) as i32
    }
}

/// The native entry point of a compiled shader (see the module docs).
pub type ShaderFn = unsafe extern "C" fn(
    globals: *const ShaderGlobals,
    params: *const u8,
    out: *mut u8,
    ci: *mut ClosureValue,
    ctx: *mut ExecContext,
);

/// Where one shader parameter lives.
#[derive(Clone, Debug, PartialEq)]
pub struct ArgLayout {
    pub name: String,
    pub ty: Type,
    pub is_output: bool,
    /// Offset of the value in the parameter block.
    pub offset: u32,
    /// Size of the value in bytes.
    pub size: u32,
    /// Offset in the outputs, for output parameters.
    pub out_offset: Option<u32>,
}

/// The layouts of a shader's parameter block and outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub args: Vec<ArgLayout>,
    /// Size in bytes of the parameter block (flags and values).
    pub params_size: u32,
    /// Size in bytes of the outputs.
    pub out_size: u32,
}

/// Largest value a shader may declare, in bytes: bounds stack use of
/// generated code (each value lives in a stack slot).
pub const MAX_VALUE_SIZE: u32 = 1 << 20;

/// Bytes per argument in the argument block a call of the generic builtin
/// shim (`builtins::nimbus_generic`) or the message shim
/// (`message::nimbus_message`) reads: argument `i` at `i * ARG_STRIDE`, a
/// scalar or a triple inline at the start of its entry, a matrix or an
/// array as the address of its storage (an 8-byte pointer).
pub const ARG_STRIDE: u32 = 16;

impl Layout {
    /// Computes the layout of the entry function `f` of `module`.
    pub fn of(module: &ir::Module, f: &ir::Function) -> Result<Layout, JitError> {
        let n = f.arguments.len() as u32;
        let mut offset = n.div_ceil(4) * 4;
        let mut out = 0u32;
        let mut args = Vec::with_capacity(f.arguments.len());
        for a in &f.arguments {
            let size = type_size(module, a.ty)?;
            let out_offset = if a.is_output {
                let o = out;
                out = checked_add(out, size)?;
                Some(o)
            } else {
                None
            };
            args.push(ArgLayout {
                name: a.name.clone(),
                ty: a.ty,
                is_output: a.is_output,
                offset,
                size,
                out_offset,
            });
            offset = checked_add(offset, size)?;
        }
        Ok(Layout { args, params_size: offset, out_size: out })
    }

    /// The parameter named `name`.
    pub fn arg(&self, name: &str) -> Option<(usize, &ArgLayout)> {
        self.args.iter().enumerate().find(|(_, a)| a.name == name)
    }
}

fn checked_add(a: u32, b: u32) -> Result<u32, JitError> {
    a.checked_add(b)
        .filter(|&s| s <= MAX_VALUE_SIZE * 16)
        .ok_or_else(|| JitError::Unsupported("shader parameters are too large".into()))
}

/// Size in bytes of a value of type `ty` (see the module docs).
pub fn type_size(module: &ir::Module, ty: Type) -> Result<u32, JitError> {
    let elem = base_size(module, ty.base, 0)?;
    let n = ty.array.unwrap_or(1) as u64;
    let total = elem as u64 * n;
    if total > MAX_VALUE_SIZE as u64 {
        return Err(JitError::Unsupported(format!(
            "a value of type {ty} is larger than {MAX_VALUE_SIZE} bytes"
        )));
    }
    Ok(total as u32)
}

fn base_size(module: &ir::Module, base: BaseType, depth: u32) -> Result<u32, JitError> {
    Ok(match base {
        BaseType::Int | BaseType::Float | BaseType::String => 4,
        BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => 12,
        BaseType::Matrix => 64,
        BaseType::Closure => std::mem::size_of::<ClosureValue>() as u32,
        BaseType::Void => return Err(JitError::InvalidIr("a value of type void".into())),
        BaseType::Struct(id) => {
            // Struct nesting deeper than this is certainly a cycle.
            if depth > 64 {
                return Err(JitError::InvalidIr("recursive struct type".into()));
            }
            let def = module
                .structs
                .get(id.0 as usize)
                .ok_or_else(|| JitError::InvalidIr(format!("unknown struct id {}", id.0)))?;
            let mut s = 0u64;
            for f in &def.fields {
                let e = base_size(module, f.ty.base, depth + 1)? as u64;
                s += e * f.ty.array.unwrap_or(1) as u64;
                if s > MAX_VALUE_SIZE as u64 {
                    return Err(JitError::Unsupported(format!("struct {} is too large", def.name)));
                }
            }
            s as u32
        }
    })
}

/// Byte offset of field `index` of struct type `base`, with its type.
pub fn field_offset(module: &ir::Module, base: BaseType, index: u32) -> Result<(u32, Type), JitError> {
    let BaseType::Struct(id) = base else {
        return Err(JitError::InvalidIr("field access on a non-struct".into()));
    };
    let def = module
        .structs
        .get(id.0 as usize)
        .ok_or_else(|| JitError::InvalidIr(format!("unknown struct id {}", id.0)))?;
    let mut off = 0;
    for (i, f) in def.fields.iter().enumerate() {
        if i as u32 == index {
            return Ok((off, f.ty));
        }
        off += type_size(module, f.ty)?;
    }
    Err(JitError::InvalidIr(format!("struct {} has no field {index}", def.name)))
}

/// Byte offsets (within a value of type `ty`) of every `f32` in it, for
/// the NaN/Inf count. Closures count all their float coefficients.
pub fn float_offsets(module: &ir::Module, ty: Type, base: u32, out: &mut Vec<u32>) -> Result<(), JitError> {
    let elem = Type::scalar(ty.base);
    let size = type_size(module, elem)?;
    for i in 0..ty.array.unwrap_or(1) {
        let at = base + i * size;
        match ty.base {
            BaseType::Float => out.push(at),
            b if b.is_triple() => out.extend([at, at + 4, at + 8]),
            BaseType::Matrix => out.extend((0..16).map(|k| at + 4 * k)),
            BaseType::Closure => closure_float_offsets(at, out),
            BaseType::Struct(id) => {
                let n = module.structs.get(id.0 as usize).map_or(0, |d| d.fields.len());
                for k in 0..n as u32 {
                    let (o, t) = field_offset(module, ty.base, k)?;
                    float_offsets(module, t, at + o, out)?;
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Offsets of the float coefficients of a [`ClosureValue`] at `at`
/// (`lobe_count` and the lobes' `kind` are integers and are skipped).
pub fn closure_float_offsets(at: u32, out: &mut Vec<u32>) {
    use std::mem::offset_of;

    use nimbus_lang::closure::Lobe;
    for o in [
        offset_of!(ClosureValue, emission),
        offset_of!(ClosureValue, sigma_a),
        offset_of!(ClosureValue, diffuse),
    ] {
        out.extend((0..3).map(|k| at + o as u32 + 4 * k));
    }
    // Each lobe's floats: sigma_s, g and param (its `kind` is an integer).
    let lobes = offset_of!(ClosureValue, lobes) as u32;
    let size = std::mem::size_of::<Lobe>() as u32;
    for l in 0..nimbus_lang::closure::MAX_LOBES as u32 {
        let base = at + lobes + l * size;
        out.extend((0..3).map(|k| base + offset_of!(Lobe, sigma_s) as u32 + 4 * k));
        out.extend([base + offset_of!(Lobe, g) as u32, base + offset_of!(Lobe, param) as u32]);
    }
}
