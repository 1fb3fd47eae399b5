//! IR -> Cranelift lowering of one function.
//!
//! Representation of values (decided by the IR type of an expression):
//! - `int` and `string` (an id) are one `i32`, `float` one `f32`: a
//!   Cranelift [`Variable`] per emitted expression.
//! - triples are three `f32` variables.
//! - matrices, arrays, structs and closures live in memory: each emitted
//!   expression of such a type owns a stack slot, written when its `Emit`
//!   runs. Literals are materialised at each use.
//!
//! Using variables (not raw SSA values) for emitted expressions means an
//! expression read on a path where its `Emit` did not run reads a defined
//! value (zero) instead of producing invalid SSA; the validator rejects such
//! IR anyway, but generated code stays well-defined.
//!
//! Pointer expressions (`Local`, `Argument`, `Global`, access chains on
//! them) are lowered to addresses at each use; every dynamic index is clamped
//! and each clamp adds one to `ExecContext::index_clamps`.
//!
//! Control: every function has an `abort` block. A loop whose budget runs
//! out counts one budget stop and jumps to it; in the shader, `abort` runs
//! the normal exit (copy out the outputs, count non-finite results); in a
//! user function it returns status 1, and the caller, seeing a non-zero
//! status after the call, jumps to its own `abort`.
//!
//! User functions are separate Cranelift functions with the signature
//! `(globals, ci, ctx, ret_ptr, arg_ptr...) -> i32 status`; the caller
//! copies each input argument into a fresh slot (copy-in) and passes
//! `output` arguments through a fresh slot copied back after the call
//! (copy-out), as the IR specifies.

use std::collections::HashMap;

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{
    self as clif, AbiParam, InstBuilder, MemFlagsData, StackSlot, StackSlotData, StackSlotKind, Value, types,
};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Linkage, Module};
use nimbus_lang::builtins::TABLE;
use nimbus_lang::ir::{self, BinaryOp, ClosureKind, Expression, Handle, Literal, Statement, UnaryOp};
use nimbus_lang::types::{BaseType, Type};

use crate::JitError;
use crate::abi::{self, ARG_STRIDE, ExecContext, Layout};
use crate::builtins::{self, How, Inline, ShimTy};

mod direct;
mod entry;
mod promote;
mod shape;

use shape::{Shape, ShapeVars};

const PTR: clif::Type = types::I64;

/// Module-wide state shared by the functions being lowered.
pub(crate) struct Shared<'m> {
    pub module: &'m ir::Module,
    pub jit: &'m mut JITModule,
    pub func_ids: HashMap<Handle<ir::Function>, FuncId>,
    /// The compiled shader's string table (boxed: code embeds its address).
    pub strings: Box<crate::StringTable>,
    pub shim_ids: HashMap<&'static str, FuncId>,
    /// Descriptors of `printf`/`warning`/`error` call sites (see `log`).
    #[allow(clippy::vec_box)]
    pub messages: Vec<Box<crate::log::MessageCall>>,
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

    fn shim_id(&mut self, name: &'static str) -> Result<FuncId, JitError> {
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
enum Rv {
    /// `int`/`string` (i32) or `float` (f32).
    S(Value),
    T([Value; 3]),
    /// Address of a value in memory.
    M(Value),
    /// A closure of static shape (see `shape`).
    C(Shape),
}

impl Rv {
    fn s(self) -> Result<Value, JitError> {
        match self {
            Rv::S(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a scalar value".into())),
        }
    }
    fn t(self) -> Result<[Value; 3], JitError> {
        match self {
            Rv::T(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a triple value".into())),
        }
    }
    fn m(self) -> Result<Value, JitError> {
        match self {
            Rv::M(v) => Ok(v),
            _ => Err(JitError::InvalidIr("expected a value in memory".into())),
        }
    }
}

#[derive(Copy, Clone, Debug)]
enum Slot {
    S(Variable),
    T([Variable; 3]),
    M(StackSlot),
    C(ShapeVars),
}

#[derive(Copy, Clone, PartialEq, Eq)]
enum Repr {
    Int,
    Float,
    Triple,
    Mem,
}

fn repr(ty: Type) -> Result<Repr, JitError> {
    if ty.array.is_some() {
        return Ok(Repr::Mem);
    }
    Ok(match ty.base {
        BaseType::Int | BaseType::String => Repr::Int,
        BaseType::Float => Repr::Float,
        b if b.is_triple() => Repr::Triple,
        BaseType::Matrix | BaseType::Closure | BaseType::Struct(_) => Repr::Mem,
        _ => return Err(JitError::InvalidIr(format!("no value of type {ty}"))),
    })
}

/// Where the arguments of the function being lowered live.
enum ArgBase {
    /// The shader: all parameters in one frame slot, at the layout offsets.
    Frame(StackSlot, Vec<u32>),
    /// A user function: one pointer per argument.
    Ptrs(Vec<Value>),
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

pub(crate) struct Lower<'a, 'b, 'm> {
    sh: &'a mut Shared<'m>,
    b: FunctionBuilder<'b>,
    f: &'m ir::Function,
    globals: Value,
    ci: Value,
    ctx: Value,
    ret_ptr: Option<Value>,
    args: ArgBase,
    locals: Vec<StackSlot>,
    slots: Vec<Option<Slot>>,
    loops: Vec<(clif::Block, clif::Block)>,
    /// Normal end of the function.
    exit: clif::Block,
    /// Budget stop (already counted).
    abort: clif::Block,
    shim_refs: HashMap<&'static str, clif::FuncRef>,
    func_refs: HashMap<Handle<ir::Function>, clif::FuncRef>,
    /// Source span of the statement being lowered (for messages).
    span: nimbus_lang::span::Span,
    /// Locals kept in variables instead of their stack slot (`promote`).
    promoted: Vec<Option<Slot>>,
    /// Per expression: its lobe count if it is a closure of static shape
    /// (`shape::static_lobes`).
    shapes: Vec<Option<u8>>,
    /// The shader's parameters kept in variables (`promote`, `entry`).
    promoted_args: Vec<Option<Slot>>,
    /// How the shader writes `Ci` (`entry::ci_plan`); default for user
    /// functions.
    ci_plan: entry::CiPlan,
    /// A deferred `Ci` (`entry`): its coefficients and its `lobe_count`.
    ci_vars: Option<(ShapeVars, Variable)>,
}

fn mem() -> MemFlagsData {
    MemFlagsData::trusted()
}

/// Flags of an 8-byte access to 4-byte aligned memory: cannot trap, not
/// claimed aligned.
fn wide() -> MemFlagsData {
    MemFlagsData::new().with_notrap()
}

/// Lowers `f` into the builder `b` (whose signature is already set).
pub(crate) fn lower_function<'m>(
    sh: &mut Shared<'m>,
    mut b: FunctionBuilder<'_>,
    f: &'m ir::Function,
    kind: FnKind<'_>,
    config: cranelift_codegen::isa::TargetFrontendConfig,
) -> Result<(), JitError> {
    let entry = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.switch_to_block(entry);
    let params = b.block_params(entry).to_vec();
    let exit = b.create_block();
    let abort = b.create_block();
    let (globals, ci, ctx, ret_ptr, args, shader) = match &kind {
        FnKind::Shader { layout, outputs } => {
            let size = layout.params_size.max(4);
            let frame = b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size, 2));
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
            (params[0], params[1], params[2], Some(params[3]), ArgBase::Ptrs(args), None)
        }
    };
    let mut l = Lower {
        sh,
        b,
        f,
        globals,
        ci,
        ctx,
        ret_ptr,
        args,
        locals: Vec::new(),
        slots: vec![None; f.expressions.len()],
        loops: Vec::new(),
        exit,
        abort,
        shim_refs: HashMap::new(),
        func_refs: HashMap::new(),
        span: nimbus_lang::span::Span::DUMMY,
        promoted: Vec::new(),
        shapes: shape::static_lobes(f),
        promoted_args: Vec::new(),
        ci_plan: entry::CiPlan::default(),
        ci_vars: None,
    };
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
        let callees_name_ci = reachable_name_ci(l.sh.module, f);
        l.ci_plan = entry::ci_plan(f, &l.shapes, callees_name_ci);
    }
    for (i, (_, local)) in f.locals.iter().enumerate() {
        let size = abi::type_size(l.sh.module, local.ty)?;
        let slot =
            l.b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size.max(4), 2));
        l.locals.push(slot);
        if promotable.get(i).copied().unwrap_or(false) {
            let v = match repr(local.ty)? {
                Repr::Int => {
                    let var = l.b.declare_var(types::I32);
                    let z = l.b.ins().iconst(types::I32, 0);
                    l.b.def_var(var, z);
                    Slot::S(var)
                }
                Repr::Float => {
                    let var = l.b.declare_var(types::F32);
                    let z = l.b.ins().f32const(0.0);
                    l.b.def_var(var, z);
                    Slot::S(var)
                }
                _ => {
                    let vars = [(); 3].map(|_| l.b.declare_var(types::F32));
                    let z = l.b.ins().f32const(0.0);
                    vars.iter().for_each(|v| l.b.def_var(*v, z));
                    Slot::T(vars)
                }
            };
            l.promoted.push(Some(v));
        } else {
            let addr = l.b.ins().stack_addr(PTR, slot, 0);
            l.zero(addr, size);
            l.promoted.push(None);
        }
    }
    if let Some((params_ptr, out_ptr, layout, outputs)) = shader {
        l.shader_prologue(params_ptr, layout)?;
        l.block(&f.body)?;
        l.jump_if_open(exit);
        // A budget stop ends the shader through the normal exit.
        l.b.switch_to_block(abort);
        l.b.ins().jump(exit, &[]);
        l.b.switch_to_block(exit);
        l.shader_epilogue(out_ptr, layout, outputs)?;
        l.b.ins().return_(&[]);
    } else {
        l.block(&f.body)?;
        l.jump_if_open(exit);
        l.b.switch_to_block(exit);
        let zero = l.b.ins().iconst(types::I32, 0);
        l.b.ins().return_(&[zero]);
        l.b.switch_to_block(abort);
        let one = l.b.ins().iconst(types::I32, 1);
        l.b.ins().return_(&[one]);
    }
    l.b.seal_all_blocks();
    l.b.finalize(config);
    Ok(())
}

