//! The state of one function's lowering and how values are represented.
//!
//! [`Lower`] is the lowering of one IR function into one Cranelift
//! function: its builder, the module-wide [`Shared`] state, where its
//! arguments, locals and emitted expressions live, and its exit blocks.
//! Every other file of `lower/` adds methods to it for one concern.
//! [`lower_function`] is the driver: it sets up the entry block, the
//! arguments and the locals, then lowers the body (`control`) and, for the
//! shader, its prologue and epilogue (`entry`).
//!
//! Values ([`Lowered`]) by the IR type of the expression ([`Repr`]):
//! `int` and `string` (an id) are one `i32`, `float` one `f32`; triples are
//! three `f32`; matrices, arrays, structs and closures live in memory (an
//! address), except closures of static shape (`shape`), which are SSA
//! values too. [`Storage`] is where an emitted expression keeps its value.
//!
//! Imports only the analyses before it (`promote`, `shape`, `ci_plan`).

use std::collections::HashMap;

use cranelift_codegen::ir::{
    self as clif, AbiParam, InstBuilder, MemFlagsData, StackSlot, StackSlotData, StackSlotKind, Value, types,
};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Linkage, Module};
use nimbus_lang::ir::{self, Expression, Handle};
use nimbus_lang::types::{BaseType, Type};

use super::ci_plan::{self, CiPlan};
use super::promote;
use super::shape::{self, Shape, ShapeVars};
use crate::abi::{self, Layout};
use crate::builtins::{self, ShimTy};
use crate::error::JitError;
use crate::message::MessageCall;
use crate::strings::StringTable;

/// The Cranelift type of a pointer.
pub(super) const PTR: clif::Type = types::I64;

/// Module-wide state shared by the functions being lowered.
pub(crate) struct Shared<'m> {
    pub module: &'m ir::Module,
    pub jit: &'m mut JITModule,
    pub func_ids: HashMap<Handle<ir::Function>, FuncId>,
    /// The compiled shader's string table (boxed: code embeds its address).
    pub strings: Box<StringTable>,
    pub shim_ids: HashMap<&'static str, FuncId>,
    /// Descriptors of `printf`/`warning`/`error` call sites (see `message`).
    #[allow(clippy::vec_box)]
    pub messages: Vec<Box<MessageCall>>,
    /// The name of the shader being compiled (messages name it).
    pub shader_name: std::sync::Arc<str>,
    /// Descriptors of `nimbus_generic` call sites (see `builtins`), kept
    /// alive by the compiled shader.
    // Boxed on purpose: code embeds each descriptor's address, which must
    // not move when the Vec grows.
    #[allow(clippy::vec_box)]
    pub generic_calls: Vec<Box<builtins::GenericCall>>,
    /// The shim of every shim call site emitted, in order.
    pub shim_calls: Vec<&'static str>,
}

impl Shared<'_> {
    pub fn intern(&mut self, s: &str) -> i32 {
        self.strings.intern(s)
    }

    /// The module's import of shim `name`, declared on first use.
    pub(super) fn shim_id(&mut self, name: &'static str) -> Result<FuncId, JitError> {
        if let Some(id) = self.shim_ids.get(name) {
            return Ok(*id);
        }
        // Checked against our own table: an unknown import would panic in
        // `finalize_definitions`.
        let shim =
            builtins::shim(name).ok_or_else(|| JitError::Unsupported(format!("no shim named {name}")))?;
        let mut sig = self.jit.make_signature();
        for p in shim.params {
            sig.params.push(AbiParam::new(shim_ty(*p)));
        }
        if let Some(r) = shim.ret {
            sig.returns.push(AbiParam::new(shim_ty(r)));
        }
        let id = self
            .jit
            .declare_function(name, Linkage::Import, &sig)
            .map_err(|e| JitError::Codegen(e.to_string()))?;
        self.shim_ids.insert(name, id);
        Ok(id)
    }
}

fn shim_ty(t: ShimTy) -> clif::Type {
    match t {
        ShimTy::F32 => types::F32,
        ShimTy::I32 => types::I32,
        ShimTy::Ptr => PTR,
    }
}

/// A value during lowering.
#[derive(Copy, Clone, Debug)]
pub(super) enum Lowered {
    /// `int`/`string` (i32) or `float` (f32).
    Scalar(Value),
    /// A `color`, `point`, `vector` or `normal`: three `f32`.
    Triple([Value; 3]),
    /// The address of a value in memory (matrix, array, struct, closure).
    Memory(Value),
    /// A closure of static shape (see `shape`).
    Closure(Shape),
}

