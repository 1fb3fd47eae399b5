//! The statement and expression machine (see the parent module's docs for
//! the execution model).

use super::builtins::{call_pure_builtin, transform_space_matrix};
use super::format::format_osl;
use super::ops;
use super::value::Value;
use super::{
    ExecStats, InterpError, InterpOptions, MAX_CALL_DEPTH, MAX_FRAME_SCALARS, MAX_MESSAGES, Message,
    MessageKind, ShaderInputs, ShaderResult,
};
use crate::closure::ClosureValue;
use nimbus_lang_front::builtins::{BuiltinRef, TABLE};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{Block, ClosureKind, Expression, Function, Global, Handle, Module, Statement};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::{BaseType, Type};
use nimbus_lang_front::validate::is_pointer_expr;

/// How a block finished.
enum Flow {
    Normal,
    Break,
    Continue,
    Return(Option<Value>),
    /// The loop budget ran out: unwind everything.
    Stop,
}

/// The storage a place starts from.
#[derive(Copy, Clone, Debug)]
enum Root {
    Arg(usize),
    Local(usize),
    Global(Global),
}

/// Resolved pointer: root storage and a path of element indices (array
/// element, struct field, triple component, or matrix element `row*4+col`).
#[derive(Clone, Debug)]
struct Place {
    root: Root,
    path: Vec<usize>,
}

struct Frame<'m> {
    func: &'m Function,
    args: Vec<Value>,
    locals: Vec<Value>,
    /// Value of each expression once evaluated; literals are filled in when
    /// the frame is made.
    cache: Vec<Option<Value>>,
}

impl<'m> Frame<'m> {
    fn new(module: &Module, func: &'m Function, args: Vec<Value>) -> Result<Frame<'m>, InterpError> {
        if func.expr_types.len() != func.expressions.len() {
            return Err(InterpError::new(
                format!("function `{}`: expr_types has the wrong length", func.name),
                func.span,
            ));
        }
        check_frame_size(module, func)?;
        let locals = func.locals.iter().map(|(_, l)| Value::zero(module, l.ty)).collect();
        let cache = func
            .expressions
            .iter()
            .map(|(_, e)| match e {
                Expression::Literal(lit) => Some(Value::from_literal(lit)),
                _ => None,
            })
            .collect();
        Ok(Frame { func, args, locals, cache })
    }

    /// The IR type of `h` (VOID for a handle out of range; lengths were
    /// checked when the frame was made).
    fn ty(&self, h: Handle<Expression>) -> Type {
        self.func.expr_types.get(h.index()).copied().unwrap_or(Type::VOID)
    }

    fn span(&self, h: Handle<Expression>) -> Span {
        self.func.expressions.get_span(h)
    }

    fn err(&self, h: Handle<Expression>, msg: impl std::fmt::Display) -> InterpError {
        InterpError::new(
            format!("in function `{}`, expression %{}: {msg}", self.func.name, h.index()),
            self.span(h),
        )
    }

    fn expr(&self, h: Handle<Expression>) -> Result<&'m Expression, InterpError> {
        if h.index() >= self.func.expressions.len() {
            return Err(InterpError::new(
                format!("in function `{}`: expression handle %{} out of range", self.func.name, h.index()),
                self.func.span,
            ));
        }
        Ok(&self.func.expressions[h])
    }

    /// The value of an evaluated expression.
    fn get(&self, h: Handle<Expression>) -> Result<&Value, InterpError> {
        match self.cache.get(h.index()) {
            Some(Some(v)) => Ok(v),
            Some(None) => Err(self.err(h, "used before it was evaluated (missing Emit?)")),
            None => Err(InterpError::new(
                format!("in function `{}`: expression handle %{} out of range", self.func.name, h.index()),
                self.func.span,
            )),
        }
    }

    fn get_int(&self, h: Handle<Expression>) -> Result<i32, InterpError> {
        let v = self.get(h)?;
        v.as_int().ok_or_else(|| self.err(h, format!("expected an int, found a {}", v.kind_name())))
    }

    fn get_float(&self, h: Handle<Expression>) -> Result<f32, InterpError> {
        let v = self.get(h)?;
        v.as_float().ok_or_else(|| self.err(h, format!("expected a float, found a {}", v.kind_name())))
    }

    fn get_triple(&self, h: Handle<Expression>) -> Result<[f32; 3], InterpError> {
        let v = self.get(h)?;
        v.as_triple().ok_or_else(|| self.err(h, format!("expected a triple, found a {}", v.kind_name())))
    }