impl<'m> Lower<'_, '_, 'm> {
    fn module(&self) -> &'m ir::Module {
        self.sh.module
    }

    fn ty(&self, h: Handle<Expression>) -> Result<Type, JitError> {
        self.f
            .expr_types
            .get(h.index())
            .copied()
            .ok_or_else(|| JitError::InvalidIr(format!("expression {h:?} out of range")))
    }

    fn expr(&self, h: Handle<Expression>) -> Result<&'m Expression, JitError> {
        let f: &'m ir::Function = self.f;
        if h.index() >= f.expressions.len() {
            return Err(JitError::InvalidIr(format!("expression {h:?} out of range")));
        }
        Ok(&f.expressions[h])
    }

    fn size(&self, ty: Type) -> Result<u32, JitError> {
        abi::type_size(self.module(), ty)
    }

    fn is_open(&self) -> bool {
        // A block is open if it has no terminator yet.
        match self.b.current_block() {
            Some(blk) => match self.b.func.layout.last_inst(blk) {
                Some(inst) => !self.b.func.dfg.insts[inst].opcode().is_terminator(),
                None => true,
            },
            None => false,
        }
    }

    fn jump_if_open(&mut self, to: clif::Block) {
        if self.is_open() {
            self.b.ins().jump(to, &[]);
        }
    }

    /// After a terminator, continue in a fresh (unreachable) block so the
    /// statements that follow still lower.
    fn dead_block(&mut self) {
        let blk = self.b.create_block();
        self.b.switch_to_block(blk);
    }

    fn temp(&mut self, size: u32) -> Value {
        let slot =
            self.b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size.max(4), 2));
        self.b.ins().stack_addr(PTR, slot, 0)
    }

    fn ctx_add(&mut self, offset: i32, amount: Value) {
        let old = self.b.ins().load(types::I64, mem(), self.ctx, offset);
        let new = self.b.ins().iadd(old, amount);
        self.b.ins().store(mem(), new, self.ctx, offset);
    }

    // -- memory helpers ----------------------------------------------------

    fn zero(&mut self, addr: Value, size: u32) {
        if size > 256 {
            let c = self.sh.jit.target_config();
            let z = self.b.ins().iconst(types::I8, 0);
            let n = self.b.ins().iconst(PTR, size as i64);
            self.b.call_memset(c, addr, z, n);
            return;
        }
        // 8-byte stores where they fit: half the instructions (values are
        // only 4-byte aligned, so the flags do not claim alignment).
        let z8 = self.b.ins().iconst(types::I64, 0);
        let z4 = self.b.ins().iconst(types::I32, 0);
        let mut o = 0;
        while o < size {
            if size - o >= 8 {
                self.b.ins().store(wide(), z8, addr, o as i32);
                o += 8;
            } else {
                self.b.ins().store(mem(), z4, addr, o as i32);
                o += 4;
            }
        }
    }

    fn copy(&mut self, dst: Value, src: Value, size: u32) {
        if size > 256 {
            let c = self.sh.jit.target_config();
            let n = self.b.ins().iconst(PTR, size as i64);
            self.b.call_memmove(c, dst, src, n);
            return;
        }
        // Load everything first, so overlapping copies are correct; 8-byte
        // words where they fit, as in `zero`.
        let mut words = Vec::with_capacity(size as usize / 8 + 1);
        let mut o = 0;
        while o < size {
            let (ty, flags, n) = if size - o >= 8 { (types::I64, wide(), 8) } else { (types::I32, mem(), 4) };
            words.push((o as i32, self.b.ins().load(ty, flags, src, o as i32)));
            o += n;
        }
        for (o, w) in words {
            let flags = if self.b.func.dfg.value_type(w) == types::I64 { wide() } else { mem() };
            self.b.ins().store(flags, w, dst, o);
        }
    }

    fn load(&mut self, addr: Value, ty: Type, dst: Option<Value>) -> Result<Rv, JitError> {
        Ok(match repr(ty)? {
            Repr::Int => Rv::S(self.b.ins().load(types::I32, mem(), addr, 0)),
            Repr::Float => Rv::S(self.b.ins().load(types::F32, mem(), addr, 0)),
            Repr::Triple => Rv::T([0, 4, 8].map(|o| self.b.ins().load(types::F32, mem(), addr, o))),
            Repr::Mem => {
                let size = self.size(ty)?;
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(size),
                };
                self.copy(dst, addr, size);
                Rv::M(dst)
            }
        })
    }

    fn store(&mut self, addr: Value, ty: Type, v: Rv) -> Result<(), JitError> {
        match (repr(ty)?, v) {
            (Repr::Int | Repr::Float, Rv::S(x)) => {
                self.b.ins().store(mem(), x, addr, 0);
            }
            (Repr::Triple, Rv::T(t)) => {
                for (k, x) in t.into_iter().enumerate() {
                    self.b.ins().store(mem(), x, addr, 4 * k as i32);
                }
            }
            (Repr::Mem, Rv::M(src)) => {
                let size = self.size(ty)?;
                self.copy(addr, src, size);
            }
            (Repr::Mem, Rv::C(s)) if ty == Type::CLOSURE => self.store_shape(addr, s),
            _ => return Err(JitError::InvalidIr(format!("storing a value of the wrong shape as {ty}"))),
        }
        Ok(())
    }

    // -- shader prologue / epilogue ----------------------------------------

    fn arg_addr(&mut self, i: u32) -> Result<Value, JitError> {
        match &self.args {
            ArgBase::Frame(slot, offs) => {
                let off = *offs
                    .get(i as usize)
                    .ok_or_else(|| JitError::InvalidIr(format!("argument {i} out of range")))?;
                let slot = *slot;
                Ok(self.b.ins().stack_addr(PTR, slot, off as i32))
            }
            ArgBase::Ptrs(p) => p
                .get(i as usize)
                .copied()
                .ok_or_else(|| JitError::InvalidIr(format!("argument {i} out of range"))),
        }
    }

    // -- statements --------------------------------------------------------

    fn block(&mut self, blk: &'m ir::Block) -> Result<(), JitError> {
        for (i, stmt) in blk.stmts.iter().enumerate() {
            if !self.is_open() {
                self.dead_block();
            }
            self.span = blk.spans.get(i).copied().unwrap_or(nimbus_lang::span::Span::DUMMY);
            self.statement(stmt)?;
        }
        Ok(())
    }

    fn statement(&mut self, stmt: &'m Statement) -> Result<(), JitError> {
        match stmt {
            Statement::Emit(range) => {
                if range.end as usize > self.f.expressions.len() {
                    return Err(JitError::InvalidIr("emit range out of bounds".into()));
                }
                for h in range.iter() {
                    self.emit(h)?;
                }
            }
            Statement::Block(b) => self.block(b)?,
            Statement::If { condition, accept, reject } => {
                let c = self.value(*condition)?;
                let cty = self.ty(*condition)?;
                let c = self.truth(c, cty)?;
                let (then_b, else_b, join) =
                    (self.b.create_block(), self.b.create_block(), self.b.create_block());
                self.b.ins().brif(c, then_b, &[], else_b, &[]);
                self.b.switch_to_block(then_b);
                self.block(accept)?;
                self.jump_if_open(join);
                self.b.switch_to_block(else_b);
                self.block(reject)?;
                self.jump_if_open(join);
                self.b.switch_to_block(join);
            }
            Statement::Loop { body, continuing, break_if } => {
                let header = self.b.create_block();
                let body_b = self.b.create_block();
                let cont_b = self.b.create_block();
                let exit_b = self.b.create_block();
                let stop_b = self.b.create_block();
                self.b.ins().jump(header, &[]);
                // Each iteration spends one unit of the evaluation's budget.
                self.b.switch_to_block(header);
                let left = self.b.ins().load(types::I64, mem(), self.ctx, ExecContext::offset_budget_left());
                self.b.ins().brif(left, body_b, &[], stop_b, &[]);
                self.b.set_cold_block(stop_b);
                self.b.switch_to_block(stop_b);
                let one = self.b.ins().iconst(types::I64, 1);
                self.ctx_add(ExecContext::offset_budget_stops(), one);
                self.b.ins().jump(self.abort, &[]);
                self.b.switch_to_block(body_b);
                let left = self.b.ins().iadd_imm_s(left, -1);
                self.b.ins().store(mem(), left, self.ctx, ExecContext::offset_budget_left());
                self.loops.push((cont_b, exit_b));
                self.block(body)?;
                self.jump_if_open(cont_b);
                self.b.switch_to_block(cont_b);
                self.block(continuing)?;
                self.loops.pop();
                if self.is_open() {
                    match break_if {
                        Some(c) => {
                            let v = self.value(*c)?;
                            let cty = self.ty(*c)?;
                            let t = self.truth(v, cty)?;
                            self.b.ins().brif(t, exit_b, &[], header, &[]);
                        }
                        None => {
                            self.b.ins().jump(header, &[]);
                        }
                    }
                }
                self.b.switch_to_block(exit_b);
            }
            Statement::Break => {
                let (_, exit) =
                    *self.loops.last().ok_or_else(|| JitError::InvalidIr("break outside a loop".into()))?;
                self.b.ins().jump(exit, &[]);
            }
            Statement::Continue => {
                let (cont, _) = *self
                    .loops
                    .last()
                    .ok_or_else(|| JitError::InvalidIr("continue outside a loop".into()))?;
                self.b.ins().jump(cont, &[]);
            }
            Statement::Return { value } => {
                if let Some(v) = value {
                    let ptr = self
                        .ret_ptr
                        .ok_or_else(|| JitError::InvalidIr("the shader returns a value".into()))?;
                    let rv = self.value(*v)?;
                    let ty = self.f.result;
                    self.store(ptr, ty, rv)?;
                }
                self.b.ins().jump(self.exit, &[]);
            }
            Statement::Store { pointer, value } => {
                let ty = self.ty(*pointer)?;
                let v = self.value(*value)?;
                let vty = self.ty(*value)?;
                let v = self.coerce(v, vty, ty)?;
                if let (Some((vars, count)), Some((h, n)), Expression::Global(ir::Global::Ci)) =
                    (self.ci_vars, self.ci_plan.deferred, self.expr(*pointer)?)
                    && h == Some(*value)
                {
                    // The one store of a deferred Ci: the epilogue writes it.
                    let Rv::C(s) = v else {
                        return Err(JitError::InvalidIr("a deferred Ci store of a closure in memory".into()));
                    };
                    self.def_shape(vars, s)?;
                    let c = self.b.ins().iconst(types::I32, n as i64);
                    self.b.def_var(count, c);
                    return Ok(());
                }
                match (self.promoted_local(*pointer)?, v) {
                    (Some(Slot::S(var)), Rv::S(x)) => self.b.def_var(var, x),
                    (Some(Slot::T(vars)), Rv::T(t)) => {
                        for (var, x) in vars.into_iter().zip(t) {
                            self.b.def_var(var, x);
                        }
                    }
                    (Some(_), _) => return Err(JitError::InvalidIr("store of the wrong shape".into())),
                    (None, v) => {
                        let addr = self.pointer(*pointer)?;
                        self.store(addr, ty, v)?;
                    }
                }
            }
            Statement::Call { function, arguments, result } => self.call(*function, arguments, *result)?,
            Statement::CallBuiltin { func, arguments, result } => {
                let name = builtin_name(*func)?;
                if let Some(done) = self.output_builtin(name, arguments, *result)? {
                    return Ok(done);
                }
                if let (Some(kind), None) = (message_kind(name), result) {
                    return self.message(kind, name, arguments);
                }
                if !self.fast_builtin(name, arguments, result.map(|r| self.ty(r)).transpose()?)? {
                    let Some(r) = result else {
                        return Err(JitError::Unsupported(format!("builtin `{name}` as a statement")));
                    };
                    let rty = self.ty(*r)?;
                    let v = match self.direct_builtin(name, arguments, rty)? {
                        Some(v) => v,
                        None => self.generic_builtin(name, arguments, rty)?,
                    };
                    self.set_slot(*r, v)?;
                    return Ok(());
                }
                let mut args = Vec::with_capacity(arguments.len());
                for a in arguments {
                    if self.is_pointer(*a)? {
                        return Err(JitError::Unsupported(format!("builtin `{name}` with output arguments")));
                    }
                    args.push((self.value(*a)?, self.ty(*a)?));
                }
                let Some(r) = result else {
                    return Err(JitError::Unsupported(format!("builtin `{name}` as a statement")));
                };
                let rty = self.ty(*r)?;
                let v = self.builtin(name, &args, rty)?;
                self.set_slot(*r, v)?;
            }
        }
        Ok(())
    }

    fn call(
        &mut self,
        function: Handle<ir::Function>,
        arguments: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
    ) -> Result<(), JitError> {
        let module = self.module();
        if function.index() >= module.functions.len() {
            return Err(JitError::InvalidIr("call of an unknown function".into()));
        }
        let callee = &module.functions[function];
        if callee.arguments.len() != arguments.len() {
            return Err(JitError::InvalidIr(format!(
                "call of {} with {} arguments",
                callee.name,
                arguments.len()
            )));
        }
        let fref = match self.func_refs.get(&function) {
            Some(r) => *r,
            None => {
                let id =
                    *self.sh.func_ids.get(&function).ok_or_else(|| {
                        JitError::InvalidIr(format!("function {} not declared", callee.name))
                    })?;
                let r = self.sh.jit.declare_func_in_func(id, self.b.func);
                self.func_refs.insert(function, r);
                r
            }
        };
        let ret = if callee.result != Type::VOID {
            let size = self.size(callee.result)?;
            let p = self.temp(size);
            self.zero(p, size);
            p
        } else {
            self.b.ins().iconst(PTR, 0)
        };
        let mut call_args = vec![self.globals, self.ci, self.ctx, ret];
        let mut copy_back = Vec::new();
        for (param, &a) in callee.arguments.iter().zip(arguments) {
            let size = self.size(param.ty)?;
            let tmp = self.temp(size);
            if param.is_output {
                let p = self.pointer(a)?;
                self.copy(tmp, p, size);
                copy_back.push((p, tmp, size));
            } else {
                let v = self.value(a)?;
                let vty = self.ty(a)?;
                let v = self.coerce(v, vty, param.ty)?;
                self.store(tmp, param.ty, v)?;
            }
            call_args.push(tmp);
        }
        let inst = self.b.ins().call(fref, &call_args);
        let status = self.b.inst_results(inst)[0];
        for (p, tmp, size) in copy_back {
            self.copy(p, tmp, size);
        }
        if let Some(r) = result {
            let v = self.load(ret, callee.result, None)?;
            self.set_slot(r, v)?;
        }
        let cont = self.b.create_block();
        self.b.ins().brif(status, self.abort, &[], cont, &[]);
        self.b.switch_to_block(cont);
        Ok(())
    }

    // -- expressions -------------------------------------------------------

    /// Stores argument values into `buf`, value `i` at `i * ARG_STRIDE` (a
    /// scalar, a triple's three scalars, or a pointer to memory): the
    /// argument block that the generic and message shims read.
    fn store_args(&mut self, vals: &[Option<Rv>], buf: StackSlot) {
        for (i, v) in vals.iter().enumerate() {
            let off = (i as u32 * ARG_STRIDE) as i32;
            match v {
                None => {}
                Some(Rv::S(x)) | Some(Rv::M(x)) => {
                    self.b.ins().stack_store(PTR, *x, buf, off);
                }
                Some(Rv::T(t)) => {
                    for (k, x) in t.iter().enumerate() {
                        self.b.ins().stack_store(PTR, *x, buf, off + 4 * k as i32);
                    }
                }
                // No builtin or message takes a closure (their argument
                // specs reject it before any value is stored).
                Some(Rv::C(_)) => {}
            }
        }
    }

    fn slot_for(&mut self, h: Handle<Expression>) -> Result<Slot, JitError> {
        if let Some(s) = self.slots[h.index()] {
            return Ok(s);
        }
        let ty = self.ty(h)?;
        let s = match repr(ty)? {
            Repr::Int => Slot::S(self.b.declare_var(types::I32)),
            Repr::Float => Slot::S(self.b.declare_var(types::F32)),
            Repr::Triple => Slot::T([(); 3].map(|_| self.b.declare_var(types::F32))),
            Repr::Mem if ty == Type::CLOSURE && self.shapes.get(h.index()).copied().flatten().is_some() => {
                let n = self.shapes[h.index()].unwrap_or(0);
                Slot::C(self.shape_vars(n))
            }
            Repr::Mem => {
                let size = self.size(ty)?;
                Slot::M(self.b.create_sized_stack_slot(StackSlotData::new(
                    StackSlotKind::ExplicitSlot,
                    size.max(4),
                    2,
                )))
            }
        };
        self.slots[h.index()] = Some(s);
        Ok(s)
    }

    fn set_slot(&mut self, h: Handle<Expression>, v: Rv) -> Result<(), JitError> {
        match (self.slot_for(h)?, v) {
            (Slot::S(var), Rv::S(x)) => self.b.def_var(var, x),
            (Slot::T(vars), Rv::T(t)) => {
                for (var, x) in vars.into_iter().zip(t) {
                    self.b.def_var(var, x);
                }
            }
            (Slot::M(slot), Rv::M(src)) => {
                let ty = self.ty(h)?;
                let size = self.size(ty)?;
                let dst = self.b.ins().stack_addr(PTR, slot, 0);
                self.copy(dst, src, size);
            }
            (Slot::C(vars), Rv::C(s)) => self.def_shape(vars, s)?,
            (Slot::M(slot), Rv::C(s)) => {
                let dst = self.b.ins().stack_addr(PTR, slot, 0);
                self.store_shape(dst, s);
            }
            _ => return Err(JitError::InvalidIr(format!("expression {h:?} has a value of the wrong shape"))),
        }
        Ok(())
    }

    fn emit(&mut self, h: Handle<Expression>) -> Result<(), JitError> {
        let e = self.expr(h)?;
        if e.needs_no_emit() || self.is_pointer(h)? {
            // Pointers and literals are lowered at each use.
            return Ok(());
        }
        let dst = match self.slot_for(h)? {
            Slot::M(slot) => Some(self.b.ins().stack_addr(PTR, slot, 0)),
            _ => None,
        };
        let v = self.compute(h, dst)?;
        match (self.slot_for(h)?, v) {
            (Slot::M(_), Rv::M(addr)) if Some(addr) == dst => Ok(()),
            _ => self.set_slot(h, v),
        }
    }

    /// The value of expression `h` at this point.
    fn value(&mut self, h: Handle<Expression>) -> Result<Rv, JitError> {
        let e = self.expr(h)?;
        if let Expression::Literal(lit) = e {
            let ty = self.ty(h)?;
            if let (Literal::NullClosure, true) = (lit, ty == Type::CLOSURE) {
                return Ok(Rv::C(self.null_shape()));
            }
            return self.literal(lit, ty, None);
        }
        if self.is_pointer(h)? {
            return Err(JitError::InvalidIr(format!("pointer expression {h:?} used as a value")));
        }
        let Some(slot) = self.slots[h.index()] else {
            return Err(JitError::InvalidIr(format!("expression {h:?} used before it is evaluated")));
        };
        Ok(match slot {
            Slot::S(v) => Rv::S(self.b.use_var(v)),
            Slot::T(v) => Rv::T(v.map(|v| self.b.use_var(v))),
            Slot::M(s) => Rv::M(self.b.ins().stack_addr(PTR, s, 0)),
            Slot::C(v) => Rv::C(self.use_shape(v)),
        })
    }

    /// The variables of `h` if it names a promoted local or (in the
    /// shader) a promoted parameter.
    fn promoted_local(&self, h: Handle<Expression>) -> Result<Option<Slot>, JitError> {
        Ok(match self.expr(h)? {
            Expression::Local(l) => self.promoted.get(l.index()).copied().flatten(),
            Expression::Argument(i) => self.promoted_args.get(*i as usize).copied().flatten(),
            _ => None,
        })
    }

    /// Fresh variables for a value of type `ty` (int, float or triple),
    /// defined as zero at this point.
    fn zeroed_var(&mut self, ty: Type) -> Result<Slot, JitError> {
        Ok(match repr(ty)? {
            Repr::Int => {
                let var = self.b.declare_var(types::I32);
                let z = self.b.ins().iconst(types::I32, 0);
                self.b.def_var(var, z);
                Slot::S(var)
            }
            Repr::Float => {
                let var = self.b.declare_var(types::F32);
                let z = self.b.ins().f32const(0.0);
                self.b.def_var(var, z);
                Slot::S(var)
            }
            Repr::Triple => {
                let vars = [(); 3].map(|_| self.b.declare_var(types::F32));
                let z = self.b.ins().f32const(0.0);
                vars.iter().for_each(|v| self.b.def_var(*v, z));
                Slot::T(vars)
            }
            Repr::Mem => return Err(JitError::InvalidIr(format!("no variable for a {ty}"))),
        })
    }

    fn is_pointer(&self, h: Handle<Expression>) -> Result<bool, JitError> {
        Ok(match self.expr(h)? {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                if *base >= h {
                    return Err(JitError::InvalidIr(format!("expression {h:?} uses a later operand")));
                }
                self.is_pointer(*base)?
            }
            _ => false,
        })
    }

    fn literal(&mut self, lit: &Literal, ty: Type, dst: Option<Value>) -> Result<Rv, JitError> {
        let r = repr(ty)?;
        Ok(match (lit, r) {
            (Literal::Int(i), Repr::Int) => Rv::S(self.b.ins().iconst(types::I32, *i as i64)),
            (Literal::Int(i), Repr::Float) => Rv::S(self.b.ins().f32const(*i as f32)),
            (Literal::Float(x), Repr::Float) => Rv::S(self.b.ins().f32const(*x)),
            (Literal::Float(x), Repr::Triple) => {
                let v = self.b.ins().f32const(*x);
                Rv::T([v; 3])
            }
            (Literal::Triple(t), Repr::Triple) => Rv::T(t.map(|x| self.b.ins().f32const(x))),
            (Literal::String(s), Repr::Int) if ty.base == BaseType::String => {
                let id = self.sh.intern(s);
                Rv::S(self.b.ins().iconst(types::I32, id as i64))
            }
            (_, Repr::Mem) => {
                let size = self.size(ty)?;
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(size),
                };
                self.write_literal(lit, ty, dst, 0)?;
                Rv::M(dst)
            }
            _ => return Err(JitError::InvalidIr(format!("literal {lit:?} of type {ty}"))),
        })
    }

    fn write_literal(&mut self, lit: &Literal, ty: Type, addr: Value, off: u32) -> Result<(), JitError> {
        if let Some(n) = ty.array {
            let Literal::Aggregate(elems) = lit else {
                return Err(JitError::InvalidIr(format!("literal {lit:?} of array type {ty}")));
            };
            if elems.len() != n as usize {
                return Err(JitError::InvalidIr(format!(
                    "array literal of {} elements for {ty}",
                    elems.len()
                )));
            }
            let et = ty.element();
            let es = self.size(et)?;
            for (i, e) in elems.iter().enumerate() {
                self.write_literal(e, et, addr, off + i as u32 * es)?;
            }
            return Ok(());
        }
        match (lit, ty.base) {
            (Literal::Matrix(m), BaseType::Matrix) => {
                for (k, x) in m.iter().enumerate() {
                    let v = self.b.ins().f32const(*x);
                    self.b.ins().store(mem(), v, addr, (off + 4 * k as u32) as i32);
                }
            }
            (Literal::Float(x), BaseType::Matrix) => {
                let v = self.b.ins().f32const(*x);
                let z = self.b.ins().f32const(0.0);
                for k in 0..16u32 {
                    self.b.ins().store(mem(), if k % 5 == 0 { v } else { z }, addr, (off + 4 * k) as i32);
                }
            }
            (Literal::NullClosure, BaseType::Closure) => {
                let a = self.b.ins().iadd_imm_s(addr, off as i64);
                self.zero(a, std::mem::size_of::<nimbus_lang::closure::ClosureValue>() as u32);
            }
            (Literal::Aggregate(fields), BaseType::Struct(_)) => {
                for (i, fl) in fields.iter().enumerate() {
                    let (fo, fty) = abi::field_offset(self.module(), ty.base, i as u32)?;
                    self.write_literal(fl, fty, addr, off + fo)?;
                }
            }
            _ => {
                let v = self.literal(lit, ty, None)?;
                let a = self.b.ins().iadd_imm_s(addr, off as i64);
                self.store(a, ty, v)?;
            }
        }
        Ok(())
    }

    /// Clamps a dynamic index to `[0, len)`, counting a clamp.
    fn clamp_index(&mut self, idx: Value, len: u32) -> Value {
        let hi = self.b.ins().iconst(types::I32, len.saturating_sub(1) as i64);
        let below = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, idx, 0);
        let above = self.b.ins().icmp(IntCC::SignedGreaterThan, idx, hi);
        let bad = self.b.ins().bor(below, above);
        let bad = self.b.ins().uextend(types::I64, bad);
        self.ctx_add(ExecContext::offset_index_clamps(), bad);
        let zero = self.b.ins().iconst(types::I32, 0);
        let c = self.b.ins().smax(idx, zero);
        self.b.ins().smin(c, hi)
    }

    /// Element type, element size and element count of an indexable type.
    fn element_of(&self, ty: Type) -> Result<(Type, u32, u32), JitError> {
        if let Some(n) = ty.array {
            let et = ty.element();
            return Ok((et, self.size(et)?, n));
        }
        if ty.base.is_triple() {
            return Ok((Type::FLOAT, 4, 3));
        }
        Err(JitError::InvalidIr(format!("indexing a value of type {ty}")))
    }

    /// Byte offset (as an i64 value) and element type of an access.
    fn access_offset(&mut self, h: Handle<Expression>) -> Result<(Handle<Expression>, Value), JitError> {
        match self.expr(h)? {
            Expression::Access { base, index } => {
                let bty = self.ty(*base)?;
                let (_, es, n) = self.element_of(bty)?;
                let i = self.value(*index)?.s()?;
                let i = self.clamp_index(i, n);
                let i = self.b.ins().sextend(PTR, i);
                let off = self.b.ins().imul_imm_s(i, es as i64);
                Ok((*base, off))
            }
            Expression::AccessIndex { base, index } => {
                let bty = self.ty(*base)?;
                let off = if let BaseType::Struct(_) = bty.base
                    && bty.array.is_none()
                {
                    abi::field_offset(self.module(), bty.base, *index)?.0
                } else {
                    let (_, es, n) = self.element_of(bty)?;
                    if *index >= n {
                        return Err(JitError::InvalidIr(format!(
                            "constant index {index} out of range for {bty}"
                        )));
                    }
                    index * es
                };
                Ok((*base, self.b.ins().iconst(PTR, off as i64)))
            }
            Expression::AccessMatrix { base, row, col } => {
                let r = self.value(*row)?.s()?;
                let c = self.value(*col)?.s()?;
                let r = self.clamp_index(r, 4);
                let c = self.clamp_index(c, 4);
                let r4 = self.b.ins().imul_imm_s(r, 4);
                let k = self.b.ins().iadd(r4, c);
                let k = self.b.ins().sextend(PTR, k);
                Ok((*base, self.b.ins().imul_imm_s(k, 4)))
            }
            _ => Err(JitError::InvalidIr("not an access".into())),
        }
    }

    /// The address a pointer expression names.
    fn pointer(&mut self, h: Handle<Expression>) -> Result<Value, JitError> {
        match self.expr(h)? {
            Expression::Local(l) => {
                let slot =
                    *self.locals.get(l.index()).ok_or_else(|| JitError::InvalidIr("unknown local".into()))?;
                Ok(self.b.ins().stack_addr(PTR, slot, 0))
            }
            Expression::Argument(i) => self.arg_addr(*i),
            Expression::Global(ir::Global::Ci) => Ok(self.ci),
            Expression::Global(g) => {
                let o = abi::global_offset(*g).unwrap_or(0);
                Ok(self.b.ins().iadd_imm_s(self.globals, o as i64))
            }
            Expression::Access { .. } | Expression::AccessIndex { .. } | Expression::AccessMatrix { .. } => {
                let (base, off) = self.access_offset(h)?;
                let b = self.pointer(base)?;
                Ok(self.b.ins().iadd(b, off))
            }
            _ => Err(JitError::InvalidIr(format!("expression {h:?} is not a pointer"))),
        }
    }

    /// Computes an emitted expression. `dst` is the expression's own slot
    /// for in-memory types.
    fn compute(&mut self, h: Handle<Expression>, dst: Option<Value>) -> Result<Rv, JitError> {
        let ty = self.ty(h)?;
        let e = self.expr(h)?;
        // Operands come earlier in the arena (the validator's invariant;
        // checked here because it is what makes evaluation order sound).
        let check = |o: Handle<Expression>| {
            if o < h {
                Ok(())
            } else {
                Err(JitError::InvalidIr(format!("expression {h:?} uses a later operand")))
            }
        };
        match e {
            Expression::Load { pointer } => {
                check(*pointer)?;
                if let Some(slot) = self.promoted_local(*pointer)? {
                    return Ok(match slot {
                        Slot::S(v) => Rv::S(self.b.use_var(v)),
                        Slot::T(v) => Rv::T(v.map(|v| self.b.use_var(v))),
                        Slot::M(_) | Slot::C(_) => {
                            return Err(JitError::InvalidIr("promoted local in memory".into()));
                        }
                    });
                }
                let p = self.pointer(*pointer)?;
                self.load(p, ty, dst)
            }
            Expression::Access { base, index } => {
                check(*base)?;
                check(*index)?;
                let bty = self.ty(*base)?;
                if bty.is_triple() {
                    let t = self.value(*base)?.t()?;
                    let i = self.value(*index)?.s()?;
                    let i = self.clamp_index(i, 3);
                    let is1 = self.b.ins().icmp_imm_s(IntCC::Equal, i, 1);
                    let is2 = self.b.ins().icmp_imm_s(IntCC::Equal, i, 2);
                    let a = self.b.ins().select(is1, t[1], t[0]);
                    return Ok(Rv::S(self.b.ins().select(is2, t[2], a)));
                }
                self.value_access(h, ty, dst)
            }
            Expression::AccessIndex { base, index } => {
                check(*base)?;
                let bty = self.ty(*base)?;
                if bty.is_triple() {
                    let t = self.value(*base)?.t()?;
                    return t
                        .get(*index as usize)
                        .map(|v| Rv::S(*v))
                        .ok_or_else(|| JitError::InvalidIr("component index out of range".into()));
                }
                self.value_access(h, ty, dst)
            }
            Expression::AccessMatrix { base, .. } => {
                check(*base)?;
                self.value_access(h, ty, dst)
            }
            Expression::Unary { op, operand } => {
                check(*operand)?;
                let v = self.value(*operand)?;
                let oty = self.ty(*operand)?;
                self.unary(*op, v, oty, dst)
            }
            Expression::Binary { op, left, right } => {
                check(*left)?;
                check(*right)?;
                let a = self.value(*left)?;
                let b = self.value(*right)?;
                let (lt, rt) = (self.ty(*left)?, self.ty(*right)?);
                self.binary(*op, a, lt, b, rt, dst)
            }
            Expression::Select { condition, accept, reject } => {
                check(*condition)?;
                check(*accept)?;
                check(*reject)?;
                let cty = self.ty(*condition)?;
                let c = self.value(*condition)?;
                let c = self.truth(c, cty)?;
                let a = self.value(*accept)?;
                let r = self.value(*reject)?;
                let aty = self.ty(*accept)?;
                let a = self.coerce(a, aty, ty)?;
                let rty = self.ty(*reject)?;
                let r = self.coerce(r, rty, ty)?;
                Ok(match (a, r) {
                    (Rv::S(a), Rv::S(r)) => Rv::S(self.b.ins().select(c, a, r)),
                    (Rv::T(a), Rv::T(r)) => Rv::T([0, 1, 2].map(|k| self.b.ins().select(c, a[k], r[k]))),
                    (Rv::C(a), Rv::C(r)) if a.lobe.is_some() == r.lobe.is_some() => {
                        Rv::C(self.select_shape(c, a, r)?)
                    }
                    (a @ (Rv::M(_) | Rv::C(_)), r @ (Rv::M(_) | Rv::C(_))) => {
                        let (a, r) = (self.materialize(a)?, self.materialize(r)?);
                        let src = self.b.ins().select(c, a, r);
                        let size = self.size(ty)?;
                        let dst =
                            dst.ok_or_else(|| JitError::InvalidIr("select without a destination".into()))?;
                        self.copy(dst, src, size);
                        Rv::M(dst)
                    }
                    _ => return Err(JitError::InvalidIr("select of mismatched values".into())),
                })
            }
            Expression::Convert { operand, to } => {
                check(*operand)?;
                let v = self.value(*operand)?;
                let from = self.ty(*operand)?;
                if *to != ty {
                    return Err(JitError::InvalidIr(format!("convert to {to} recorded with type {ty}")));
                }
                self.convert(v, from, *to, dst)
            }
            Expression::Compose { components } => {
                for c in components {
                    check(*c)?;
                }
                self.compose(components, ty, dst)
            }
            Expression::Builtin { func, args } => {
                let name = builtin_name(*func)?;
                for a in args {
                    check(*a)?;
                }
                if !self.fast_builtin(name, args, Some(ty))? {
                    if let Some(v) = self.direct_builtin(name, args, ty)? {
                        return Ok(v);
                    }
                    return self.generic_builtin(name, args, ty);
                }
                let mut vals = Vec::with_capacity(args.len());
                for a in args {
                    vals.push((self.value(*a)?, self.ty(*a)?));
                }
                self.builtin(name, &vals, ty)
            }
            Expression::Closure { kind, args } => {
                for a in args {
                    check(*a)?;
                }
                self.closure(*kind, args)
            }
            Expression::ClosureMul { closure, weight } => {
                check(*closure)?;
                check(*weight)?;
                let c = self.value(*closure)?;
                let w = self.value(*weight)?;
                let wty = self.ty(*weight)?;
                let w = self.coerce(w, wty, Type::COLOR)?.t()?;
                if let Rv::C(s) = c {
                    return Ok(Rv::C(self.scaled_shape(s, w)));
                }
                let c = self.materialize(c)?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
                self.call_shim("nimbus_closure_scale", &[dst, c, w[0], w[1], w[2]])?;
                Ok(Rv::M(dst))
            }
            Expression::ClosureAdd { left, right } => {
                check(*left)?;
                check(*right)?;
                let a = self.value(*left)?;
                let b = self.value(*right)?;
                match (a, b) {
                    (Rv::C(x), Rv::C(y)) if x.lobe.is_none() || y.lobe.is_none() => {
                        return Ok(Rv::C(self.added_shape(x, y)?));
                    }
                    (Rv::M(m), Rv::C(y)) if y.lobe.is_none() => {
                        let dst =
                            dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
                        self.add_mem_shape0(m, y, dst);
                        return Ok(Rv::M(dst));
                    }
                    _ => {}
                }
                // Lobes on both sides merge by run-time `g` equality: the
                // general path, through memory.
                let a = self.materialize(a)?;
                let b = self.materialize(b)?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
                self.call_shim("nimbus_closure_add", &[dst, a, b])?;
                Ok(Rv::M(dst))
            }
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_)
            | Expression::CallResult => {
                Err(JitError::InvalidIr(format!("expression {h:?} is never emitted")))
            }
        }
    }

    /// Access on a value held in memory (array value, struct, matrix).
    fn value_access(&mut self, h: Handle<Expression>, ty: Type, dst: Option<Value>) -> Result<Rv, JitError> {
        let (base, off) = self.access_offset(h)?;
        let b = self.value(base)?.m()?;
        let addr = self.b.ins().iadd(b, off);
        self.load(addr, ty, dst)
    }

    /// The truth of a condition: non-zero (NaN is true, as in C).
    fn truth(&mut self, v: Rv, ty: Type) -> Result<Value, JitError> {
        Ok(match (repr(ty)?, v) {
            (Repr::Int, Rv::S(x)) => self.b.ins().icmp_imm_s(IntCC::NotEqual, x, 0),
            (Repr::Float, Rv::S(x)) => {
                let z = self.b.ins().f32const(0.0);
                self.b.ins().fcmp(FloatCC::NotEqual, x, z)
            }
            (Repr::Triple, Rv::T(t)) => {
                let z = self.b.ins().f32const(0.0);
                let c = t.map(|x| self.b.ins().fcmp(FloatCC::NotEqual, x, z));
                let a = self.b.ins().bor(c[0], c[1]);
                self.b.ins().bor(a, c[2])
            }
            _ => return Err(JitError::InvalidIr(format!("a condition of type {ty}"))),
        })
    }

    /// Implicit conversions a value may need where the IR stores or passes
    /// it (int->float, float->triple); identical shapes pass through.
    fn coerce(&mut self, v: Rv, from: Type, to: Type) -> Result<Rv, JitError> {
        if from == to
            || (from.array == to.array
                && repr(from)? == repr(to)?
                && (from.base == to.base || from.base.is_triple()))
        {
            return Ok(v);
        }
        match (repr(from)?, repr(to)?) {
            (Repr::Int, Repr::Float) | (Repr::Int | Repr::Float, Repr::Triple) => {
                self.convert(v, from, to, None)
            }
            _ => Err(JitError::InvalidIr(format!("a {from} value where a {to} is expected"))),
        }
    }

    fn convert(&mut self, v: Rv, from: Type, to: Type, dst: Option<Value>) -> Result<Rv, JitError> {
        let rf = repr(from)?;
        let rt = repr(to)?;
        let as_float = |this: &mut Self, x: Value| {
            if rf == Repr::Int { this.b.ins().fcvt_from_sint(types::F32, x) } else { x }
        };
        Ok(match (rf, rt) {
            _ if from == to => v,
            (Repr::Int, Repr::Float) => Rv::S(as_float(self, v.s()?)),
            // Truncation toward zero; NaN gives 0 and out-of-range values
            // saturate (Rust's `as`), never a trap.
            (Repr::Float, Repr::Int) if to.base == BaseType::Int => {
                Rv::S(self.b.ins().fcvt_to_sint_sat(types::I32, v.s()?))
            }
            (Repr::Int | Repr::Float, Repr::Triple) => {
                let x = as_float(self, v.s()?);
                Rv::T([x; 3])
            }
            (Repr::Triple, Repr::Triple) => v,
            (Repr::Int | Repr::Float, Repr::Mem) if to == Type::MATRIX => {
                let x = as_float(self, v.s()?);
                let z = self.b.ins().f32const(0.0);
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(64),
                };
                for k in 0..16 {
                    self.b.ins().store(mem(), if k % 5 == 0 { x } else { z }, dst, 4 * k);
                }
                Rv::M(dst)
            }
            (Repr::Mem, Repr::Mem) if from.base == to.base && from.array == to.array => {
                let size = self.size(to)?;
                let src = v.m()?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("convert without a destination".into()))?;
                self.copy(dst, src, size);
                Rv::M(dst)
            }
            _ => return Err(JitError::Unsupported(format!("conversion from {from} to {to}"))),
        })
    }

    fn compose(
        &mut self,
        components: &[Handle<Expression>],
        ty: Type,
        dst: Option<Value>,
    ) -> Result<Rv, JitError> {
        if ty.is_triple() {
            if components.len() != 3 {
                return Err(JitError::InvalidIr("a triple composed of other than 3 parts".into()));
            }
            let mut t = Vec::with_capacity(3);
            for c in components {
                let v = self.value(*c)?;
                let cty = self.ty(*c)?;
                t.push(self.coerce(v, cty, Type::FLOAT)?.s()?);
            }
            return Ok(Rv::T([t[0], t[1], t[2]]));
        }
        let dst = dst.ok_or_else(|| JitError::InvalidIr(format!("compose of {ty} without a destination")))?;
        let parts: Vec<(u32, Type)> = if let Some(n) = ty.array {
            let et = ty.element();
            let es = self.size(et)?;
            (0..n).map(|i| (i * es, et)).collect()
        } else if ty == Type::MATRIX {
            (0..16).map(|i| (4 * i, Type::FLOAT)).collect()
        } else if let BaseType::Struct(id) = ty.base {
            let n = self.module().structs.get(id.0 as usize).map_or(0, |d| d.fields.len()) as u32;
            (0..n).map(|i| abi::field_offset(self.module(), ty.base, i)).collect::<Result<_, _>>()?
        } else {
            return Err(JitError::InvalidIr(format!("compose of {ty}")));
        };
        if parts.len() != components.len() {
            return Err(JitError::InvalidIr(format!("compose of {ty} from {} parts", components.len())));
        }
        for ((off, pty), c) in parts.into_iter().zip(components) {
            let v = self.value(*c)?;
            let cty = self.ty(*c)?;
            let v = self.coerce(v, cty, pty)?;
            let a = self.b.ins().iadd_imm_s(dst, off as i64);
            self.store(a, pty, v)?;
        }
        Ok(Rv::M(dst))
    }

    fn unary(&mut self, op: UnaryOp, v: Rv, ty: Type, dst: Option<Value>) -> Result<Rv, JitError> {
        let r = repr(ty)?;
        Ok(match (op, r) {
            (UnaryOp::Negate, Repr::Int) => Rv::S(self.b.ins().ineg(v.s()?)),
            (UnaryOp::Negate, Repr::Float) => Rv::S(self.b.ins().fneg(v.s()?)),
            (UnaryOp::Negate, Repr::Triple) => Rv::T(v.t()?.map(|x| self.b.ins().fneg(x))),
            (UnaryOp::Negate, Repr::Mem) if ty == Type::MATRIX => {
                let src = v.m()?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("negate without a destination".into()))?;
                for k in 0..16 {
                    let x = self.b.ins().load(types::F32, mem(), src, 4 * k);
                    let n = self.b.ins().fneg(x);
                    self.b.ins().store(mem(), n, dst, 4 * k);
                }
                Rv::M(dst)
            }
            (UnaryOp::Not, _) => {
                let t = self.truth(v, ty)?;
                let one = self.b.ins().iconst(types::I8, 1);
                let n = self.b.ins().bxor(t, one);
                Rv::S(self.b.ins().uextend(types::I32, n))
            }
            (UnaryOp::BitNot, Repr::Int) => Rv::S(self.b.ins().bnot(v.s()?)),
            _ => return Err(JitError::InvalidIr(format!("{op:?} of {ty}"))),
        })
    }

    fn bool_to_int(&mut self, c: Value) -> Value {
        self.b.ins().uextend(types::I32, c)
    }

    fn int_binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        Ok(match op {
            BinaryOp::Add => self.b.ins().iadd(a, b),
            BinaryOp::Sub => self.b.ins().isub(a, b),
            BinaryOp::Mul => self.b.ins().imul(a, b),
            BinaryOp::Div | BinaryOp::Mod => {
                // x / 0 = 0 and x % 0 = 0 (OSL); INT_MIN / -1 wraps to
                // INT_MIN and INT_MIN % -1 is 0 instead of trapping.
                let zero = self.b.ins().iconst(types::I32, 0);
                let one = self.b.ins().iconst(types::I32, 1);
                let is0 = self.b.ins().icmp_imm_s(IntCC::Equal, b, 0);
                let ism1 = self.b.ins().icmp_imm_s(IntCC::Equal, b, -1);
                let special = self.b.ins().bor(is0, ism1);
                let safe_b = self.b.ins().select(special, one, b);
                let (q, m1) = if op == BinaryOp::Div {
                    (self.b.ins().sdiv(a, safe_b), self.b.ins().ineg(a))
                } else {
                    (self.b.ins().srem(a, safe_b), zero)
                };
                let r = self.b.ins().select(ism1, m1, q);
                self.b.ins().select(is0, zero, r)
            }
            BinaryOp::Eq | BinaryOp::Ne | BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => {
                let cc = match op {
                    BinaryOp::Eq => IntCC::Equal,
                    BinaryOp::Ne => IntCC::NotEqual,
                    BinaryOp::Lt => IntCC::SignedLessThan,
                    BinaryOp::Le => IntCC::SignedLessThanOrEqual,
                    BinaryOp::Gt => IntCC::SignedGreaterThan,
                    _ => IntCC::SignedGreaterThanOrEqual,
                };
                let c = self.b.ins().icmp(cc, a, b);
                self.bool_to_int(c)
            }
            BinaryOp::LogicalAnd | BinaryOp::LogicalOr => {
                let x = self.b.ins().icmp_imm_s(IntCC::NotEqual, a, 0);
                let y = self.b.ins().icmp_imm_s(IntCC::NotEqual, b, 0);
                let c =
                    if op == BinaryOp::LogicalAnd { self.b.ins().band(x, y) } else { self.b.ins().bor(x, y) };
                self.bool_to_int(c)
            }
            BinaryOp::BitAnd => self.b.ins().band(a, b),
            BinaryOp::BitOr => self.b.ins().bor(a, b),
            BinaryOp::BitXor => self.b.ins().bxor(a, b),
            // The shift amount is taken modulo 32 (Rust's wrapping_shl/shr);
            // `>>` is arithmetic, as C's on a signed int.
            BinaryOp::Shl => self.b.ins().ishl(a, b),
            BinaryOp::Shr => self.b.ins().sshr(a, b),
        })
    }

    fn float_binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        Ok(match op {
            BinaryOp::Add => self.b.ins().fadd(a, b),
            BinaryOp::Sub => self.b.ins().fsub(a, b),
            BinaryOp::Mul => self.b.ins().fmul(a, b),
            BinaryOp::Div => {
                // x / 0 = 0 (OSL's safe division), for +0 and -0.
                let z = self.b.ins().f32const(0.0);
                let is0 = self.b.ins().fcmp(FloatCC::Equal, b, z);
                let q = self.b.ins().fdiv(a, b);
                self.b.ins().select(is0, z, q)
            }
            BinaryOp::Mod => self
                .call_shim("nimbus_fmod", &[a, b])?
                .ok_or_else(|| JitError::Codegen("fmod returns nothing".into()))?,
            _ => return Err(JitError::InvalidIr(format!("{op:?} of floats"))),
        })
    }

    fn float_compare(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        let cc = match op {
            BinaryOp::Eq => FloatCC::Equal,
            // Unordered-or-not-equal: NaN != x is true, as in C.
            BinaryOp::Ne => FloatCC::NotEqual,
            BinaryOp::Lt => FloatCC::LessThan,
            BinaryOp::Le => FloatCC::LessThanOrEqual,
            BinaryOp::Gt => FloatCC::GreaterThan,
            BinaryOp::Ge => FloatCC::GreaterThanOrEqual,
            _ => return Err(JitError::InvalidIr(format!("{op:?} is not a comparison"))),
        };
        Ok(self.b.ins().fcmp(cc, a, b))
    }

    fn binary(
        &mut self,
        op: BinaryOp,
        a: Rv,
        lt: Type,
        b: Rv,
        rt: Type,
        dst: Option<Value>,
    ) -> Result<Rv, JitError> {
        use BinaryOp::*;
        let is_cmp = matches!(op, Eq | Ne | Lt | Le | Gt | Ge);
        let is_logic = matches!(op, LogicalAnd | LogicalOr);
        if is_logic {
            let x = self.truth(a, lt)?;
            let y = self.truth(b, rt)?;
            let c = if op == LogicalAnd { self.b.ins().band(x, y) } else { self.b.ins().bor(x, y) };
            return Ok(Rv::S(self.bool_to_int(c)));
        }
        let (ra, rb) = (repr(lt)?, repr(rt)?);
        if ra == Repr::Int && rb == Repr::Int {
            return Ok(Rv::S(self.int_binary(op, a.s()?, b.s()?)?));
        }
        // Mixed scalar/triple operands (should the checker leave them):
        // promote to the wider shape.
        let (a, b, shape) = match (ra, rb) {
            (Repr::Float | Repr::Int, Repr::Float | Repr::Int) => {
                (self.coerce(a, lt, Type::FLOAT)?, self.coerce(b, rt, Type::FLOAT)?, Repr::Float)
            }
            (Repr::Triple, Repr::Triple) => (a, b, Repr::Triple),
            (Repr::Triple, Repr::Int | Repr::Float) => (a, self.coerce(b, rt, Type::COLOR)?, Repr::Triple),
            (Repr::Int | Repr::Float, Repr::Triple) => (self.coerce(a, lt, Type::COLOR)?, b, Repr::Triple),
            (Repr::Mem, Repr::Mem) if lt == Type::MATRIX && rt == Type::MATRIX => {
                return self.matrix_binary(op, a.m()?, b.m()?, dst);
            }
            _ => return Err(JitError::InvalidIr(format!("{op:?} of {lt} and {rt}"))),
        };
        match shape {
            Repr::Float => {
                let (x, y) = (a.s()?, b.s()?);
                if is_cmp {
                    let c = self.float_compare(op, x, y)?;
                    Ok(Rv::S(self.bool_to_int(c)))
                } else {
                    Ok(Rv::S(self.float_binary(op, x, y)?))
                }
            }
            _ => {
                let (x, y) = (a.t()?, b.t()?);
                if is_cmp {
                    if !matches!(op, Eq | Ne) {
                        return Err(JitError::InvalidIr(format!("{op:?} of triples")));
                    }
                    let c = [0, 1, 2].map(|k| self.b.ins().fcmp(FloatCC::Equal, x[k], y[k]));
                    let all = self.b.ins().band(c[0], c[1]);
                    let all = self.b.ins().band(all, c[2]);
                    let r = if op == Eq { all } else { self.b.ins().bxor_imm_s(all, 1) };
                    return Ok(Rv::S(self.bool_to_int(r)));
                }
                let mut r = [x[0]; 3];
                for k in 0..3 {
                    r[k] = self.float_binary(op, x[k], y[k])?;
                }
                Ok(Rv::T(r))
            }
        }
    }

    fn matrix_binary(
        &mut self,
        op: BinaryOp,
        a: Value,
        b: Value,
        dst: Option<Value>,
    ) -> Result<Rv, JitError> {
        use BinaryOp::*;
        match op {
            Eq | Ne => {
                let mut all = None;
                for k in 0..16 {
                    let x = self.b.ins().load(types::F32, mem(), a, 4 * k);
                    let y = self.b.ins().load(types::F32, mem(), b, 4 * k);
                    let c = self.b.ins().fcmp(FloatCC::Equal, x, y);
                    all = Some(match all {
                        Some(p) => self.b.ins().band(p, c),
                        None => c,
                    });
                }
                let all = all.unwrap_or_else(|| self.b.ins().iconst(types::I8, 1));
                let r = if op == Eq { all } else { self.b.ins().bxor_imm_s(all, 1) };
                Ok(Rv::S(self.bool_to_int(r)))
            }
            Add | Sub => {
                let dst = dst.ok_or_else(|| JitError::InvalidIr("matrix op without a destination".into()))?;
                for k in 0..16 {
                    let x = self.b.ins().load(types::F32, mem(), a, 4 * k);
                    let y = self.b.ins().load(types::F32, mem(), b, 4 * k);
                    let r = if op == Add { self.b.ins().fadd(x, y) } else { self.b.ins().fsub(x, y) };
                    self.b.ins().store(mem(), r, dst, 4 * k);
                }
                Ok(Rv::M(dst))
            }
            Mul | Div => {
                let dst = dst.ok_or_else(|| JitError::InvalidIr("matrix op without a destination".into()))?;
                // The shim reads both operands before writing, but `dst`
                // is the expression's own slot, distinct from both anyway.
                let name = if op == Mul { "nimbus_matrix_mul" } else { "nimbus_matrix_div" };
                self.call_shim(name, &[dst, a, b])?;
                Ok(Rv::M(dst))
            }
            _ => Err(JitError::InvalidIr(format!("{op:?} of matrices"))),
        }
    }

    fn call_shim(&mut self, name: &'static str, args: &[Value]) -> Result<Option<Value>, JitError> {
        let fref = match self.shim_refs.get(name) {
            Some(r) => *r,
            None => {
                let id = self.sh.shim_id(name)?;
                let r = self.sh.jit.declare_func_in_func(id, self.b.func);
                self.shim_refs.insert(name, r);
                r
            }
        };
        self.sh.shim_calls.push(name);
        let inst = self.b.ins().call(fref, args);
        Ok(self.b.inst_results(inst).first().copied())
    }

    fn closure(&mut self, kind: ClosureKind, args: &[Handle<Expression>]) -> Result<Rv, JitError> {
        let mut vals = Vec::new();
        for a in args {
            vals.push((self.value(*a)?, self.ty(*a)?));
        }
        let coerced = |this: &mut Self, i: usize, to: Type| -> Result<Rv, JitError> {
            let (v, t) = *vals
                .get(i)
                .ok_or_else(|| JitError::InvalidIr(format!("{} needs more arguments", kind.name())))?;
            this.coerce(v, t, to)
        };
        // Each argument coerced to the type the primitive's signature
        // gives it (`builtins::CLOSURES`).
        let sig = nimbus_lang::builtins::CLOSURES
            .iter()
            .find(|c| c.1 == kind)
            .map(|c| c.2)
            .ok_or_else(|| JitError::InvalidIr(format!("unknown closure {}", kind.name())))?;
        let mut prim = Vec::with_capacity(sig.len());
        for (i, p) in sig.iter().enumerate() {
            match *p {
                "float" => prim.push(shape::PrimArg::F(coerced(self, i, Type::FLOAT)?.s()?)),
                "color" => prim.push(shape::PrimArg::T(coerced(self, i, Type::COLOR)?.t()?)),
                // `diffuse`'s normal and `medium_vdf`'s priority: unused.
                _ => prim.push(shape::PrimArg::F(self.b.ins().f32const(0.0))),
            }
        }
        let s = self.primitive_shape(kind, &prim)?;
        Ok(Rv::C(s))
    }

    // -- builtins ----------------------------------------------------------

    /// Whether `name(args) -> rty` has a direct lowering (an inline
    /// sequence or a scalar shim); otherwise it goes through
    /// [`Self::generic_builtin`].
    fn fast_builtin(
        &self,
        name: &str,
        args: &[Handle<Expression>],
        rty: Option<Type>,
    ) -> Result<bool, JitError> {
        if builtins::lookup(name, args.len()).is_none() {
            return Ok(false);
        }
        for a in args {
            let t = self.ty(*a)?;
            if t.array.is_some() || !matches!(repr(t)?, Repr::Int | Repr::Float | Repr::Triple) {
                return Ok(false);
            }
        }
        // Int results only for the int forms the direct path implements.
        Ok(match rty {
            Some(t) if repr(t)? == Repr::Int => {
                matches!(name, "min" | "max" | "clamp" | "sign" | "abs" | "fabs")
            }
            Some(t) => matches!(repr(t)?, Repr::Float | Repr::Triple),
            None => false,
        })
    }

    /// A pure builtin through `nimbus_generic` (see `builtins`): the
    /// arguments are stored to a buffer, the result read back.
    fn generic_builtin(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        rty: Type,
    ) -> Result<Rv, JitError> {
        if name == "isconnected" {
            // No shader network in Nimbus: never connected (as the
            // interpreter).
            return Ok(Rv::S(self.b.ins().iconst(types::I32, 0)));
        }
        let mut specs = Vec::with_capacity(args.len());
        let mut vals = Vec::with_capacity(args.len());
        for a in args {
            let ty = self.ty(*a)?;
            if ty.base == BaseType::String && ty.array.is_none() {
                let Expression::Literal(Literal::String(s)) = self.expr(*a)? else {
                    return Err(JitError::Unsupported(format!(
                        "builtin `{name}` with a string argument that is not a constant"
                    )));
                };
                specs.push(builtins::ArgSpec::Str(s.clone()));
                vals.push(None);
                continue;
            }
            let spec = builtins::ArgSpec::of(ty)
                .ok_or_else(|| JitError::Unsupported(format!("builtin `{name}` with a {ty} argument")))?;
            specs.push(spec);
            vals.push(Some(self.value(*a)?));
        }
        let call = builtins::GenericCall::new(name, specs, rty).map_err(JitError::Unsupported)?;
        let size = builtins::GenericCall::result_size(rty)
            .ok_or_else(|| JitError::Unsupported(format!("builtin `{name}` returning {rty}")))?;
        let call = Box::new(call);
        let desc = self.b.ins().iconst(PTR, &*call as *const builtins::GenericCall as i64);
        self.sh.generic_calls.push(call);
        let buf = self.b.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            (args.len() as u32).max(1) * ARG_STRIDE,
            3,
        ));
        self.store_args(&vals, buf);
        let out = self.b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size, 2));
        let args_addr = self.b.ins().stack_addr(PTR, buf, 0);
        let out_addr = self.b.ins().stack_addr(PTR, out, 0);
        self.call_shim("nimbus_generic", &[desc, args_addr, out_addr])?;
        Ok(match repr(rty)? {
            Repr::Int => Rv::S(self.b.ins().stack_load(PTR, types::I32, out, 0)),
            Repr::Float => Rv::S(self.b.ins().stack_load(PTR, types::F32, out, 0)),
            Repr::Triple => Rv::T([0, 4, 8].map(|o| self.b.ins().stack_load(PTR, types::F32, out, o))),
            _ => Rv::M(out_addr),
        })
    }

    /// Builtins with output arguments the JIT implements: `sincos` and
    /// `getmatrix`. `Some(())` when `name` was lowered here.
    fn output_builtin(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
    ) -> Result<Option<()>, JitError> {
        match (name, args) {
            ("sincos", [x, s, c]) if self.is_pointer(*s)? && self.is_pointer(*c)? => {
                let (xt, st, ct) = (self.ty(*x)?, self.ty(*s)?, self.ty(*c)?);
                let lanes = match (repr(xt)?, repr(st)?, repr(ct)?) {
                    (Repr::Float, Repr::Float, Repr::Float) => 1,
                    (Repr::Triple, Repr::Triple, Repr::Triple) => 3,
                    _ => return Err(JitError::Unsupported(format!("sincos({xt}, {st}, {ct})"))),
                };
                let xv = self.value(*x)?;
                let sp = self.pointer(*s)?;
                let cp = self.pointer(*c)?;
                for k in 0..lanes {
                    let xk = match xv {
                        Rv::S(v) => v,
                        Rv::T(t) => t[k],
                        Rv::M(_) | Rv::C(_) => return Err(JitError::InvalidIr("sincos of memory".into())),
                    };
                    let sk = self.b.ins().iadd_imm_s(sp, 4 * k as i64);
                    let ck = self.b.ins().iadd_imm_s(cp, 4 * k as i64);
                    self.call_shim("nimbus_sincos", &[xk, sk, ck])?;
                }
                Ok(Some(()))
            }
            ("getmatrix", [from, to, m]) if self.is_pointer(*m)? => {
                let space = |this: &Self, h: Handle<Expression>| -> Result<String, JitError> {
                    match this.expr(h)? {
                        Expression::Literal(Literal::String(s)) => Ok(s.clone()),
                        _ => Err(JitError::Unsupported(
                            "getmatrix with a space name that is not a constant".into(),
                        )),
                    }
                };
                let (a, b) = (space(self, *from)?, space(self, *to)?);
                let mp = self.pointer(*m)?;
                let known = match (
                    nimbus_lang::interp::transform_space_matrix(&a),
                    nimbus_lang::interp::transform_space_matrix(&b),
                ) {
                    (Some(a), Some(b)) => {
                        let mat = nimbus_lang::interp::mat_mul(&a, &nimbus_lang::interp::mat_inverse(&b));
                        for (i, x) in mat.iter().enumerate() {
                            let v = self.b.ins().f32const(*x);
                            self.b.ins().store(mem(), v, mp, 4 * i as i32);
                        }
                        1
                    }
                    _ => 0,
                };
                if let Some(r) = result {
                    let v = self.b.ins().iconst(types::I32, known);
                    self.set_slot(r, Rv::S(v))?;
                }
                Ok(Some(()))
            }
            _ => Ok(None),
        }
    }

    fn builtin(&mut self, name: &'static str, args: &[(Rv, Type)], rty: Type) -> Result<Rv, JitError> {
        let how = builtins::lookup(name, args.len()).ok_or_else(|| {
            JitError::Unsupported(format!("builtin `{name}` with {} arguments", args.len()))
        })?;
        let geometric = matches!(
            how,
            How::Inline(
                Inline::Dot
                    | Inline::Cross
                    | Inline::Length
                    | Inline::Distance
                    | Inline::Normalize
                    | Inline::Luminance
            )
        );
        if geometric {
            return self.geometric(how, args, rty);
        }
        // Integer forms of abs/min/max/clamp keep int semantics.
        if repr(rty)? == Repr::Int && args.iter().all(|(_, t)| repr(*t).ok() == Some(Repr::Int)) {
            let v: Vec<Value> = args.iter().map(|(v, _)| v.s()).collect::<Result<_, _>>()?;
            let how = match name {
                "min" => How::Inline(Inline::Min),
                "max" => How::Inline(Inline::Max),
                "clamp" => How::Inline(Inline::Clamp),
                "sign" => How::Inline(Inline::Sign),
                _ => how,
            };
            let r = match how {
                How::Inline(Inline::Abs) => {
                    let n = self.b.ins().ineg(v[0]);
                    self.b.ins().smax(v[0], n)
                }
                How::Inline(Inline::Min) => self.b.ins().smin(v[0], v[1]),
                How::Inline(Inline::Max) => self.b.ins().smax(v[0], v[1]),
                // min(x, hi) then max(.., lo), as OSL's stdosl.h.
                How::Inline(Inline::Clamp) => {
                    let hi = self.b.ins().smin(v[0], v[2]);
                    self.b.ins().smax(hi, v[1])
                }
                How::Inline(Inline::Sign) => {
                    let zero = self.b.ins().iconst(types::I32, 0);
                    let one = self.b.ins().iconst(types::I32, 1);
                    let m1 = self.b.ins().iconst(types::I32, -1);
                    let pos = self.b.ins().icmp_imm_s(IntCC::SignedGreaterThan, v[0], 0);
                    let neg = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, v[0], 0);
                    let s = self.b.ins().select(neg, m1, zero);
                    self.b.ins().select(pos, one, s)
                }
                _ => return Err(JitError::Unsupported(format!("builtin `{name}` on ints"))),
            };
            return Ok(Rv::S(r));
        }
        let lanes = if rty.is_triple() { 3 } else { 1 };
        if lanes == 1 && repr(rty)? != Repr::Float {
            return Err(JitError::Unsupported(format!("builtin `{name}` returning {rty}")));
        }
        let mut out = Vec::with_capacity(lanes);
        for k in 0..lanes {
            let mut xs = Vec::with_capacity(args.len());
            for (v, t) in args {
                xs.push(match (repr(*t)?, v) {
                    (Repr::Float, Rv::S(x)) => *x,
                    (Repr::Int, Rv::S(x)) => self.b.ins().fcvt_from_sint(types::F32, *x),
                    (Repr::Triple, Rv::T(t)) => t[k],
                    _ => return Err(JitError::Unsupported(format!("builtin `{name}` with a {t} argument"))),
                });
            }
            out.push(self.scalar_builtin(how, &xs)?);
        }
        Ok(if lanes == 3 { Rv::T([out[0], out[1], out[2]]) } else { Rv::S(out[0]) })
    }

    fn scalar_builtin(&mut self, how: How, x: &[Value]) -> Result<Value, JitError> {
        let f = |this: &mut Self, c: f32| this.b.ins().f32const(c);
        Ok(match how {
            How::Shim("nimbus_pow", _) if self.const_f32(x[1]).is_some_and(|y| y == 0.0 || y == 1.0) => {
                self.pow_small(x[0], self.const_f32(x[1]) == Some(1.0))
            }
            How::Shim(sym, _) => {
                self.call_shim(sym, x)?.ok_or_else(|| JitError::Codegen(format!("{sym} returns nothing")))?
            }
            How::Inline(i) => match i {
                Inline::Sqrt => {
                    // OSL safe_sqrt: x >= 0 ? sqrt(x) : 0 (so NaN -> 0).
                    let z = f(self, 0.0);
                    let ok = self.b.ins().fcmp(FloatCC::GreaterThanOrEqual, x[0], z);
                    let s = self.b.ins().sqrt(x[0]);
                    self.b.ins().select(ok, s, z)
                }
                Inline::InverseSqrt => {
                    let z = f(self, 0.0);
                    let one = f(self, 1.0);
                    let pos = self.b.ins().fcmp(FloatCC::GreaterThan, x[0], z);
                    let s = self.b.ins().sqrt(x[0]);
                    let r = self.b.ins().fdiv(one, s);
                    self.b.ins().select(pos, r, z)
                }
                Inline::Floor => self.b.ins().floor(x[0]),
                Inline::Ceil => self.b.ins().ceil(x[0]),
                Inline::Trunc => self.b.ins().trunc(x[0]),
                Inline::Abs => self.b.ins().fabs(x[0]),
                Inline::Radians => {
                    let c = f(self, std::f32::consts::PI / 180.0);
                    self.b.ins().fmul(x[0], c)
                }
                Inline::Degrees => {
                    let c = f(self, 180.0 / std::f32::consts::PI);
                    self.b.ins().fmul(x[0], c)
                }
                Inline::Min => self.rust_min(x[0], x[1]),
                Inline::Max => self.rust_max(x[0], x[1]),
                Inline::Clamp => self.rust_clamp(x[0], x[1], x[2]),
                Inline::Mix => {
                    // math::mix: x * (1 - a) + y * a.
                    let one = f(self, 1.0);
                    let oma = self.b.ins().fsub(one, x[2]);
                    let p = self.b.ins().fmul(x[0], oma);
                    let q = self.b.ins().fmul(x[1], x[2]);
                    self.b.ins().fadd(p, q)
                }
                Inline::Step => self.step(x[0], x[1]),
                Inline::Smoothstep => {
                    // math::smoothstep(e0, e1, x): x < e0 -> 0, x >= e1 ->
                    // 1, else (3 - 2t) t^2 with t = (x - e0) / (e1 - e0)
                    // (computed always, selected only in range).
                    let (e0, e1, v) = (x[0], x[1], x[2]);
                    let num = self.b.ins().fsub(v, e0);
                    let den = self.b.ins().fsub(e1, e0);
                    let t = self.b.ins().fdiv(num, den);
                    let (two, three) = (f(self, 2.0), f(self, 3.0));
                    let tt = self.b.ins().fmul(two, t);
                    let a = self.b.ins().fsub(three, tt);
                    let t2 = self.b.ins().fmul(t, t);
                    let poly = self.b.ins().fmul(a, t2);
                    let (zero, one) = (f(self, 0.0), f(self, 1.0));
                    let ge = self.b.ins().fcmp(FloatCC::GreaterThanOrEqual, v, e1);
                    let r = self.b.ins().select(ge, one, poly);
                    let lt = self.b.ins().fcmp(FloatCC::LessThan, v, e0);
                    self.b.ins().select(lt, zero, r)
                }
                Inline::Linearstep => {
                    // math::linearstep(e0, e1, x): e0 != e1 (true for NaN)
                    // -> div(clamp(x, e0, e1) - e0, e1 - e0) with div's
                    // zero for a zero divisor, else step(e0, x).
                    let (e0, e1, v) = (x[0], x[1], x[2]);
                    let xc = self.rust_clamp(v, e0, e1);
                    let num = self.b.ins().fsub(xc, e0);
                    let den = self.b.ins().fsub(e1, e0);
                    let zero = f(self, 0.0);
                    let q = self.b.ins().fdiv(num, den);
                    let den0 = self.b.ins().fcmp(FloatCC::Equal, den, zero);
                    let ramp = self.b.ins().select(den0, zero, q);
                    let st = self.step(e0, v);
                    let ne = self.b.ins().fcmp(FloatCC::NotEqual, e0, e1);
                    self.b.ins().select(ne, ramp, st)
                }
                _ => return Err(JitError::Codegen(format!("{i:?} is not component-wise"))),
            },
        })
    }

    /// Rust's `a.min(b)` as the interpreter computes it on x86-64 (LLVM's
    /// `minnum` lowering: `minss` with the NaN fix-up): `b` if `a` is NaN
    /// or `b < a`, else `a` (so a NaN `b` gives `a`, and of `+0`/`-0` the
    /// first operand wins). `tests/builtins_diff.rs` checks every pair of
    /// edge values against the interpreter.
    fn rust_min(&mut self, a: Value, b: Value) -> Value {
        if self.const_f32(b).is_some_and(|c| !c.is_nan()) {
            // `b` is not NaN: "a is NaN or b < a" is one unordered compare
            // (two instructions instead of four, for `clamp`'s constant
            // bounds).
            let c = self.b.ins().fcmp(FloatCC::UnorderedOrGreaterThan, a, b);
            return self.b.ins().select(c, b, a);
        }
        let lt = self.b.ins().fcmp(FloatCC::LessThan, b, a);
        let r = self.b.ins().select(lt, b, a);
        let nan = self.b.ins().fcmp(FloatCC::Unordered, a, a);
        self.b.ins().select(nan, b, r)
    }

    /// Rust's `a.max(b)`, as [`Self::rust_min`] with `b > a`.
    fn rust_max(&mut self, a: Value, b: Value) -> Value {
        if self.const_f32(b).is_some_and(|c| !c.is_nan()) {
            let c = self.b.ins().fcmp(FloatCC::UnorderedOrLessThan, a, b);
            return self.b.ins().select(c, b, a);
        }
        let gt = self.b.ins().fcmp(FloatCC::GreaterThan, b, a);
        let r = self.b.ins().select(gt, b, a);
        let nan = self.b.ins().fcmp(FloatCC::Unordered, a, a);
        self.b.ins().select(nan, b, r)
    }

    /// The constant `v` is, if it is an `f32const` of this function.
    fn const_f32(&self, v: Value) -> Option<f32> {
        let dfg = &self.b.func.dfg;
        match dfg.value_def(v) {
            clif::ValueDef::Result(inst, 0) => match dfg.insts[inst] {
                clif::InstructionData::UnaryIeee32 { opcode: clif::Opcode::F32const, imm } => {
                    Some(f32::from_bits(imm.bits()))
                }
                _ => None,
            },
            _ => None,
        }
    }

    /// `math::clamp(x, lo, hi) = x.min(hi).max(lo)`.
    /// `math::pow(x, y)` for a constant `y` of 0 or 1 (`one`), inline:
    /// `pow(x, 0) = 1`; `pow(x, 1)` is `0` for `x == 0` (either sign),
    /// else `x.powf(1) = x` (exact, NaN included) clamped to the finite
    /// range as `math::pow` clamps every result. Bit-identical to the
    /// shim; a gamma or bias of 1 (a default) costs no call.
    fn pow_small(&mut self, x: Value, one: bool) -> Value {
        if !one {
            return self.b.ins().f32const(1.0);
        }
        let (lo, hi) = (self.b.ins().f32const(-f32::MAX), self.b.ins().f32const(f32::MAX));
        let below = self.b.ins().fcmp(FloatCC::LessThan, x, lo);
        let r = self.b.ins().select(below, lo, x);
        let above = self.b.ins().fcmp(FloatCC::GreaterThan, r, hi);
        let r = self.b.ins().select(above, hi, r);
        let zero = self.b.ins().f32const(0.0);
        let is_zero = self.b.ins().fcmp(FloatCC::Equal, x, zero);
        self.b.ins().select(is_zero, zero, r)
    }

    fn rust_clamp(&mut self, x: Value, lo: Value, hi: Value) -> Value {
        let m = self.rust_min(x, hi);
        self.rust_max(m, lo)
    }

    /// `math::step(edge, x)`: 0 if `x < edge`, else 1 (so NaN gives 1).
    fn step(&mut self, edge: Value, x: Value) -> Value {
        let lt = self.b.ins().fcmp(FloatCC::LessThan, x, edge);
        let zero = self.b.ins().f32const(0.0);
        let one = self.b.ins().f32const(1.0);
        self.b.ins().select(lt, zero, one)
    }

    fn dot3(&mut self, a: [Value; 3], b: [Value; 3]) -> Value {
        let x = self.b.ins().fmul(a[0], b[0]);
        let y = self.b.ins().fmul(a[1], b[1]);
        let z = self.b.ins().fmul(a[2], b[2]);
        let s = self.b.ins().fadd(x, y);
        self.b.ins().fadd(s, z)
    }

    fn geometric(&mut self, how: How, args: &[(Rv, Type)], rty: Type) -> Result<Rv, JitError> {
        let mut t = Vec::new();
        for (v, ty) in args {
            t.push(self.coerce(*v, *ty, Type::VECTOR)?.t()?);
        }
        let r = match how {
            How::Inline(Inline::Dot) => Rv::S(self.dot3(t[0], t[1])),
            How::Inline(Inline::Length) => {
                let d = self.dot3(t[0], t[0]);
                Rv::S(self.b.ins().sqrt(d))
            }
            How::Inline(Inline::Distance) => {
                let d = [0, 1, 2].map(|k| self.b.ins().fsub(t[0][k], t[1][k]));
                let s = self.dot3(d, d);
                Rv::S(self.b.ins().sqrt(s))
            }
            How::Inline(Inline::Normalize) => {
                // A zero vector normalizes to zero (OSL).
                let d = self.dot3(t[0], t[0]);
                let len = self.b.ins().sqrt(d);
                let z = self.b.ins().f32const(0.0);
                let is0 = self.b.ins().fcmp(FloatCC::Equal, len, z);
                Rv::T([0, 1, 2].map(|k| {
                    let q = self.b.ins().fdiv(t[0][k], len);
                    self.b.ins().select(is0, z, q)
                }))
            }
            How::Inline(Inline::Cross) => {
                let (a, b) = (t[0], t[1]);
                let m = |this: &mut Self, i: usize, j: usize| {
                    let p = this.b.ins().fmul(a[i], b[j]);
                    let q = this.b.ins().fmul(a[j], b[i]);
                    this.b.ins().fsub(p, q)
                };
                Rv::T([m(self, 1, 2), m(self, 2, 0), m(self, 0, 1)])
            }
            How::Inline(Inline::Luminance) => {
                // The library's weights (OSL's, from the Rec.709
                // chromaticities), as compile-time constants.
                let w = nimbus_lang::library::color::luminance_weights().map(|c| self.b.ins().f32const(c));
                Rv::S(self.dot3(t[0], w))
            }
            _ => return Err(JitError::Codegen("not a geometric builtin".into())),
        };
        let want = if rty.is_triple() { Repr::Triple } else { repr(rty)? };
        let got = if matches!(r, Rv::T(_)) { Repr::Triple } else { Repr::Float };
        if want != got {
            return Err(JitError::InvalidIr(format!("builtin result recorded as {rty}")));
        }
        Ok(r)
    }
}

