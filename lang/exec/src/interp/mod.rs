//! The reference interpreter: the definition of what Nimbus IR means.
//!
//! [`run_shader`] evaluates a module's shader function once, for one set of
//! globals, and returns its output parameters, its `Ci` closure and
//! statistics. The JIT is tested against this; where the two disagree, the
//! interpreter is right by definition.
//!
//! Execution model (see `ir.rs`):
//! - Each call has a frame: storage for its arguments and locals, and a
//!   cache holding the value of every expression that has been evaluated
//!   (by an `Emit`, or by a call setting its `CallResult`). Reading an
//!   expression that has no value yet is an [`InterpError`], never garbage.
//! - Pointer expressions (`Local`, `Argument`, `Global` and access chains on
//!   them) are resolved to a *place* (root storage plus a path of element
//!   indices) at the moment a `Load`, `Store` or call uses them. Dynamic
//!   indices are clamped to the valid range; each clamp is counted in
//!   [`ExecStats::index_clamps`].
//! - Loops spend one unit of [`InterpOptions::loop_budget`] per iteration,
//!   summed over all loops of the evaluation (calls included). When the
//!   budget is spent the shader stops where it is, as if it had executed
//!   `exit()`: outputs and `Ci` keep the values they had, and
//!   [`ExecStats::budget_stopped`] is set.
//! - Calls copy input arguments in; `output` arguments are pointers in the
//!   caller whose current value is copied in and whose final value is
//!   copied back when the callee returns.
//! - Shader parameters: each takes the value given in [`ShaderInputs`], or
//!   else runs its default block, in declaration order (a default may read
//!   earlier parameters). A parameter with neither is zero.
//! - `printf`, `warning` and `error` append to [`ExecStats::messages`]
//!   (at most [`MAX_MESSAGES`] per evaluation; the rest are counted in
//!   [`ExecStats::messages_dropped`]). `error()` does not stop the shader,
//!   as in OSL.

mod builtins;
mod exec;
mod format;
mod ops;
mod value;

pub use builtins::{call_pure_builtin, transform_space_matrix};
pub use format::format_osl;
/// The operator semantics, for the optimizer's constant folding.
pub use ops::{binary as binary_op, convert as convert_value, unary as unary_op};
pub use ops::{float_div, float_mod, float_to_int, int_div, int_mod};
pub use value::{IDENTITY, Value, mat_inverse, mat_mul};

use crate::closure::ClosureValue;
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir;
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::Type;

/// Maximum number of messages kept per evaluation.
pub const MAX_MESSAGES: usize = 100;

/// Maximum depth of user-function calls (OSL has no recursion; this only
/// bounds malformed IR).
pub const MAX_CALL_DEPTH: usize = 64;

/// Maximum storage of one call frame (arguments and locals), in scalars.
/// IR sizes are checked against it before anything is allocated.
pub const MAX_FRAME_SCALARS: u64 = 1 << 22;

/// Values for the shader's parameters, by argument index. A missing entry
/// or `None` means "run the parameter's default".
#[derive(Clone, Debug, Default)]
pub struct ShaderInputs {
    pub params: Vec<Option<Value>>,
}

impl ShaderInputs {
    /// No values: every parameter takes its default.
    pub fn defaults() -> ShaderInputs {
        ShaderInputs::default()
    }

    /// Sets the value of parameter `name` of the module's shader. Fails if
    /// there is no shader or no such parameter.
    pub fn set(&mut self, module: &ir::Module, name: &str, value: Value) -> Result<(), InterpError> {
        let f = shader_function(module)?;
        let index = f.arguments.iter().position(|a| a.name == name).ok_or_else(|| {
            InterpError::new(format!("shader `{}` has no parameter `{name}`", f.name), f.span)
        })?;
        if self.params.len() <= index {
            self.params.resize(index + 1, None);
        }
        self.params[index] = Some(value);
        Ok(())
    }

    /// Builder form of [`ShaderInputs::set`].
    pub fn with(
        mut self,
        module: &ir::Module,
        name: &str,
        value: Value,
    ) -> Result<ShaderInputs, InterpError> {
        self.set(module, name, value)?;
        Ok(self)
    }
}