    fn get_bool(&self, h: Handle<Expression>) -> Result<bool, InterpError> {
        let v = self.get(h)?;
        v.truthy().ok_or_else(|| self.err(h, format!("expected an int condition, found a {}", v.kind_name())))
    }
}

/// Sizes come from the IR: bound a frame's storage before allocating it.
fn check_frame_size(module: &Module, func: &Function) -> Result<(), InterpError> {
    let mut total: u64 = 0;
    for (_, l) in func.locals.iter() {
        total = total.saturating_add(Value::storage_size(module, l.ty));
    }
    for a in &func.arguments {
        total = total.saturating_add(Value::storage_size(module, a.ty));
    }
    if total > MAX_FRAME_SCALARS {
        return Err(InterpError::new(
            format!(
                "function `{}` needs {total} scalars of storage, more than the interpreter's limit of {MAX_FRAME_SCALARS}",
                func.name
            ),
            func.span,
        ));
    }
    Ok(())
}

/// Element `idx` of a value (array element, field, component).
fn element(v: &Value, idx: usize) -> Option<Value> {
    match v {
        Value::Aggregate(items) => items.get(idx).cloned(),
        Value::Triple(t) => t.get(idx).map(|x| Value::Float(*x)),
        Value::Matrix(m) => m.get(idx).map(|x| Value::Float(*x)),
        _ => None,
    }
}

/// Number of elements a dynamic index can address.
fn indexable_len(v: &Value) -> Option<usize> {
    match v {
        Value::Aggregate(items) => Some(items.len()),
        Value::Triple(_) => Some(3),
        _ => None,
    }
}

struct Machine<'a> {
    module: &'a Module,
    globals: &'a ShaderGlobals,
    opts: &'a InterpOptions<'a>,
    shader_name: String,
    ci: ClosureValue,
    stats: ExecStats,
    budget_left: u64,
    depth: usize,
}

pub(super) fn run(
    module: &Module,
    f: &Function,
    inputs: &ShaderInputs,
    globals: &ShaderGlobals,
    opts: &InterpOptions,
) -> Result<ShaderResult, InterpError> {
    let mut m = Machine {
        module,
        globals,
        opts,
        shader_name: f.name.clone(),
        ci: ClosureValue::NULL,
        stats: ExecStats::default(),
        budget_left: opts.loop_budget,
        depth: 0,
    };
    check_frame_size(module, f)?;
    let args = f.arguments.iter().map(|a| Value::zero(module, a.ty)).collect();
    let mut frame = Frame::new(module, f, args)?;
    let mut stopped = false;
    for (i, arg) in f.arguments.iter().enumerate() {
        match inputs.params.get(i).and_then(Option::as_ref) {
            Some(v) => {
                // Unsized array parameters too must have the length of the
                // (possibly re-specialized) type: the checked code depends on
                // it (e.g. `arraylength` folds).
                if !v.fits(module, arg.ty, false) {
                    return Err(InterpError::new(
                        format!(
                            "shader `{}`: the value given for parameter `{}` ({}) does not fit its type {}",
                            f.name,
                            arg.name,
                            match v {
                                Value::Aggregate(items) => format!("{} elements", items.len()),
                                other => other.kind_name().to_string(),
                            },
                            arg.ty
                        ),
                        arg.span,
                    ));
                }
                frame.args[i] = v.clone();
            }
            None => {
                if let Some(default) = &arg.default {
                    // A `return` in a default block only ends that block.
                    if let Flow::Stop = m.exec_block(&mut frame, default)? {
                        stopped = true;
                        break;
                    }
                }
            }
        }
    }
    if !stopped {
        // `return` in the shader body ends the shader, like `exit()`.
        m.exec_block(&mut frame, &f.body)?;
    }
    let mut outputs = Vec::new();
    for (i, arg) in f.arguments.iter().enumerate() {
        if arg.is_output {
            outputs.push((arg.name.clone(), frame.args[i].clone()));
        }
    }
    let mut stats = m.stats;
    stats.nan_results = outputs.iter().map(|(_, v)| v.non_finite_count()).sum::<u64>()
        + Value::Closure(m.ci).non_finite_count();
    Ok(ShaderResult { outputs, ci: m.ci, stats })
}

impl<'a> Machine<'a> {
    fn message(&mut self, kind: MessageKind, text: String, span: Span) {
        if self.stats.messages.len() < MAX_MESSAGES {
            self.stats.messages.push(Message { kind, shader: self.shader_name.clone(), text, span });
        } else {
            self.stats.messages_dropped += 1;
        }
    }

