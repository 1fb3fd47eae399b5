//! nimbus-jit: lowers checked Nimbus IR (from `nimbus-lang`) to native code
//! with Cranelift.
//!
//! [`Jit::compile`] turns an [`ir::Module`] with a shader entry function into
//! a [`CompiledShader`]: one `JITModule` holding the shader function and the
//! user functions it calls, freed when the `CompiledShader` is dropped. The
//! native function has the C ABI documented in [`abi`]; the runtime calls it
//! through [`CompiledShader::function`] with buffers laid out by
//! [`CompiledShader::layout`]. [`CompiledShader::run`] is the convenience
//! form for tools and tests.
//!
//! Guarantees of generated code (see [`lower`] for how):
//! - no read or write outside its buffers and its own stack: dynamic indices
//!   are clamped (and counted in [`ExecContext::index_clamps`]);
//! - no hang: loops spend a per-evaluation budget; when it runs out the
//!   shader stops, its outputs are written as they stand, and
//!   [`ExecContext::budget_stops`] grows;
//! - no trap: integer division and remainder by zero give 0, and
//!   `INT_MIN / -1` wraps; float division by zero gives 0; float-to-int
//!   conversion saturates;
//! - non-finite output and `Ci` components are counted
//!   ([`ExecContext::nonfinite_results`]).
//!
//! Semantics follow the reference interpreter (`nimbus_lang::interp`), which
//! defines what IR means; every test in `tests/lowering.rs` also runs the
//! interpreter and requires bit-equal outputs, `Ci` and counters.
//!
//! Closures of statically known shape are inline arithmetic (`lower/shape.rs`),
//! the entry's fixed work is kept small (`lower/entry.rs`), and
//! [`CompiledShader::shim_calls`] lists what the code still calls out of
//! line (the library calls no closure shim: `tests/closures.rs`). With
//! [`JitOptions::extinction`] the same module also holds an
//! extinction-only entry ([`extinction`]).
//!
//! The modules, in stage order (each imports only the ones above it):
//! [`error`] and [`strings`] (what every stage names), [`log`] (where
//! messages go), [`abi`] (the calling convention and memory layouts),
//! [`direct`] (typed shims calling the numeric library), [`message`] (the
//! `printf`/`warning`/`error` shim), [`builtins`] (the shim table and the
//! generic shim), [`extinction`] (the IR of the extinction entry), then
//! `lower` (IR to Cranelift, one function at a time). This file drives
//! them: it compiles a module and owns the result. Of the workspace the
//! crate imports only `nimbus-lang` (never the runtime or the CLI).

pub mod error;
pub mod strings;
pub mod log;
pub mod abi;
pub mod direct;
pub mod message;
pub mod builtins;
pub mod extinction;
mod lower;

use std::collections::HashMap;

use cranelift_codegen::ir::{AbiParam, UserFuncName, types};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module, default_libcall_names};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::ir::{self, Handle, Literal, Statement};
use nimbus_lang::types::{BaseType, Type};

pub use abi::{ExecContext, Layout, ShaderFn, ShaderGlobals};
pub use error::JitError;
pub use log::{LogSink, MessageLog};
pub use strings::StringTable;

/// Cranelift's optimisation level.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum OptLevel {
    None,
    #[default]
    Speed,
}

/// Compilation options.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JitOptions {
    pub opt_level: OptLevel,
    /// Run Cranelift's IR verifier on the generated code (on in tests and
    /// debug builds; it costs compile time).
    pub verify: bool,
    /// Also compile the extinction-only entry
    /// ([`CompiledShader::extinction_function`], see [`extinction`]). Off by
    /// default: it compiles a second, transformed copy of the shader, about
    /// doubling compile time.
    pub extinction: bool,
}

impl Default for JitOptions {
    fn default() -> Self {
        JitOptions { opt_level: OptLevel::Speed, verify: cfg!(debug_assertions), extinction: false }
    }
}

/// Cranelift's pass timings on this thread since the last call, as its
/// table (for profiling compile time; the timer has millisecond
/// resolution, so sum many compilations).
pub fn take_pass_timings() -> String {
    cranelift_codegen::timing::take_current().to_string()
}