impl Lowered {
    pub(super) fn scalar(self) -> Result<Value, JitError> {
        match self {
            Lowered::Scalar(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a scalar value".into())),
        }
    }

    pub(super) fn triple(self) -> Result<[Value; 3], JitError> {
        match self {
            Lowered::Triple(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a triple value".into())),
        }
    }

    pub(super) fn address(self) -> Result<Value, JitError> {
        match self {
            Lowered::Memory(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a value in memory".into())),
        }
    }
}

/// Where an emitted expression (or a promoted local or parameter) keeps
/// its value: Cranelift variables, so a use on another path reads a defined
/// value, or a stack slot.
#[derive(Copy, Clone, Debug)]
pub(super) enum Storage {
    Scalar(Variable),
    Triple([Variable; 3]),
    Memory(StackSlot),
    /// The variables of a closure of static shape.
    Closure(ShapeVars),
}

/// How a value of an IR type is held (see the module docs).
#[derive(Copy, Clone, PartialEq, Eq)]
pub(super) enum Repr {
    Int,
    Float,
    Triple,
    Memory,
}

pub(super) fn repr(ty: Type) -> Result<Repr, JitError> {
    if ty.array.is_some() {
        return Ok(Repr::Memory);
    }
    Ok(match ty.base {
        BaseType::Int | BaseType::String => Repr::Int,
        BaseType::Float => Repr::Float,
        b if b.is_triple() => Repr::Triple,
        BaseType::Matrix | BaseType::Closure | BaseType::Struct(_) => Repr::Memory,
        _ => return Err(JitError::InvalidIr(format!("no value of type {ty}"))),
    })
}

/// Where the arguments of the function being lowered live.
pub(super) enum ArgBase {
    /// The shader: all parameters in one frame slot, at the layout offsets.
    Frame(StackSlot, Vec<u32>),
    /// A user function: one pointer per argument.
    Pointers(Vec<Value>),
}

pub(crate) enum FnKind<'l> {
    /// The shader entry; `outputs`: whether it writes the outputs (the
    /// extinction entry does not).
    Shader {
        layout: &'l Layout,
        outputs: bool,
    },
    User,
}

/// The targets of `continue` and `break` in the innermost loop.
#[derive(Copy, Clone)]
pub(super) struct LoopTargets {
    /// The loop's `continuing` block.
    pub continue_to: clif::Block,
    /// The block after the loop.
    pub break_to: clif::Block,
}

/// The lowering of one function (see the module docs).
pub(crate) struct Lower<'a, 'b, 'm> {
    pub(super) shared: &'a mut Shared<'m>,
    pub(super) builder: FunctionBuilder<'b>,
    /// The IR function being lowered.
    pub(super) function: &'m ir::Function,
    /// The ABI's pointers: `ShaderGlobals`, `Ci`, `ExecContext`.
    pub(super) globals: Value,
    pub(super) ci: Value,
    pub(super) ctx: Value,
    /// Where a user function writes its result.
    pub(super) ret_ptr: Option<Value>,
    pub(super) args: ArgBase,
    /// The stack slot of each local (promoted ones keep theirs unused).
    pub(super) locals: Vec<StackSlot>,
    /// Per expression: where its value lives once emitted.
    pub(super) expr_storage: Vec<Option<Storage>>,
    /// The enclosing loops, innermost last.
    pub(super) loops: Vec<LoopTargets>,
    /// Normal end of the function.
    pub(super) exit: clif::Block,
    /// Budget stop (already counted).
    pub(super) abort: clif::Block,
    pub(super) shim_refs: HashMap<&'static str, clif::FuncRef>,
    pub(super) func_refs: HashMap<Handle<ir::Function>, clif::FuncRef>,
    /// Source span of the statement being lowered (for messages).
    pub(super) span: nimbus_lang::span::Span,
    /// Locals kept in variables instead of their stack slot (`promote`).
    pub(super) promoted_locals: Vec<Option<Storage>>,
    /// Per expression: its lobe count if it is a closure of static shape
    /// (`shape::static_lobes`).
    pub(super) shape_lobes: Vec<Option<u8>>,
    /// The shader's parameters kept in variables (`promote`, `entry`).
    pub(super) promoted_args: Vec<Option<Storage>>,
    /// How the shader writes `Ci` (`ci_plan`); default for user functions.
    pub(super) ci_plan: CiPlan,
    /// A deferred `Ci` (`entry`): its coefficients and its `lobe_count`.
    pub(super) deferred_ci: Option<(ShapeVars, Variable)>,
}

/// Flags of a 4-byte aligned access that cannot trap (our own buffers and
/// stack slots).
pub(super) fn mem() -> MemFlagsData {
    MemFlagsData::trusted()
}

/// Flags of an 8-byte access to 4-byte aligned memory: cannot trap, not
/// claimed aligned.
pub(super) fn wide() -> MemFlagsData {
    MemFlagsData::new().with_notrap()
}

/// Lowers `function` into `builder` (whose signature is already set).
pub(crate) fn lower_function<'m>(
    shared: &mut Shared<'m>,
    mut builder: FunctionBuilder<'_>,
    function: &'m ir::Function,
    kind: FnKind<'_>,
    config: cranelift_codegen::isa::TargetFrontendConfig,
) -> Result<(), JitError> {
    let f = function;
    let entry = builder.create_block();
    builder.append_block_params_for_function_params(entry);
    builder.switch_to_block(entry);
    let params = builder.block_params(entry).to_vec();
    let exit = builder.create_block();
    let abort = builder.create_block();
    let (globals, ci, ctx, ret_ptr, args, shader) = match &kind {
        FnKind::Shader { layout, outputs } => {
            let size = layout.params_size.max(4);
            let frame =
                builder.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size, 2));
            let offs = layout.args.iter().map(|a| a.offset).collect();
            (
                params[0],
                params[3],
                params[4],
                None,
                ArgBase::Frame(frame, offs),
                Some((params[1], params[2], *layout, *outputs)),
            )
        }
        FnKind::User => {
            let args = params[4..].to_vec();
            (params[0], params[1], params[2], Some(params[3]), ArgBase::Pointers(args), None)
        }
    };
    let mut lower = Lower {
        shared,
        builder,
        function,
        globals,
        ci,
        ctx,
        ret_ptr,
        args,
        locals: Vec::new(),
        expr_storage: vec![None; f.expressions.len()],
        loops: Vec::new(),
        exit,
        abort,
        shim_refs: HashMap::new(),
        func_refs: HashMap::new(),
        span: nimbus_lang::span::Span::DUMMY,
        promoted_locals: Vec::new(),
        shape_lobes: shape::static_lobes(f),
        promoted_args: Vec::new(),
        ci_plan: CiPlan::default(),
        deferred_ci: None,
    };
    let l = &mut lower;
    if f.expr_types.len() != f.expressions.len() {
        return Err(JitError::InvalidIr(format!("function {}: expression types missing", f.name)));
    }
    // Locals start at zero so every evaluation is deterministic.
    let scalar = |t: Type| t.array.is_none() && matches!(repr(t), Ok(Repr::Int | Repr::Float | Repr::Triple));
    let promotable = promote::promotable_locals(f, scalar);
    if shader.is_some() {
        let args = promote::promotable_args(f, scalar);
        for (a, ok) in f.arguments.iter().zip(args) {
            let v = if ok { Some(l.zeroed_var(a.ty)?) } else { None };
            l.promoted_args.push(v);
        }
        let callees_name_ci = ci_plan::reachable_name_ci(l.shared.module, f);
        l.ci_plan = ci_plan::ci_plan(f, &l.shape_lobes, callees_name_ci);
    }
    for (i, (_, local)) in f.locals.iter().enumerate() {
        let size = abi::type_size(l.shared.module, local.ty)?;
        let slot = l.builder.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            size.max(4),
            2,
        ));
        l.locals.push(slot);
        if promotable.get(i).copied().unwrap_or(false) {
            let v = l.zeroed_var(local.ty)?;
            l.promoted_locals.push(Some(v));
        } else {
            let addr = l.builder.ins().stack_addr(PTR, slot, 0);
            l.zero(addr, size);
            l.promoted_locals.push(None);
        }
    }
    if let Some((params_ptr, out_ptr, layout, outputs)) = shader {
        l.shader_prologue(params_ptr, layout)?;
        l.block(&f.body)?;
        l.jump_if_open(exit);
        // A budget stop ends the shader through the normal exit.
        l.builder.switch_to_block(abort);
        l.builder.ins().jump(exit, &[]);
        l.builder.switch_to_block(exit);
        l.shader_epilogue(out_ptr, layout, outputs)?;
        l.builder.ins().return_(&[]);
    } else {
        l.block(&f.body)?;
        l.jump_if_open(exit);
        l.builder.switch_to_block(exit);
        let zero = l.builder.ins().iconst(types::I32, 0);
        l.builder.ins().return_(&[zero]);
        l.builder.switch_to_block(abort);
        let one = l.builder.ins().iconst(types::I32, 1);
        l.builder.ins().return_(&[one]);
    }
    l.builder.seal_all_blocks();
    lower.builder.finalize(config);
    Ok(())
}