    fn exec_block(&mut self, frame: &mut Frame, block: &Block) -> Result<Flow, InterpError> {
        for (stmt, span) in block.iter() {
            match self.exec_stmt(frame, stmt, span)? {
                Flow::Normal => {}
                other => return Ok(other),
            }
        }
        Ok(Flow::Normal)
    }

    fn exec_stmt(&mut self, frame: &mut Frame, stmt: &Statement, span: Span) -> Result<Flow, InterpError> {
        match stmt {
            Statement::Emit(range) => {
                for h in range.iter() {
                    let e = frame.expr(h)?;
                    if e.needs_no_emit() || is_pointer_expr(frame.func, h) {
                        continue;
                    }
                    let v = self.eval(frame, h, e)?;
                    frame.cache[h.index()] = Some(v);
                }
                Ok(Flow::Normal)
            }
            Statement::Block(b) => self.exec_block(frame, b),
            Statement::If { condition, accept, reject } => {
                if frame.get_bool(*condition)? {
                    self.exec_block(frame, accept)
                } else {
                    self.exec_block(frame, reject)
                }
            }
            Statement::Loop { body, continuing, break_if } => loop {
                if self.budget_left == 0 {
                    self.stats.budget_stopped = true;
                    self.message(
                        MessageKind::Error,
                        format!(
                            "loop iteration budget of {} exhausted; shader stopped",
                            self.opts.loop_budget
                        ),
                        span,
                    );
                    return Ok(Flow::Stop);
                }
                self.budget_left -= 1;
                self.stats.loop_iterations += 1;
                match self.exec_block(frame, body)? {
                    Flow::Break => return Ok(Flow::Normal),
                    Flow::Normal | Flow::Continue => {}
                    other => return Ok(other),
                }
                match self.exec_block(frame, continuing)? {
                    Flow::Break => return Ok(Flow::Normal),
                    Flow::Normal | Flow::Continue => {}
                    other => return Ok(other),
                }
                if let Some(c) = break_if
                    && frame.get_bool(*c)?
                {
                    return Ok(Flow::Normal);
                }
            },
            Statement::Break => Ok(Flow::Break),
            Statement::Continue => Ok(Flow::Continue),
            Statement::Return { value } => {
                let v = match value {
                    Some(h) => Some(frame.get(*h)?.clone()),
                    None => None,
                };
                Ok(Flow::Return(v))
            }
            Statement::Store { pointer, value } => {
                let place = self.resolve(frame, *pointer)?;
                let v = frame.get(*value)?.clone();
                self.write(frame, &place, v, *pointer)?;
                Ok(Flow::Normal)
            }
            Statement::Call { function, arguments, result } => {
                self.call(frame, *function, arguments, *result, span)
            }
            Statement::CallBuiltin { func, arguments, result } => {
                self.call_builtin(frame, *func, arguments, *result, span)?;
                Ok(Flow::Normal)
            }
        }
    }

    // --- places ---------------------------------------------------------

    fn resolve(&mut self, frame: &Frame, h: Handle<Expression>) -> Result<Place, InterpError> {
        match frame.expr(h)? {
            Expression::Local(l) => {
                if l.index() >= frame.locals.len() {
                    return Err(frame.err(h, "local variable handle out of range"));
                }
                Ok(Place { root: Root::Local(l.index()), path: Vec::new() })
            }
            Expression::Argument(i) => {
                if *i as usize >= frame.args.len() {
                    return Err(frame.err(h, "argument index out of range"));
                }
                Ok(Place { root: Root::Arg(*i as usize), path: Vec::new() })
            }
            Expression::Global(g) => Ok(Place { root: Root::Global(*g), path: Vec::new() }),
            Expression::Access { base, index } => {
                let base = self.check_base(frame, h, *base)?;
                let mut place = self.resolve(frame, base)?;
                let current = self.read(frame, &place, h)?;
                let len = indexable_len(&current)
                    .ok_or_else(|| frame.err(h, format!("cannot index a {} value", current.kind_name())))?;
                let i = frame.get_int(*index)?;
                place.path.push(self.clamp(i, len));
                Ok(place)
            }
            Expression::AccessIndex { base, index } => {
                let base = self.check_base(frame, h, *base)?;
                let mut place = self.resolve(frame, base)?;
                let current = self.read(frame, &place, h)?;
                if element(&current, *index as usize).is_none() {
                    return Err(frame.err(
                        h,
                        format!("constant index {index} out of range of a {}", current.kind_name()),
                    ));
                }
                place.path.push(*index as usize);
                Ok(place)
            }
            Expression::AccessMatrix { base, row, col } => {
                let base = self.check_base(frame, h, *base)?;
                let mut place = self.resolve(frame, base)?;
                let current = self.read(frame, &place, h)?;
                if !matches!(current, Value::Matrix(_)) {
                    return Err(frame.err(h, format!("matrix access on a {} value", current.kind_name())));
                }
                let (r, c) = (frame.get_int(*row)?, frame.get_int(*col)?);
                let (r, c) = (self.clamp(r, 4), self.clamp(c, 4));
                place.path.push(r * 4 + c);
                Ok(place)
            }
            _ => Err(frame.err(h, "not a pointer expression")),
        }
    }