/// The JIT compiler.
pub struct Jit;

impl Jit {
    /// Compiles the shader of `module` and every user function it calls.
    pub fn compile(module: &ir::Module, opts: &JitOptions) -> Result<CompiledShader, JitError> {
        Self::compile_inner(module, opts, None)
    }

    /// As [`Jit::compile`], also returning a dump of every compiled
    /// function: its Cranelift IR after Cranelift's optimizations, then
    /// the machine code as the backend printed it (registers allocated,
    /// spills and reloads visible). For
    /// debugging and profiling the generated code (`nimbus bench jit
    /// --dump NAME`).
    pub fn compile_dump(
        module: &ir::Module,
        opts: &JitOptions,
    ) -> Result<(CompiledShader, String), JitError> {
        let mut dump = String::new();
        let s = Self::compile_inner(module, opts, Some(&mut dump))?;
        Ok((s, dump))
    }

    fn compile_inner(
        module: &ir::Module,
        opts: &JitOptions,
        mut dump: Option<&mut String>,
    ) -> Result<CompiledShader, JitError> {
        let shader = module.shader.ok_or_else(|| JitError::InvalidIr("the module has no shader".into()))?;
        if shader.index() >= module.functions.len() {
            return Err(JitError::InvalidIr("shader handle out of range".into()));
        }
        let entry = &module.functions[shader];
        let layout = Layout::of(module, entry)?;
        let reachable = reachable_functions(module, shader)?;

        let isa = target_isa(opts)?;
        let mut jb = JITBuilder::with_isa(isa, default_libcall_names());
        // Imports resolve through the shim table (a `match`, no per-compile
        // symbol map to build); the lowering imports nothing else.
        jb.symbol_lookup_fn(Box::new(|name| builtins::shim(name).map(|s| s.addr)));
        let jit = JITModule::new(jb);
        // From here on `guard` owns the module, so every error path frees it.
        let mut guard = ModuleGuard(Some(jit));
        let jit = guard.0.as_mut().ok_or_else(|| JitError::Codegen("module lost".into()))?;

        let mut parts = Parts {
            strings: Box::default(),
            shim_ids: HashMap::new(),
            messages: Vec::new(),
            generic_calls: Vec::new(),
            shim_calls: Vec::new(),
        };
        let mut ctx = jit.make_context();
        let mut fctx = FunctionBuilderContext::new();
        let entry_id = define_module(
            jit,
            &mut ctx,
            &mut fctx,
            module,
            &reachable,
            &layout,
            "",
            true,
            &mut parts,
            dump.as_deref_mut(),
        )?;
        // The extinction entry: the same ABI and layout, from the
        // transformed IR (see `extinction`); skipped when the transform or
        // its layout does not fit (it is an optimization, never an error).
        let ext_module = if opts.extinction { extinction::transform(module) } else { None };
        let mut ext_id = None;
        if let Some(em) = &ext_module
            && let Some(eh) = em.shader
            && Layout::of(em, &em.functions[eh]).is_ok_and(|l| l == layout)
        {
            let reachable = reachable_functions(em, eh)?;
            ext_id = Some(define_module(
                jit, &mut ctx, &mut fctx, em, &reachable, &layout, "ext_", false, &mut parts, dump,
            )?);
        }
        jit.finalize_definitions().map_err(codegen)?;
        let code = jit.get_finalized_function(entry_id);
        // SAFETY: the function was defined with exactly the ABI of
        // `ShaderFn` (five pointer arguments, no result).
        let function = unsafe { std::mem::transmute::<*const u8, ShaderFn>(code) };
        // SAFETY: as for `function`.
        let extinction = ext_id
            .map(|id| unsafe { std::mem::transmute::<*const u8, ShaderFn>(jit.get_finalized_function(id)) });
        Ok(CompiledShader {
            _code: guard,
            function,
            extinction,
            layout,
            strings: parts.strings,
            _generic_calls: parts.generic_calls,
            _messages: parts.messages,
            shim_calls: parts.shim_calls,
            defaults: entry.arguments.iter().map(|a| a.default_value.clone()).collect(),
        })
    }
}

