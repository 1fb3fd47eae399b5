//! The Nimbus IR: what a checked shader means, in a form the reference
//! interpreter, the optimizer and the Cranelift JIT all consume.
//!
//! Modelled on naga's IR:
//!
//! - A [`Module`] holds struct definitions and [`Function`]s (the shader's
//!   entry function and the user functions it calls).
//! - Each function owns an [`Arena`] of [`Expression`]s. Expressions are a
//!   side-effect-free DAG: an operand's handle is always *smaller* than the
//!   handle of the expression that uses it. Every expression's type is
//!   recorded in `Function::expr_types` (same index).
//! - Statements form a tree ([`Block`]s). An expression is evaluated when a
//!   [`Statement::Emit`] covering its handle runs; its value is then fixed
//!   until the same `Emit` runs again (in a loop). Expressions that need no
//!   evaluation time — [`Expression::Literal`], the pointer expressions
//!   [`Expression::Local`], [`Expression::Argument`], [`Expression::Global`],
//!   and access chains on pointers — are never inside an `Emit`.
//! - Variables are memory: a pointer expression names storage, `Load` reads
//!   it, [`Statement::Store`] writes it. [`Expression::Access`] /
//!   [`Expression::AccessIndex`] on a pointer give a pointer to an element
//!   (array element, triple component, struct field); on a value they give
//!   the element's value.
//!
//! Semantics that differ from C or Rust (they are OSL's, and the
//! interpreter is their definition):
//! - Integer and float division by zero give 0; `%` by zero gives 0.
//! - Dynamic indices are clamped to the valid range, and each clamp is
//!   counted (generated code never reads or writes out of bounds).
//! - Loops have a per-evaluation iteration budget; exhausting it stops the
//!   shader with a reported budget stop, rather than hanging.
//! - Function arguments are copied in; arguments of `output` parameters are
//!   pointers in the caller and are copied back when the callee returns.
//!
//! Shader parameters are the entry function's arguments: an argument's
//! storage is filled by the group (connection, bound field or instance
//! value) or, if none of those applies, by running the parameter's
//! `default` block, in declaration order.

use std::marker::PhantomData;
use std::num::NonZeroU32;
use std::ops::Range as StdRange;

use crate::builtins::BuiltinRef;
pub use crate::builtins::ClosureKind;
use crate::span::Span;
use crate::types::{BaseType, StructId, Type};

// ---------------------------------------------------------------------------
// Arena and handles

/// A typed index into an [`Arena`]; `Option<Handle<T>>` is 4 bytes.
pub struct Handle<T> {
    index: NonZeroU32,
    marker: PhantomData<fn() -> T>,
}

impl<T> Handle<T> {
    /// The handle of the `index`-th element (0-based).
    pub fn from_index(index: usize) -> Handle<T> {
        let index = u32::try_from(index + 1).ok().and_then(NonZeroU32::new).expect("arena overflow");
        Handle { index, marker: PhantomData }
    }
    /// 0-based position in the arena.
    pub fn index(self) -> usize {
        self.index.get() as usize - 1
    }
}

impl<T> Clone for Handle<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Handle<T> {}
impl<T> PartialEq for Handle<T> {
    fn eq(&self, other: &Self) -> bool {
        self.index == other.index
    }
}
impl<T> Eq for Handle<T> {}
impl<T> PartialOrd for Handle<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for Handle<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.index.cmp(&other.index)
    }
}
impl<T> std::hash::Hash for Handle<T> {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.index.hash(state)
    }
}
impl<T> std::fmt::Debug for Handle<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}]", self.index())
    }
}

/// A contiguous range of handles `[start, end)`, as used by `Emit`.
pub struct Range<T> {
    pub start: u32,
    pub end: u32,
    marker: PhantomData<fn() -> T>,
}

impl<T> Range<T> {
    /// Handles `first..=last`.
    pub fn new_inclusive(first: Handle<T>, last: Handle<T>) -> Range<T> {
        Range { start: first.index() as u32, end: last.index() as u32 + 1, marker: PhantomData }
    }
    pub fn from_indices(start: usize, end: usize) -> Range<T> {
        Range { start: start as u32, end: end as u32, marker: PhantomData }
    }
    pub fn is_empty(&self) -> bool {
        self.start >= self.end
    }
    pub fn iter(&self) -> impl Iterator<Item = Handle<T>> + use<T> {
        let r: StdRange<u32> = self.start..self.end;
        r.map(|i| Handle::from_index(i as usize))
    }
}