    /// Operands come before their users; anything else is malformed IR and
    /// could recurse forever.
    fn check_base(
        &self,
        frame: &Frame,
        h: Handle<Expression>,
        base: Handle<Expression>,
    ) -> Result<Handle<Expression>, InterpError> {
        if base >= h {
            return Err(frame.err(h, "operand is not earlier than its user"));
        }
        Ok(base)
    }

    /// Clamps a dynamic index into `[0, len)`, counting clamps.
    fn clamp(&mut self, i: i32, len: usize) -> usize {
        if len == 0 {
            self.stats.index_clamps += 1;
            return 0;
        }
        if i < 0 {
            self.stats.index_clamps += 1;
            0
        } else if i as usize >= len {
            self.stats.index_clamps += 1;
            len - 1
        } else {
            i as usize
        }
    }

    fn global_value(&self, g: Global) -> Value {
        let gl = self.globals;
        match g {
            Global::P => Value::Triple(gl.P),
            Global::I => Value::Triple(gl.I),
            Global::N => Value::Triple(gl.N),
            Global::Ng => Value::Triple(gl.Ng),
            Global::U => Value::Float(gl.u),
            Global::V => Value::Float(gl.v),
            Global::DPdu => Value::Triple(gl.dPdu),
            Global::DPdv => Value::Triple(gl.dPdv),
            Global::Time => Value::Float(gl.time),
            Global::Dtime => Value::Float(gl.dtime),
            Global::DPdtime => Value::Triple(gl.dPdtime),
            Global::Ps => Value::Triple(gl.Ps),
            Global::DPdx => Value::Triple(gl.dPdx),
            Global::DPdy => Value::Triple(gl.dPdy),
            Global::DPdz => Value::Triple(gl.dPdz),
            Global::RayType => Value::Int(gl.raytype),
            Global::Ci => Value::Closure(self.ci),
        }
    }

    fn read(&self, frame: &Frame, place: &Place, h: Handle<Expression>) -> Result<Value, InterpError> {
        let root_owned;
        let mut v: &Value = match place.root {
            Root::Arg(i) => &frame.args[i],
            Root::Local(i) => &frame.locals[i],
            Root::Global(g) => {
                root_owned = self.global_value(g);
                &root_owned
            }
        };
        let mut owned;
        for &idx in &place.path {
            match v {
                Value::Aggregate(items) if idx < items.len() => v = &items[idx],
                other => {
                    owned = element(other, idx).ok_or_else(|| {
                        frame.err(h, format!("index {idx} out of range of a {}", other.kind_name()))
                    })?;
                    v = &owned;
                }
            }
        }
        Ok(v.clone())
    }