/// What the functions of a compiled shader share (moved through each
/// module's `lower::Shared`).
struct Parts {
    strings: Box<StringTable>,
    shim_ids: HashMap<&'static str, FuncId>,
    #[allow(clippy::vec_box)]
    messages: Vec<Box<message::MessageCall>>,
    #[allow(clippy::vec_box)]
    generic_calls: Vec<Box<builtins::GenericCall>>,
    shim_calls: Vec<&'static str>,
}

/// Declares and defines the shader of `module` (named with `prefix`) and
/// the user functions `reachable`; returns the shader's id. `outputs`:
/// whether the entry writes the outputs (the extinction entry does not).
#[allow(clippy::too_many_arguments)]
fn define_module(
    jit: &mut JITModule,
    ctx: &mut cranelift_codegen::Context,
    fctx: &mut FunctionBuilderContext,
    module: &ir::Module,
    reachable: &[Handle<ir::Function>],
    layout: &Layout,
    prefix: &str,
    outputs: bool,
    parts: &mut Parts,
    mut dump: Option<&mut String>,
) -> Result<FuncId, JitError> {
    let shader = module.shader.ok_or_else(|| JitError::InvalidIr("the module has no shader".into()))?;
    let entry = &module.functions[shader];
    let mut sig = jit.make_signature();
    for _ in 0..5 {
        sig.params.push(AbiParam::new(types::I64));
    }
    let entry_id = jit
        .declare_function(&format!("{prefix}shader_{}", entry.name), Linkage::Local, &sig)
        .map_err(codegen)?;
    let mut func_ids = HashMap::new();
    let mut user_sigs = Vec::new();
    for &h in reachable {
        let f = &module.functions[h];
        let mut s = jit.make_signature();
        for _ in 0..4 + f.arguments.len() {
            s.params.push(AbiParam::new(types::I64));
        }
        s.returns.push(AbiParam::new(types::I32));
        let id = jit
            .declare_function(&format!("{prefix}fn{}_{}", h.index(), f.name), Linkage::Local, &s)
            .map_err(codegen)?;
        func_ids.insert(h, id);
        user_sigs.push((h, id, s));
    }
    let mut shared = lower::Shared {
        module,
        jit,
        func_ids,
        strings: std::mem::take(&mut parts.strings),
        shim_ids: std::mem::take(&mut parts.shim_ids),
        messages: std::mem::take(&mut parts.messages),
        shader_name: entry.name.as_str().into(),
        generic_calls: std::mem::take(&mut parts.generic_calls),
        shim_calls: std::mem::take(&mut parts.shim_calls),
    };
    let r = (|| {
        ctx.func.signature = sig;
        ctx.func.name = UserFuncName::user(0, entry_id.as_u32());
        let kind = lower::FnKind::Shader { layout, outputs };
        define(&mut shared, ctx, fctx, entry, entry_id, kind, dump.as_deref_mut())?;
        for (h, id, s) in user_sigs {
            ctx.func.signature = s;
            ctx.func.name = UserFuncName::user(0, id.as_u32());
            let f = &module.functions[h];
            define(&mut shared, ctx, fctx, f, id, lower::FnKind::User, dump.as_deref_mut())?;
        }
        Ok(entry_id)
    })();
    parts.strings = shared.strings;
    parts.shim_ids = shared.shim_ids;
    parts.messages = shared.messages;
    parts.generic_calls = shared.generic_calls;
    parts.shim_calls = shared.shim_calls;
    r
}