impl<T> Clone for Range<T> {
    fn clone(&self) -> Self {
        Range { start: self.start, end: self.end, marker: PhantomData }
    }
}
impl<T> PartialEq for Range<T> {
    fn eq(&self, other: &Self) -> bool {
        self.start == other.start && self.end == other.end
    }
}
impl<T> std::fmt::Debug for Range<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}..{}]", self.start, self.end)
    }
}

/// A `Vec<T>` addressed by [`Handle<T>`], with a span per element in a
/// side table.
#[derive(Clone, Debug)]
pub struct Arena<T> {
    data: Vec<T>,
    spans: Vec<Span>,
}

impl<T> Default for Arena<T> {
    fn default() -> Self {
        Arena { data: Vec::new(), spans: Vec::new() }
    }
}

impl<T> Arena<T> {
    pub fn new() -> Arena<T> {
        Arena::default()
    }
    pub fn append(&mut self, value: T, span: Span) -> Handle<T> {
        let h = Handle::from_index(self.data.len());
        self.data.push(value);
        self.spans.push(span);
        h
    }
    pub fn len(&self) -> usize {
        self.data.len()
    }
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    pub fn get_span(&self, h: Handle<T>) -> Span {
        self.spans.get(h.index()).copied().unwrap_or_default()
    }
    pub fn iter(&self) -> impl Iterator<Item = (Handle<T>, &T)> {
        self.data.iter().enumerate().map(|(i, v)| (Handle::from_index(i), v))
    }
    /// The handle the next `append` will return.
    pub fn next_handle(&self) -> Handle<T> {
        Handle::from_index(self.data.len())
    }
}

impl<T> std::ops::Index<Handle<T>> for Arena<T> {
    type Output = T;
    fn index(&self, h: Handle<T>) -> &T {
        &self.data[h.index()]
    }
}
impl<T> std::ops::IndexMut<Handle<T>> for Arena<T> {
    fn index_mut(&mut self, h: Handle<T>) -> &mut T {
        &mut self.data[h.index()]
    }
}

// ---------------------------------------------------------------------------
// Module level

#[derive(Clone, Debug, Default)]
pub struct Module {
    pub structs: Vec<StructDef>,
    pub functions: Arena<Function>,
    /// The shader (entry) function, if the unit declared one.
    pub shader: Option<Handle<Function>>,
}

impl Module {
    pub fn struct_def(&self, id: StructId) -> &StructDef {
        &self.structs[id.0 as usize]
    }