    fn write(
        &mut self,
        frame: &mut Frame,
        place: &Place,
        value: Value,
        h: Handle<Expression>,
    ) -> Result<(), InterpError> {
        let target: &mut Value = match place.root {
            Root::Arg(i) => &mut frame.args[i],
            Root::Local(i) => &mut frame.locals[i],
            Root::Global(Global::Ci) => {
                return match (&value, place.path.is_empty()) {
                    (Value::Closure(c), true) => {
                        self.ci = *c;
                        Ok(())
                    }
                    _ => Err(frame.err(h, format!("cannot store a {} into Ci", value.kind_name()))),
                };
            }
            Root::Global(g) => return Err(frame.err(h, format!("global `{}` is read-only", g.name()))),
        };
        let err = |msg: String| {
            InterpError::new(
                format!("in function `{}`, expression %{}: {msg}", frame.func.name, h.index()),
                frame.func.expressions.get_span(h),
            )
        };
        let mut t = target;
        let (last, prefix) = match place.path.split_last() {
            Some((last, prefix)) => (Some(*last), prefix),
            None => (None, &place.path[..]),
        };
        for &idx in prefix {
            let kind = t.kind_name();
            t = match t {
                Value::Aggregate(items) if idx < items.len() => &mut items[idx],
                _ => return Err(err(format!("index {idx} out of range of a {kind}"))),
            };
        }
        match last {
            None => {
                if std::mem::discriminant(t) != std::mem::discriminant(&value) {
                    return Err(err(format!(
                        "cannot store a {} into {} storage",
                        value.kind_name(),
                        t.kind_name()
                    )));
                }
                *t = value;
            }
            Some(idx) => match (t, value) {
                (Value::Aggregate(items), v) if idx < items.len() => {
                    if std::mem::discriminant(&items[idx]) != std::mem::discriminant(&v) {
                        return Err(err(format!(
                            "cannot store a {} into a {} element",
                            v.kind_name(),
                            items[idx].kind_name()
                        )));
                    }
                    items[idx] = v;
                }
                (Value::Triple(tr), Value::Float(f)) if idx < 3 => tr[idx] = f,
                (Value::Matrix(m), Value::Float(f)) if idx < 16 => m[idx] = f,
                (t, v) => {
                    return Err(err(format!(
                        "cannot store a {} into element {idx} of a {}",
                        v.kind_name(),
                        t.kind_name()
                    )));
                }
            },
        }
        Ok(())
    }

    // --- expressions ----------------------------------------------------