/// The host ISA with the Cranelift flags of `opts`. Detecting the host and
/// building the ISA (its flag tables, the backend) costs a measurable part
/// of a small shader's compile time, and the result depends only on the
/// options, so it is built once per option set and shared (`OwnedTargetIsa`
/// is an `Arc` of an immutable, thread-safe ISA).
fn target_isa(opts: &JitOptions) -> Result<cranelift_codegen::isa::OwnedTargetIsa, JitError> {
    use std::sync::{Mutex, OnceLock};
    type Cache = Mutex<Vec<((OptLevel, bool), cranelift_codegen::isa::OwnedTargetIsa)>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (opts.opt_level, opts.verify);
    let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
    if let Some((_, isa)) = cache.lock().unwrap_or_else(|p| p.into_inner()).iter().find(|(k, _)| *k == key) {
        return Ok(isa.clone());
    }
    let mut flags = settings::builder();
    let set = |f: &mut settings::Builder, k: &str, v: &str| {
        f.set(k, v).map_err(|e| JitError::Codegen(format!("setting {k}: {e}")))
    };
    set(&mut flags, "opt_level", if opts.opt_level == OptLevel::Speed { "speed" } else { "none" })?;
    set(&mut flags, "enable_verifier", if opts.verify { "true" } else { "false" })?;
    set(&mut flags, "is_pic", "false")?;
    set(&mut flags, "use_colocated_libcalls", "false")?;
    let isa = cranelift_native::builder()
        .map_err(|e| JitError::Codegen(format!("host not supported: {e}")))?
        .finish(settings::Flags::new(flags))
        .map_err(|e| JitError::Codegen(e.to_string()))?;
    cache.lock().unwrap_or_else(|p| p.into_inner()).push((key, isa.clone()));
    Ok(isa)
}

fn codegen(e: impl std::fmt::Display) -> JitError {
    JitError::Codegen(e.to_string())
}

fn define<'m>(
    shared: &mut lower::Shared<'m>,
    ctx: &mut cranelift_codegen::Context,
    fctx: &mut FunctionBuilderContext,
    f: &'m ir::Function,
    id: FuncId,
    kind: lower::FnKind<'_>,
    dump: Option<&mut String>,
) -> Result<(), JitError> {
    let config = shared.jit.target_config();
    let builder = FunctionBuilder::new(&mut ctx.func, fctx);
    let r = lower::lower_function(shared, builder, f, kind, config);
    if let Err(e) = r {
        shared.jit.clear_context(ctx);
        return Err(e);
    }
    ctx.set_disasm(dump.is_some());
    let r = shared.jit.define_function(id, ctx).map_err(|e| match e {
        cranelift_module::ModuleError::Compilation(cranelift_codegen::CodegenError::Verifier(v)) => {
            JitError::Codegen(format!("verifier: {v}\n{}", ctx.func.display()))
        }
        e => JitError::Codegen(format!("{e:?}")),
    });
    if let (Some(d), true) = (dump, r.is_ok()) {
        use std::fmt::Write;
        let _ =
            writeln!(d, "; function {} (Cranelift IR after optimization)\n{}", f.name, ctx.func.display());
        let vcode = ctx.compiled_code().and_then(|c| c.vcode.as_deref()).unwrap_or("(no disassembly)\n");
        let size = ctx.compiled_code().map_or(0, |c| c.code_buffer().len());
        let _ = writeln!(d, "; function {} machine code, {size} bytes\n{vcode}", f.name);
    }
    shared.jit.clear_context(ctx);
    r
}

/// User functions reachable from the shader, checking there is no
/// recursion (OSL has none; a recursive call would overflow the stack).
fn reachable_functions(
    module: &ir::Module,
    shader: Handle<ir::Function>,
) -> Result<Vec<Handle<ir::Function>>, JitError> {
    fn calls(b: &ir::Block, out: &mut Vec<Handle<ir::Function>>) {
        for s in &b.stmts {
            match s {
                Statement::Call { function, .. } => out.push(*function),
                Statement::Block(b) => calls(b, out),
                Statement::If { accept, reject, .. } => {
                    calls(accept, out);
                    calls(reject, out);
                }
                Statement::Loop { body, continuing, .. } => {
                    calls(body, out);
                    calls(continuing, out);
                }
                _ => {}
            }
        }
    }
    fn callees(module: &ir::Module, h: Handle<ir::Function>) -> Vec<Handle<ir::Function>> {
        let f = &module.functions[h];
        let mut out = Vec::new();
        calls(&f.body, &mut out);
        for a in &f.arguments {
            if let Some(d) = &a.default {
                calls(d, &mut out);
            }
        }
        out
    }
    // Depth-first with colours: 1 = on the stack, 2 = done.
    let mut state = vec![0u8; module.functions.len()];
    let mut order = Vec::new();
    let mut stack = vec![(shader, false)];
    while let Some((h, done)) = stack.pop() {
        if h.index() >= module.functions.len() {
            return Err(JitError::InvalidIr("call of an unknown function".into()));
        }
        if done {
            state[h.index()] = 2;
            if h != shader {
                order.push(h);
            }
            continue;
        }
        match state[h.index()] {
            1 => {
                return Err(JitError::Unsupported(format!(
                    "recursive call of `{}`",
                    module.functions[h].name
                )));
            }
            2 => continue,
            _ => {}
        }
        state[h.index()] = 1;
        stack.push((h, true));
        for c in callees(module, h) {
            if c.index() >= module.functions.len() {
                return Err(JitError::InvalidIr("call of an unknown function".into()));
            }
            match state[c.index()] {
                1 => {
                    return Err(JitError::Unsupported(format!(
                        "recursive call of `{}`",
                        module.functions[c].name
                    )));
                }
                0 => stack.push((c, false)),
                _ => {}
            }
        }
    }
    Ok(order)
}