    /// A type as a shader writes it, struct types by their name in this
    /// module (`Medium[2]`), for diagnostics of the checker and the group
    /// linker. (`dump` writes `struct Medium`, its own format.)
    pub fn type_name(&self, ty: Type) -> String {
        match ty.base {
            BaseType::Struct(id) => {
                let name = self.structs.get(id.0 as usize).map(|s| s.name.as_str()).unwrap_or("struct");
                match ty.array {
                    Some(len) => format!("{name}[{len}]"),
                    None => name.to_string(),
                }
            }
            _ => ty.to_string(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct StructDef {
    pub name: String,
    pub fields: Vec<StructFieldDef>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StructFieldDef {
    pub name: String,
    pub ty: Type,
}

/// What a function is.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum FunctionKind {
    /// The shader entry point; arguments are the shader parameters.
    Shader(crate::ast::ShaderKind),
    /// A user-defined function.
    User,
}

#[derive(Clone, Debug)]
pub struct Function {
    pub name: String,
    pub kind: FunctionKind,
    pub arguments: Vec<Argument>,
    /// `Type::VOID` for shaders and void functions.
    pub result: Type,
    pub locals: Arena<LocalVariable>,
    pub expressions: Arena<Expression>,
    /// The type of each expression, indexed like `expressions`. For pointer
    /// expressions, the type of the storage pointed to.
    pub expr_types: Vec<Type>,
    pub body: Block,
    /// Shader-level metadata (`volume name [[ ... ]]`).
    pub metadata: Vec<Metadata>,
    pub span: Span,
}

impl Function {
    pub fn new(name: impl Into<String>, kind: FunctionKind, result: Type, span: Span) -> Function {
        Function {
            name: name.into(),
            kind,
            arguments: Vec::new(),
            result,
            locals: Arena::new(),
            expressions: Arena::new(),
            expr_types: Vec::new(),
            body: Block::default(),
            metadata: Vec::new(),
            span,
        }
    }

    /// Appends an expression with its type.
    pub fn add_expr(&mut self, expr: Expression, ty: Type, span: Span) -> Handle<Expression> {
        self.expr_types.push(ty);
        self.expressions.append(expr, span)
    }

    pub fn expr_type(&self, h: Handle<Expression>) -> Type {
        self.expr_types[h.index()]
    }
}

/// A function argument; for a shader, a shader parameter.
#[derive(Clone, Debug)]
pub struct Argument {
    pub name: String,
    pub ty: Type,
    pub is_output: bool,
    /// Shader parameters only: code that computes the default and stores it
    /// into `Expression::Argument(i)`. It may read earlier arguments.
    pub default: Option<Block>,
    /// Shader parameters only: the default's value when it is a constant
    /// expression (for tools, `nimbus shade`, and folding).
    pub default_value: Option<Literal>,
    /// True for a parameter declared `type name[]` (length from its value).
    pub unsized_array: bool,
    pub metadata: Vec<Metadata>,
    pub span: Span,
}

/// `[[ type name = value ]]`, with the value evaluated by the checker.
#[derive(Clone, Debug, PartialEq)]
pub struct Metadata {
    pub name: String,
    pub ty: Type,
    pub value: Literal,
}

#[derive(Clone, Debug)]
pub struct LocalVariable {
    pub name: String,
    pub ty: Type,
    pub span: Span,
}

// ---------------------------------------------------------------------------
// Values

/// A constant value.
#[derive(Clone, Debug, PartialEq)]
pub enum Literal {
    Int(i32),
    Float(f32),
    /// Any of the triple types; the expression's type says which.
    Triple([f32; 3]),
    /// Row-major.
    Matrix([f32; 16]),
    String(String),
    /// Arrays and structs: one literal per element / field.
    Aggregate(Vec<Literal>),
    /// The empty closure (`Ci = 0`).
    NullClosure,
}

/// The renderer state a shader reads (and `Ci`, which it writes).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Global {
    /// Sample position (point, "common" = world space).
    P,
    /// Incident ray direction (vector).
    I,
    /// Shading normal (zero in volumes).
    N,
    /// Geometric normal (zero in volumes).
    Ng,
    U,
    V,
    DPdu,
    DPdv,
    /// Shutter time of the sample.
    Time,
    /// Shutter length.
    Dtime,
    /// Motion of P per unit time (vector).
    DPdtime,
    /// Position of the ray origin for the sample (point).
    Ps,
    /// The output closure (read-write).
    Ci,
    /// Change of P per pixel step right (x) and up (y) on the image, and
    /// per footprint step along the ray (z): the ray differentials the
    /// renderer seeds derivatives from (see `nimbus_lang_transform::deriv`).
    DPdx,
    DPdy,
    DPdz,
    /// The calling ray's type bits (`crate::builtins::RAY_TYPES`); read by
    /// `raytype()` and the `is*ray` family, not nameable in source.
    RayType,
}

impl Global {
    pub const ALL: [Global; 17] = [
        Global::P,
        Global::I,
        Global::N,
        Global::Ng,
        Global::U,
        Global::V,
        Global::DPdu,
        Global::DPdv,
        Global::Time,
        Global::Dtime,
        Global::DPdtime,
        Global::Ps,
        Global::Ci,
        Global::DPdx,
        Global::DPdy,
        Global::DPdz,
        Global::RayType,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Global::P => "P",
            Global::I => "I",
            Global::N => "N",
            Global::Ng => "Ng",
            Global::U => "u",
            Global::V => "v",
            Global::DPdu => "dPdu",
            Global::DPdv => "dPdv",
            Global::Time => "time",
            Global::Dtime => "dtime",
            Global::DPdtime => "dPdtime",
            Global::Ps => "Ps",
            Global::Ci => "Ci",
            Global::DPdx => "dPdx",
            Global::DPdy => "dPdy",
            Global::DPdz => "dPdz",
            Global::RayType => "__raytype",
        }
    }
    pub fn ty(self) -> Type {
        match self {
            Global::P | Global::Ps => Type::POINT,
            Global::I
            | Global::DPdu
            | Global::DPdv
            | Global::DPdtime
            | Global::DPdx
            | Global::DPdy
            | Global::DPdz => Type::VECTOR,
            Global::RayType => Type::INT,
            Global::N | Global::Ng => Type::NORMAL,
            Global::U | Global::V | Global::Time | Global::Dtime => Type::FLOAT,
            Global::Ci => Type::CLOSURE,
        }
    }
    pub fn is_writable(self) -> bool {
        self == Global::Ci
    }
    pub fn from_name(name: &str) -> Option<Global> {
        Global::ALL.into_iter().find(|g| g.name() == name && *g != Global::RayType)
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum UnaryOp {
    /// Arithmetic negation (int, float, triple, matrix).
    Negate,
    /// Logical not: int result, 1 if the operand is zero/false.
    Not,
    /// Bitwise complement (int).
    BitNot,
}

/// Binary operators. Operands have been converted by the checker so that
/// both have the same type, except: `Mul`/`Div` of a matrix by a matrix is
/// the matrix product / product by the inverse; comparisons and logical
/// operators give `int`; shifts and bit operators are int only.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Mod,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    /// Logical and of two ints (no short circuit: lowering emits an `If`
    /// when the right side has side effects).
    LogicalAnd,
    LogicalOr,
    BitAnd,
    BitOr,
    BitXor,
    Shl,
    Shr,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Expression {
    Literal(Literal),

    // --- pointers (never emitted) ---
    /// Pointer to a local variable.
    Local(Handle<LocalVariable>),
    /// Pointer to the storage of argument `i` (a shader parameter for the
    /// entry function).
    Argument(u32),
    /// Pointer to a renderer global (only `Ci` may be stored to).
    Global(Global),

    // --- access (pointer in -> pointer out, value in -> value out) ---
    /// Dynamic index into an array or triple; the index is an int value and
    /// is clamped to `[0, len)` (each clamp counted).
    Access {
        base: Handle<Expression>,
        index: Handle<Expression>,
    },
    /// Constant index into an array, triple component, or struct field.
    AccessIndex {
        base: Handle<Expression>,
        index: u32,
    },
    /// `m[row][col]` of a matrix; both indices int values, clamped to 0..4.
    AccessMatrix {
        base: Handle<Expression>,
        row: Handle<Expression>,
        col: Handle<Expression>,
    },

    /// Reads the storage a pointer names.
    Load {
        pointer: Handle<Expression>,
    },

    Unary {
        op: UnaryOp,
        operand: Handle<Expression>,
    },
    Binary {
        op: BinaryOp,
        left: Handle<Expression>,
        right: Handle<Expression>,
    },
    /// `condition ? accept : reject` with an int condition, both sides
    /// already evaluated (pure).
    Select {
        condition: Handle<Expression>,
        accept: Handle<Expression>,
        reject: Handle<Expression>,
    },
    /// Conversion to `to`: int->float, float->int (truncate toward zero),
    /// int/float->triple (splat), triple->triple (relabel), float->matrix
    /// (scaled identity), int->int etc. are never emitted.
    Convert {
        operand: Handle<Expression>,
        to: Type,
    },
    /// Builds a value of the expression's type from parts: a triple from 3
    /// floats, a matrix from 16 floats (row-major), an array from its
    /// elements, a struct from its fields.
    Compose {
        components: Vec<Handle<Expression>>,
    },
    /// A pure builtin with no output arguments.
    Builtin {
        func: BuiltinRef,
        args: Vec<Handle<Expression>>,
    },
    /// The value returned by the [`Statement::Call`] or
    /// [`Statement::CallBuiltin`] whose `result` is this expression. It is
    /// never inside an `Emit`; its value is set when the call runs.
    CallResult,

    /// A closure primitive with weight 1.
    Closure {
        kind: ClosureKind,
        args: Vec<Handle<Expression>>,
    },
    /// A closure scaled by a color weight.
    ClosureMul {
        closure: Handle<Expression>,
        weight: Handle<Expression>,
    },
    ClosureAdd {
        left: Handle<Expression>,
        right: Handle<Expression>,
    },
}

impl Expression {
    /// The expressions this one reads, in field order (the DAG edges that
    /// validation, optimization and tools walk).
    pub fn operands(&self) -> Vec<Handle<Expression>> {
        match self {
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_)
            | Expression::CallResult => vec![],
            Expression::Access { base, index } => vec![*base, *index],
            Expression::AccessIndex { base, .. } => vec![*base],
            Expression::AccessMatrix { base, row, col } => vec![*base, *row, *col],
            Expression::Load { pointer } => vec![*pointer],
            Expression::Unary { operand, .. } => vec![*operand],
            Expression::Binary { left, right, .. } => vec![*left, *right],
            Expression::Select { condition, accept, reject } => vec![*condition, *accept, *reject],
            Expression::Convert { operand, .. } => vec![*operand],
            Expression::Compose { components } => components.clone(),
            Expression::Builtin { args, .. } | Expression::Closure { args, .. } => args.clone(),
            Expression::ClosureMul { closure, weight } => vec![*closure, *weight],
            Expression::ClosureAdd { left, right } => vec![*left, *right],
        }
    }

    /// True for expressions that are never inside an `Emit`.
    pub fn needs_no_emit(&self) -> bool {
        matches!(
            self,
            Expression::Literal(_)
                | Expression::Local(_)
                | Expression::Argument(_)
                | Expression::Global(_)
                | Expression::CallResult
        )
    }
}

// ---------------------------------------------------------------------------
// Statements

#[derive(Clone, Debug, Default)]
pub struct Block {
    pub stmts: Vec<Statement>,
    pub spans: Vec<Span>,
}

impl Block {
    pub fn new() -> Block {
        Block::default()
    }
    pub fn push(&mut self, stmt: Statement, span: Span) {
        self.stmts.push(stmt);
        self.spans.push(span);
    }
    pub fn len(&self) -> usize {
        self.stmts.len()
    }
    pub fn is_empty(&self) -> bool {
        self.stmts.is_empty()
    }
    pub fn iter(&self) -> impl Iterator<Item = (&Statement, Span)> {
        self.stmts.iter().zip(self.spans.iter().copied())
    }
}

#[derive(Clone, Debug)]
pub enum Statement {
    /// Evaluates the expressions in the range, in order.
    Emit(Range<Expression>),
    Block(Block),
    If {
        condition: Handle<Expression>,
        accept: Block,
        reject: Block,
    },
    /// Runs `body`, then `continuing`, then tests `break_if` (if any), and
    /// repeats. `Continue` in `body` jumps to `continuing`. Each iteration
    /// spends one unit of the evaluation's loop budget.
    ///
    /// `for (init; cond; step) body` lowers to `init; Loop { body: [emit
    /// cond; if !cond break; body], continuing: [step] }`; `do body while
    /// (cond)` to `Loop { body, continuing: [emit cond], break_if: !cond }`.
    Loop {
        body: Block,
        continuing: Block,
        break_if: Option<Handle<Expression>>,
    },
    Break,
    Continue,
    /// Returns from the function; in the shader, ends the shader (as OSL's
    /// `exit()`).
    Return {
        value: Option<Handle<Expression>>,
    },
    Store {
        pointer: Handle<Expression>,
        value: Handle<Expression>,
    },
    /// Calls a user function. `arguments[i]` is a value for an input
    /// parameter and a pointer for an `output` parameter.
    Call {
        function: Handle<Function>,
        arguments: Vec<Handle<Expression>>,
        result: Option<Handle<Expression>>,
    },
    /// Calls a builtin that has side effects (`printf`, `error`, ...) or
    /// output arguments (`sincos`, `getattribute`, ...): pointers for
    /// outputs, values otherwise.
    CallBuiltin {
        func: BuiltinRef,
        arguments: Vec<Handle<Expression>>,
        result: Option<Handle<Expression>>,
    },
}