/// The renderer's answers to `texture3d` and `getattribute`.
pub trait FieldLookup {
    /// Samples field `name` at point `p` (common space). `channels` is 1 for
    /// a float result and 3 for a triple result; a scalar field asked for 3
    /// channels should return its value in all three. `None`: no such field
    /// (the call then returns 0 and reports an error message).
    fn texture3d(&self, name: &str, p: [f32; 3], channels: u32) -> Option<[f32; 3]>;

    /// The value of attribute `name`, if the renderer knows it and can give
    /// it as type `ty`; a value of another shape counts as not found.
    /// `getattribute(object, name, v)` asks for `"object:name"`.
    fn getattribute(&self, name: &str, ty: Type) -> Option<Value>;
}

/// A [`FieldLookup`] that knows no fields and no attributes.
#[derive(Copy, Clone, Debug, Default)]
pub struct NoFields;

impl FieldLookup for NoFields {
    fn texture3d(&self, _name: &str, _p: [f32; 3], _channels: u32) -> Option<[f32; 3]> {
        None
    }
    fn getattribute(&self, _name: &str, _ty: Type) -> Option<Value> {
        None
    }
}

/// How to run a shader.
#[derive(Copy, Clone)]
pub struct InterpOptions<'a> {
    /// Loop iterations allowed per evaluation, over all loops.
    pub loop_budget: u64,
    /// Field and attribute lookups.
    pub lookup: &'a dyn FieldLookup,
}

/// Default loop budget: generous for real shaders (noise octaves, ramps),
/// small enough that a runaway loop costs milliseconds, not minutes.
pub const DEFAULT_LOOP_BUDGET: u64 = 1 << 20;

impl Default for InterpOptions<'static> {
    fn default() -> Self {
        InterpOptions { loop_budget: DEFAULT_LOOP_BUDGET, lookup: &NoFields }
    }
}

impl std::fmt::Debug for InterpOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InterpOptions").field("loop_budget", &self.loop_budget).finish_non_exhaustive()
    }
}

/// Which builtin produced a message.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MessageKind {
    Printf,
    Warning,
    Error,
}

/// A message from `printf`, `warning`, `error` or the interpreter itself
/// (e.g. a missing field), naming the shader that produced it.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub kind: MessageKind,
    /// The name of the shader function.
    pub shader: String,
    pub text: String,
    pub span: Span,
}

/// What happened during an evaluation, besides the results.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExecStats {
    /// Dynamic indices that were out of range and clamped.
    pub index_clamps: u64,
    /// True if the loop budget ran out and the shader was stopped.
    pub budget_stopped: bool,
    /// Loop iterations spent.
    pub loop_iterations: u64,
    /// NaN or infinite float components in the outputs and `Ci`.
    pub nan_results: u64,
    pub messages: Vec<Message>,
    /// Messages beyond [`MAX_MESSAGES`], not kept.
    pub messages_dropped: u64,
}

/// The result of one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderResult {
    /// Every `output` parameter, in declaration order: (name, value).
    pub outputs: Vec<(String, Value)>,
    /// The value of `Ci` (the empty closure if never assigned).
    pub ci: ClosureValue,
    pub stats: ExecStats,
}

impl ShaderResult {
    /// The value of output parameter `name`.
    pub fn output(&self, name: &str) -> Option<&Value> {
        self.outputs.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// An evaluation that could not complete: malformed IR, a value of the
/// wrong shape, or a builtin without an implementation. Names the function
/// and the source place.
#[derive(Clone, Debug, PartialEq)]
pub struct InterpError {
    pub message: String,
    pub span: Span,
}

impl InterpError {
    pub fn new(message: impl Into<String>, span: Span) -> InterpError {
        InterpError { message: message.into(), span }
    }
}

impl std::fmt::Display for InterpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for InterpError {}

fn shader_function(module: &ir::Module) -> Result<&ir::Function, InterpError> {
    let h =
        module.shader.ok_or_else(|| InterpError::new("the module has no shader function", Span::DUMMY))?;
    if h.index() >= module.functions.len() {
        return Err(InterpError::new("the module's shader handle is out of range", Span::DUMMY));
    }
    Ok(&module.functions[h])
}

/// Evaluates the module's shader once (see the module docs).
pub fn run_shader(
    module: &ir::Module,
    inputs: &ShaderInputs,
    globals: &ShaderGlobals,
    opts: &InterpOptions,
) -> Result<ShaderResult, InterpError> {
    let f = shader_function(module)?;
    exec::run(module, f, inputs, globals, opts)
}