/// Owns a `JITModule` and frees its code memory when dropped (dropping a
/// `JITModule` alone leaks it).
struct ModuleGuard(Option<JITModule>);

impl Drop for ModuleGuard {
    fn drop(&mut self) {
        if let Some(m) = self.0.take() {
            // SAFETY: the only pointers into this module's code are the
            // `ShaderFn` of the `CompiledShader` that owns this guard, which
            // is being dropped with it (or, on a compile error, none).
            unsafe { m.free_memory() };
        }
    }
}

/// A compiled shader: native code plus the layouts to call it.
pub struct CompiledShader {
    // Held for its `Drop`, which frees the code `function` points into.
    _code: ModuleGuard,
    function: ShaderFn,
    extinction: Option<ShaderFn>,
    layout: Layout,
    // Boxed: generated code embeds the table's address.
    strings: Box<StringTable>,
    // The descriptors the code's `nimbus_generic` calls point to: they
    // must live as long as `_code`.
    // Boxed on purpose: code embeds each descriptor's address, which must
    // not move when the Vec grows.
    #[allow(clippy::vec_box)]
    _generic_calls: Vec<Box<builtins::GenericCall>>,
    // The descriptors of `printf`/`warning`/`error` call sites, likewise.
    #[allow(clippy::vec_box)]
    _messages: Vec<Box<message::MessageCall>>,
    shim_calls: Vec<&'static str>,
    defaults: Vec<Option<Literal>>,
}

// SAFETY: the code memory is immutable after `finalize_definitions`, and the
// generated function keeps no state of its own (all state is in the
// caller's buffers and `ExecContext`); the string table is behind a Mutex.
unsafe impl Send for CompiledShader {}
unsafe impl Sync for CompiledShader {}

/// What one [`CompiledShader::run`] produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Output parameters in declaration order: name and value.
    pub outputs: Vec<(String, Literal)>,
    pub ci: ClosureValue,
    /// The counters of this evaluation.
    pub stats: ExecContext,
}

impl CompiledShader {
    /// The native entry point (see [`abi`] for the contract).
    pub fn function(&self) -> ShaderFn {
        self.function
    }

    /// The extinction-only entry, when compiled ([`JitOptions::extinction`]):
    /// the same ABI and buffers as [`Self::function`], but only `Ci`'s
    /// sigma_a and the sum of its lobes' sigma_s are meaningful (bit-identical
    /// to the full entry's); emission, diffuse and the lobes' `g` are
    /// unspecified, `out` is left untouched, and the non-finite count covers
    /// only its own `Ci`. For tentative collisions and transmittance.
    pub fn extinction_function(&self) -> Option<ShaderFn> {
        self.extinction
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The id generated code uses for string `s`, adding it to the table if
    /// new (equal strings always get equal ids).
    pub fn string_id(&self, s: &str) -> i32 {
        self.strings.intern(s)
    }

    /// The string with id `id`.
    pub fn string(&self, id: i32) -> Option<String> {
        self.strings.get(id)
    }

    /// The builtins this shader calls through the generic shim
    /// (`builtins::nimbus_generic`), one entry per call site. Every builtin
    /// with a typed shim or an inline lowering is absent.
    pub fn generic_builtins(&self) -> Vec<&'static str> {
        self._generic_calls.iter().map(|c| c.name).collect()
    }