/// What every file of `lower/` uses: the IR function's types and
/// expressions, value sizes, the execution context's counters.
impl<'m> Lower<'_, '_, 'm> {
    pub(super) fn module(&self) -> &'m ir::Module {
        self.shared.module
    }

    /// The IR type of expression `h`.
    pub(super) fn ty(&self, h: Handle<Expression>) -> Result<Type, JitError> {
        self.function
            .expr_types
            .get(h.index())
            .copied()
            .ok_or_else(|| JitError::InvalidIr(format!("expression {h:?} out of range")))
    }

    pub(super) fn expr(&self, h: Handle<Expression>) -> Result<&'m Expression, JitError> {
        let f: &'m ir::Function = self.function;
        if h.index() >= f.expressions.len() {
            return Err(JitError::InvalidIr(format!("expression {h:?} out of range")));
        }
        Ok(&f.expressions[h])
    }

    /// The size in bytes of a value of type `ty` (`abi`).
    pub(super) fn size(&self, ty: Type) -> Result<u32, JitError> {
        abi::type_size(self.module(), ty)
    }

    /// Adds `amount` (an `i64`) to the `ExecContext` counter at `offset`.
    pub(super) fn ctx_add(&mut self, offset: i32, amount: Value) {
        let old = self.builder.ins().load(types::I64, mem(), self.ctx, offset);
        let new = self.builder.ins().iadd(old, amount);
        self.builder.ins().store(mem(), new, self.ctx, offset);
    }
}