/// Whether any user function `f` calls (directly or not) has a `Ci`
/// expression (reads or writes `Ci` through the pointer it is passed).
fn reachable_name_ci(module: &ir::Module, f: &ir::Function) -> bool {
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
    let mut todo = Vec::new();
    calls(&f.body, &mut todo);
    for a in &f.arguments {
        if let Some(d) = &a.default {
            calls(d, &mut todo);
        }
    }
    let mut seen = vec![false; module.functions.len()];
    while let Some(h) = todo.pop() {
        if h.index() >= module.functions.len() {
            // Invalid IR: be conservative (the call fails to lower anyway).
            return true;
        }
        if std::mem::replace(&mut seen[h.index()], true) {
            continue;
        }
        let g = &module.functions[h];
        if g.expressions.iter().any(|(_, e)| matches!(e, Expression::Global(ir::Global::Ci))) {
            return true;
        }
        calls(&g.body, &mut todo);
    }
    false
}

fn message_kind(name: &str) -> Option<nimbus_lang::interp::MessageKind> {
    use nimbus_lang::interp::MessageKind;
    Some(match name {
        "printf" => MessageKind::Printf,
        "warning" => MessageKind::Warning,
        "error" => MessageKind::Error,
        _ => return None,
    })
}

/// The name of a resolved builtin, checked against the table (an index
/// out of range must be an error, not a panic).
fn builtin_name(r: nimbus_lang::builtins::BuiltinRef) -> Result<&'static str, JitError> {
    TABLE
        .get(r.builtin as usize)
        .map(|b| b.name)
        .ok_or_else(|| JitError::InvalidIr(format!("builtin #{} is not in the builtin table", r.builtin)))
}