    /// The shim of every shim call site in the compiled code (the shader
    /// and the user functions it calls), in emission order: what the code
    /// calls out of line. Inline lowerings and Cranelift's own libcalls
    /// (`memcpy`, `memset`) are absent.
    pub fn shim_calls(&self) -> &[&'static str] {
        &self.shim_calls
    }

    /// How many call sites call a closure shim (`nimbus_closure_*`): zero
    /// when every closure expression has a static shape (see
    /// `lower/shape.rs`).
    pub fn closure_shim_calls(&self) -> usize {
        self.shim_calls.iter().filter(|s| s.starts_with("nimbus_closure_")).count()
    }

    /// The shader's string table.
    pub fn strings(&self) -> &StringTable {
        &self.strings
    }

    /// The constant default of each parameter, where the checker found one.
    pub fn default_values(&self) -> &[Option<Literal>] {
        &self.defaults
    }

    /// Encodes a parameter value into the parameter block layout.
    pub fn encode(&self, ty: Type, value: &Literal, out: &mut Vec<u8>) -> Result<(), String> {
        let push_f = |out: &mut Vec<u8>, x: f32| out.extend_from_slice(&x.to_ne_bytes());
        match (value, ty.array) {
            (Literal::Aggregate(items), Some(n)) => {
                if items.len() != n as usize {
                    return Err(format!("expected {n} elements for {ty}, got {}", items.len()));
                }
                for it in items {
                    self.encode(ty.element(), it, out)?;
                }
                return Ok(());
            }
            (_, Some(_)) => return Err(format!("expected an array value for {ty}")),
            _ => {}
        }
        match (ty.base, value) {
            (BaseType::Int, Literal::Int(i)) => out.extend_from_slice(&i.to_ne_bytes()),
            (BaseType::Float, Literal::Float(x)) => push_f(out, *x),
            (BaseType::Float, Literal::Int(i)) => push_f(out, *i as f32),
            (b, Literal::Triple(t)) if b.is_triple() => t.iter().for_each(|x| push_f(out, *x)),
            (b, Literal::Float(x)) if b.is_triple() => (0..3).for_each(|_| push_f(out, *x)),
            (b, Literal::Int(i)) if b.is_triple() => (0..3).for_each(|_| push_f(out, *i as f32)),
            (BaseType::Matrix, Literal::Matrix(m)) => m.iter().for_each(|x| push_f(out, *x)),
            (BaseType::Matrix, Literal::Float(x)) => {
                (0..16).for_each(|k| push_f(out, if k % 5 == 0 { *x } else { 0.0 }))
            }
            (BaseType::String, Literal::String(s)) => out.extend_from_slice(&self.string_id(s).to_ne_bytes()),
            (BaseType::Closure, Literal::NullClosure) => {
                out.extend(std::iter::repeat_n(0u8, std::mem::size_of::<ClosureValue>()))
            }
            (BaseType::Struct(_), Literal::Aggregate(_)) => {
                return Err(format!("struct parameter values are not supported ({ty})"));
            }
            _ => return Err(format!("a {value:?} is not a value of type {ty}")),
        }
        Ok(())
    }