    fn eval(&mut self, frame: &Frame, h: Handle<Expression>, e: &Expression) -> Result<Value, InterpError> {
        let ty = frame.func.expr_type(h);
        Ok(match e {
            Expression::Load { pointer } => {
                let place = self.resolve(frame, *pointer)?;
                self.read(frame, &place, h)?
            }
            Expression::Access { base, index } => {
                let b = frame.get(*base)?;
                let len = indexable_len(b)
                    .ok_or_else(|| frame.err(h, format!("cannot index a {}", b.kind_name())))?;
                let i = frame.get_int(*index)?;
                let i = self.clamp(i, len);
                element(frame.get(*base)?, i).ok_or_else(|| frame.err(h, "index into an empty array"))?
            }
            Expression::AccessIndex { base, index } => {
                let b = frame.get(*base)?;
                element(b, *index as usize).ok_or_else(|| {
                    frame.err(h, format!("constant index {index} out of range of a {}", b.kind_name()))
                })?
            }
            Expression::AccessMatrix { base, row, col } => {
                let (r, c) = (frame.get_int(*row)?, frame.get_int(*col)?);
                let (r, c) = (self.clamp(r, 4), self.clamp(c, 4));
                let b = frame.get(*base)?;
                match b {
                    Value::Matrix(m) => Value::Float(m[r * 4 + c]),
                    _ => return Err(frame.err(h, format!("matrix access on a {}", b.kind_name()))),
                }
            }
            Expression::Unary { op, operand } => {
                ops::unary(*op, frame.get(*operand)?).map_err(|m| frame.err(h, m))?
            }
            Expression::Binary { op, left, right } => {
                ops::binary(*op, frame.get(*left)?, frame.get(*right)?).map_err(|m| frame.err(h, m))?
            }
            Expression::Select { condition, accept, reject } => {
                if frame.get_bool(*condition)? {
                    frame.get(*accept)?.clone()
                } else {
                    frame.get(*reject)?.clone()
                }
            }
            Expression::Convert { operand, to } => {
                ops::convert(frame.get(*operand)?, *to).map_err(|m| frame.err(h, m))?
            }
            Expression::Compose { components } => self.compose(frame, h, ty, components)?,
            Expression::Builtin { func, args } => {
                let name = builtin_name(frame, h, *func)?;
                let values = args.iter().map(|a| frame.get(*a).cloned()).collect::<Result<Vec<_>, _>>()?;
                self.builtin_value(frame, h, name, &values, ty)?
            }
            Expression::Closure { kind, args } => {
                let c = match kind {
                    ClosureKind::Emission => ClosureValue::emission(),
                    ClosureKind::Absorption => ClosureValue::absorption(),
                    ClosureKind::Isotropic => ClosureValue::henyey_greenstein(0.0),
                    ClosureKind::Diffuse => ClosureValue::diffuse(),
                    ClosureKind::Rayleigh => ClosureValue::rayleigh(),
                    ClosureKind::Transparent => ClosureValue::NULL,
                    ClosureKind::Draine | ClosureKind::FournierForand => {
                        if args.len() != 2 {
                            return Err(frame.err(h, format!("{} needs two arguments", kind.name())));
                        }
                        let (a, b) = (frame.get_float(args[0])?, frame.get_float(args[1])?);
                        if *kind == ClosureKind::Draine {
                            ClosureValue::draine(a, b)
                        } else {
                            ClosureValue::fournier_forand(a, b)
                        }
                    }
                    ClosureKind::MediumVdf => {
                        if args.len() != 6 {
                            return Err(frame.err(h, "medium_vdf needs six arguments"));
                        }
                        ClosureValue::medium_vdf(
                            frame.get_triple(args[0])?,
                            frame.get_float(args[1])?,
                            frame.get_triple(args[2])?,
                            frame.get_float(args[3])?,
                        )
                    }
                    ClosureKind::HenyeyGreenstein => {
                        let g = args.first().ok_or_else(|| frame.err(h, "henyey_greenstein needs g"))?;
                        ClosureValue::henyey_greenstein(frame.get_float(*g)?)
                    }
                    ClosureKind::AnisotropicVdf => {
                        if args.len() != 3 {
                            return Err(frame.err(h, "anisotropic_vdf needs (albedo, extinction, g)"));
                        }
                        ClosureValue::anisotropic_vdf(
                            frame.get_triple(args[0])?,
                            frame.get_triple(args[1])?,
                            frame.get_float(args[2])?,
                        )
                    }
                };
                Value::Closure(c)
            }
            Expression::ClosureMul { closure, weight } => {
                let c = match frame.get(*closure)? {
                    Value::Closure(c) => *c,
                    other => return Err(frame.err(h, format!("closure multiply of a {}", other.kind_name()))),
                };
                // A float weight is promoted to a grey color, as OSL does.
                Value::Closure(c.scaled(frame.get_triple(*weight)?))
            }
            Expression::ClosureAdd { left, right } => match (frame.get(*left)?, frame.get(*right)?) {
                (Value::Closure(a), Value::Closure(b)) => Value::Closure(a.added(b)),
                (a, b) => {
                    return Err(
                        frame.err(h, format!("closure add of a {} and a {}", a.kind_name(), b.kind_name()))
                    );
                }
            },
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_)
            | Expression::CallResult => frame.get(h)?.clone(),
        })
    }

    fn compose(
        &mut self,
        frame: &Frame,
        h: Handle<Expression>,
        ty: Type,
        components: &[Handle<Expression>],
    ) -> Result<Value, InterpError> {
        if ty.is_array() || matches!(ty.base, BaseType::Struct(_)) {
            let items = components.iter().map(|c| frame.get(*c).cloned()).collect::<Result<Vec<_>, _>>()?;
            return Ok(Value::Aggregate(items));
        }
        let floats = components.iter().map(|c| frame.get_float(*c)).collect::<Result<Vec<_>, _>>()?;
        match (ty.base, floats.len()) {
            (b, 3) if b.is_triple() => Ok(Value::Triple([floats[0], floats[1], floats[2]])),
            (BaseType::Matrix, 16) => Ok(Value::Matrix(std::array::from_fn(|i| floats[i]))),
            _ => Err(frame.err(h, format!("cannot compose a {ty} from {} components", floats.len()))),
        }
    }

    /// A builtin that returns a value and has no outputs.
    fn builtin_value(
        &mut self,
        frame: &Frame,
        h: Handle<Expression>,
        name: &str,
        args: &[Value],
        ty: Type,
    ) -> Result<Value, InterpError> {
        let span = frame.span(h);
        match name {
            "texture3d" => {
                let fname = args.first().and_then(Value::as_str).unwrap_or_default().to_string();
                let p = args
                    .get(1)
                    .and_then(Value::as_triple)
                    .ok_or_else(|| frame.err(h, "texture3d(name, p)"))?;
                let channels = if ty.is_triple() { 3 } else { 1 };
                match self.opts.lookup.texture3d(&fname, p, channels) {
                    Some(r) => Ok(if ty.is_triple() { Value::Triple(r) } else { Value::Float(r[0]) }),
                    // texture3d(name, p, default): the default, silently.
                    None if args.len() >= 3 => Ok(args[2].clone()),
                    None => {
                        self.message(
                            MessageKind::Error,
                            format!("texture3d: no field named \"{fname}\""),
                            span,
                        );
                        Ok(Value::zero(self.module, ty))
                    }
                }
            }
            // faceforward(N, I) uses the geometric normal.
            "faceforward" if args.len() == 2 => {
                let mut full = args.to_vec();
                full.push(Value::Triple(self.globals.Ng));
                call_pure_builtin(name, &full, ty).map_err(|m| frame.err(h, m))
            }
            // Inside one shader nothing is connected; group linking folds
            // `isconnected` before execution.
            "isconnected" => Ok(Value::Int(0)),
            "format" => {
                let fmt = args
                    .first()
                    .and_then(Value::as_str)
                    .ok_or_else(|| frame.err(h, "format needs a string"))?;
                Ok(Value::String(format_osl(fmt, &args[1..])))
            }
            _ => call_pure_builtin(name, args, ty).map_err(|m| frame.err(h, m)),
        }
    }

    // --- calls ----------------------------------------------------------

    fn call(
        &mut self,
        frame: &mut Frame,
        function: Handle<nimbus_lang_front::ir::Function>,
        arguments: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
        span: Span,
    ) -> Result<Flow, InterpError> {
        let module = self.module;
        if function.index() >= module.functions.len() {
            return Err(InterpError::new(
                format!("in function `{}`: call of an unknown function", frame.func.name),
                span,
            ));
        }
        let callee = &module.functions[function];
        if callee.arguments.len() != arguments.len() {
            return Err(InterpError::new(
                format!(
                    "in function `{}`: `{}` takes {} arguments, the call gives {}",
                    frame.func.name,
                    callee.name,
                    callee.arguments.len(),
                    arguments.len()
                ),
                span,
            ));
        }
        if self.depth >= MAX_CALL_DEPTH {
            return Err(InterpError::new(
                format!("call depth limit exceeded calling `{}`", callee.name),
                span,
            ));
        }
        let mut values = Vec::with_capacity(arguments.len());
        let mut out_places = Vec::new();
        for (i, (&a, param)) in arguments.iter().zip(&callee.arguments).enumerate() {
            if param.is_output {
                let place = self.resolve(frame, a)?;
                values.push(self.read(frame, &place, a)?);
                out_places.push((i, place, a));
            } else {
                values.push(frame.get(a)?.clone());
            }
        }
        let mut callee_frame = Frame::new(module, callee, values)?;
        self.depth += 1;
        let flow = self.exec_block(&mut callee_frame, &callee.body);
        self.depth -= 1;
        let ret = match flow? {
            // The shader stops inside the call: no copy-back, the call did
            // not complete.
            Flow::Stop => return Ok(Flow::Stop),
            Flow::Return(v) => v,
            _ => None,
        };
        for (i, place, a) in out_places {
            let v = std::mem::replace(&mut callee_frame.args[i], Value::Int(0));
            self.write(frame, &place, v, a)?;
        }
        if let Some(r) = result {
            let v = match ret {
                Some(v) => v,
                // Falling off the end of a non-void function: zero (OSL
                // leaves it undefined).
                None => Value::zero(module, callee.result),
            };
            set_result(frame, r, v, span)?;
        }
        Ok(Flow::Normal)
    }

    fn call_builtin(
        &mut self,
        frame: &mut Frame,
        func: BuiltinRef,
        arguments: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
        span: Span,
    ) -> Result<(), InterpError> {
        let name = TABLE.get(func.builtin as usize).map(|b| b.name).ok_or_else(|| {
            InterpError::new(format!("in function `{}`: unknown builtin", frame.func.name), span)
        })?;
        // Inputs are values, outputs are pointers (ir.rs).
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        for &a in arguments {
            if is_pointer_expr(frame.func, a) {
                outputs.push(self.resolve(frame, a)?);
                inputs.push(None);
            } else {
                inputs.push(Some(frame.get(a)?.clone()));
            }
        }
        let result_ty = result.map(|r| frame.ty(r));
        let value = match name {
            "printf" | "warning" | "error" | "fprintf" => {
                let kind = match name {
                    "warning" => MessageKind::Warning,
                    "error" => MessageKind::Error,
                    _ => MessageKind::Printf,
                };
                // fprintf(filename, fmt, ...) is routed to the log as well.
                let skip = usize::from(name == "fprintf");
                let vals: Vec<Value> = inputs.iter().skip(skip).flatten().cloned().collect();
                let fmt = vals
                    .first()
                    .and_then(Value::as_str)
                    .ok_or_else(|| InterpError::new(format!("{name} needs a format string"), span))?;
                let text = format_osl(fmt, &vals[1..]);
                self.message(kind, text, span);
                None
            }
            "sincos" => {
                let x = inputs.first().and_then(|v| v.as_ref()).and_then(Value::as_float);
                match (x, outputs.as_slice()) {
                    (Some(x), [s, c]) => {
                        let (s_ty, c_ty) = (arguments[1], arguments[2]);
                        let s_val = call_pure_builtin("sin", &[Value::Float(x)], Type::FLOAT)
                            .map_err(|m| InterpError::new(m, span))?;
                        let c_val = call_pure_builtin("cos", &[Value::Float(x)], Type::FLOAT)
                            .map_err(|m| InterpError::new(m, span))?;
                        let (s, c) = (s.clone(), c.clone());
                        self.write(frame, &s, s_val, s_ty)?;
                        self.write(frame, &c, c_val, c_ty)?;
                        None
                    }
                    _ => {
                        // Triple forms: per component.
                        let x = inputs.first().and_then(|v| v.as_ref()).and_then(Value::as_triple);
                        match (x, outputs.as_slice()) {
                            (Some(x), [s, c]) => {
                                let (s, c) = (s.clone(), c.clone());
                                self.write(frame, &s, Value::Triple(x.map(f32::sin)), arguments[1])?;
                                self.write(frame, &c, Value::Triple(x.map(f32::cos)), arguments[2])?;
                                None
                            }
                            _ => return Err(InterpError::new("sincos(x, output s, output c)", span)),
                        }
                    }
                }
            }
            "getattribute" => {
                // getattribute(name, out v) or getattribute(object, name, out v).
                let strings: Vec<&str> = inputs.iter().flatten().filter_map(Value::as_str).collect();
                let attr = match strings.as_slice() {
                    [n] => n.to_string(),
                    [obj, n] => format!("{obj}:{n}"),
                    _ => return Err(InterpError::new("getattribute([object,] name, output value)", span)),
                };
                let (Some(place), Some(&ptr)) = (outputs.first(), arguments.last()) else {
                    return Err(InterpError::new("getattribute needs an output argument", span));
                };
                let ty = frame.ty(ptr);
                let found = match self.opts.lookup.getattribute(&attr, ty) {
                    Some(v) if v.fits(self.module, ty, false) => {
                        let place = place.clone();
                        self.write(frame, &place, v, ptr)?;
                        1
                    }
                    _ => 0,
                };
                Some(Value::Int(found))
            }
            "getmatrix" => {
                // getmatrix(from, to, output M): 1 if both spaces are known.
                let strings: Vec<&str> = inputs.iter().flatten().filter_map(Value::as_str).collect();
                let (Some(place), Some(&ptr), [from, to]) =
                    (outputs.first(), arguments.last(), strings.as_slice())
                else {
                    return Err(InterpError::new("getmatrix(from, to, output M)", span));
                };
                match (transform_space_matrix(from), transform_space_matrix(to)) {
                    (Some(a), Some(b)) => {
                        let m = super::value::mat_mul(&a, &super::value::mat_inverse(&b));
                        let place = place.clone();
                        self.write(frame, &place, Value::Matrix(m), ptr)?;
                        Some(Value::Int(1))
                    }
                    _ => Some(Value::Int(0)),
                }
            }
            _ => {
                if !outputs.is_empty() {
                    return Err(InterpError::new(
                        format!(
                            "builtin `{name}` with output arguments is not implemented by the interpreter"
                        ),
                        span,
                    ));
                }
                let vals: Vec<Value> = inputs.into_iter().flatten().collect();
                let h = result.unwrap_or(Handle::from_index(0));
                let ty = result_ty.unwrap_or(Type::VOID);
                let v = self.builtin_value(frame, h, name, &vals, ty)?;
                result.map(|_| v)
            }
        };
        if let Some(r) = result {
            let v = match value {
                Some(v) => v,
                None => Value::zero(self.module, frame.ty(r)),
            };
            set_result(frame, r, v, span)?;
        }
        Ok(())
    }
}

fn builtin_name(frame: &Frame, h: Handle<Expression>, func: BuiltinRef) -> Result<&'static str, InterpError> {
    TABLE.get(func.builtin as usize).map(|b| b.name).ok_or_else(|| frame.err(h, "unknown builtin"))
}

fn set_result(frame: &mut Frame, r: Handle<Expression>, v: Value, span: Span) -> Result<(), InterpError> {
    let is_result = r.index() < frame.func.expressions.len()
        && matches!(frame.func.expressions[r], Expression::CallResult);
    match is_result {
        true => {
            frame.cache[r.index()] = Some(v);
            Ok(())
        }
        false => Err(InterpError::new(
            format!(
                "in function `{}`: call result %{} is not a CallResult expression",
                frame.func.name,
                r.index()
            ),
            span,
        )),
    }
}