    /// Decodes a value of type `ty` from `bytes` (the output layout).
    pub fn decode(&self, ty: Type, bytes: &[u8]) -> Literal {
        let f = |k: usize| {
            bytes.get(4 * k..4 * k + 4).map_or(0.0, |b| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
        };
        let i = |k: usize| {
            bytes.get(4 * k..4 * k + 4).map_or(0, |b| i32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
        };
        if let Some(n) = ty.array {
            let et = ty.element();
            let es = abi_elem_size(et);
            return Literal::Aggregate(
                (0..n as usize)
                    .map(|k| self.decode(et, bytes.get(k * es..(k + 1) * es).unwrap_or(&[])))
                    .collect(),
            );
        }
        match ty.base {
            BaseType::Int => Literal::Int(i(0)),
            BaseType::Float => Literal::Float(f(0)),
            b if b.is_triple() => Literal::Triple([f(0), f(1), f(2)]),
            BaseType::Matrix => Literal::Matrix(std::array::from_fn(f)),
            BaseType::String => Literal::String(self.string(i(0)).unwrap_or_default()),
            _ => Literal::Aggregate(Vec::new()),
        }
    }

    /// Runs the shader once. `params[i]` is the value of parameter `i`
    /// (`None`: run its default). Strings, arrays of scalars and triples,
    /// matrices are accepted; struct-typed parameters always use their
    /// default here.
    pub fn run(
        &self,
        globals: &ShaderGlobals,
        params: &[Option<Literal>],
        loop_budget: u64,
    ) -> Result<RunResult, String> {
        self.run_inner(globals, params, loop_budget, std::ptr::null_mut())
    }

    /// As [`CompiledShader::run`], with `printf`/`warning`/`error` output
    /// going to `log`.
    pub fn run_logged(
        &self,
        globals: &ShaderGlobals,
        params: &[Option<Literal>],
        loop_budget: u64,
        log: &mut MessageLog,
    ) -> Result<RunResult, String> {
        self.run_inner(globals, params, loop_budget, log)
    }

    fn run_inner(
        &self,
        globals: &ShaderGlobals,
        params: &[Option<Literal>],
        loop_budget: u64,
        log: *mut MessageLog,
    ) -> Result<RunResult, String> {
        let lay = &self.layout;
        // u32 words keep the buffers 4-byte aligned.
        let mut block = vec![0u32; (lay.params_size as usize).div_ceil(4).max(1)];
        {
            // SAFETY: reinterpreting the u32 buffer as bytes.
            let bytes =
                unsafe { std::slice::from_raw_parts_mut(block.as_mut_ptr() as *mut u8, block.len() * 4) };
            for (i, a) in lay.args.iter().enumerate() {
                let Some(Some(v)) = params.get(i) else { continue };
                let mut enc = Vec::new();
                self.encode(a.ty, v, &mut enc).map_err(|e| format!("parameter {}: {e}", a.name))?;
                if enc.len() != a.size as usize {
                    return Err(format!(
                        "parameter {}: encoded {} bytes, expected {}",
                        a.name,
                        enc.len(),
                        a.size
                    ));
                }
                bytes[a.offset as usize..(a.offset + a.size) as usize].copy_from_slice(&enc);
                bytes[i] = 1;
            }
        }
        let mut out = vec![0u32; (lay.out_size as usize).div_ceil(4).max(1)];
        let mut ci = ClosureValue::NULL;
        let mut ctx = ExecContext::new(loop_budget);
        ctx.log = log;
        // SAFETY: the buffers have the sizes of the layout, are 4-byte
        // aligned, and live across the call; `ctx` is exclusive, and `log`
        // is null or the caller's exclusive borrow.
        unsafe {
            (self.function)(
                globals,
                block.as_ptr() as *const u8,
                out.as_mut_ptr() as *mut u8,
                &mut ci,
                &mut ctx,
            );
        }
        // SAFETY: reinterpreting the u32 buffer as bytes.
        let out_bytes = unsafe { std::slice::from_raw_parts(out.as_ptr() as *const u8, out.len() * 4) };
        let outputs = lay
            .args
            .iter()
            .filter_map(|a| {
                let o = a.out_offset? as usize;
                Some((a.name.clone(), self.decode(a.ty, &out_bytes[o..o + a.size as usize])))
            })
            .collect();
        ctx.log = std::ptr::null_mut();
        Ok(RunResult { outputs, ci, stats: ctx })
    }
}

fn abi_elem_size(t: Type) -> usize {
    match t.base {
        BaseType::Int | BaseType::Float | BaseType::String => 4,
        b if b.is_triple() => 12,
        BaseType::Matrix => 64,
        BaseType::Closure => std::mem::size_of::<ClosureValue>(),
        _ => 0,
    }
}
