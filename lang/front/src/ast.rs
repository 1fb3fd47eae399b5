//! The syntax tree produced by the parser (after preprocessing).
//!
//! It is purely syntactic: names are unresolved strings, types are as
//! written, and nothing is checked. Every node that a diagnostic can point
//! at carries a [`Span`] (global positions, see [`crate::span`]).
//! The checker turns this tree into IR ([`crate::ir`]).

use crate::span::Span;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// One translation unit: everything in a file after `#include` expansion.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct TranslationUnit {
    pub items: Vec<Item>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Shader(ShaderDecl),
    Function(FunctionDecl),
    Struct(StructDecl),
}

/// The kind keyword of a shader. Only `volume`, `shader` and `surface` are
/// supported; the others parse so the checker can say they are not.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ShaderKind {
    Volume,
    Shader,
    Surface,
    Displacement,
    Light,
}

/// `volume name [[ meta ]] ( params ) { body }`
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderDecl {
    pub kind: ShaderKind,
    pub kind_span: Span,
    pub name: Ident,
    pub metadata: Vec<Metadata>,
    pub params: Vec<ShaderParam>,
    pub body: Block,
    pub span: Span,
}

/// A type as written. `closure color` is `TypeName::Closure`.
#[derive(Clone, Debug, PartialEq)]
pub enum TypeName {
    Void,
    Int,
    Float,
    Color,
    Point,
    Vector,
    Normal,
    Matrix,
    String,
    Closure,
    /// A struct type by name (also `struct Name` spelled out).
    Struct(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct TypeSpec {
    pub name: TypeName,
    pub span: Span,
}

/// `[N]` or `[]` after a declarator.
#[derive(Clone, Debug, PartialEq)]
pub enum ArraySuffix {
    /// `[]`: only valid for shader and function parameters.
    Unsized(Span),
    /// `[expr]`: the length, a constant integer expression.
    Sized(Box<Expr>),
}

/// `output float x[3] = default [[ meta ]]` in a shader's parameter list.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderParam {
    pub is_output: bool,
    pub ty: TypeSpec,
    pub name: Ident,
    pub array: Option<ArraySuffix>,
    /// OSL requires a default for shader parameters; the checker reports a
    /// missing one, the parser accepts its absence.
    pub default: Option<Expr>,
    pub metadata: Vec<Metadata>,
    pub span: Span,
}

/// One `[[ type name = value ]]` entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Metadata {
    pub ty: TypeSpec,
    pub name: Ident,
    pub array: Option<ArraySuffix>,
    pub value: Expr,
    pub span: Span,
}

/// `type name(params) { body }`, or a declaration without a body
/// (`type name(params) [[ meta ]];`, a prototype: OSL's stdosl.h declares
/// its builtins this way, and a shader may declare a function it defines
/// later).
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionDecl {
    pub ret: TypeSpec,
    pub name: Ident,
    pub params: Vec<FunctionParam>,
    /// `None` for a prototype.
    pub body: Option<Block>,
    /// The `[[ ... ]]` after the name or the parameter list (OSL ignores
    /// it for user functions; `int builtin = 1` marks a builtin).
    pub metadata: Vec<Metadata>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FunctionParam {
    pub is_output: bool,
    pub ty: TypeSpec,
    pub name: Ident,
    pub array: Option<ArraySuffix>,
    pub span: Span,
}

/// `struct Name { float a, b; color c[2]; };`
#[derive(Clone, Debug, PartialEq)]
pub struct StructDecl {
    pub name: Ident,
    /// One entry per declared field (`float a, b;` gives two).
    pub fields: Vec<StructField>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StructField {
    pub ty: TypeSpec,
    pub name: Ident,
    pub array: Option<ArraySuffix>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub stmts: Vec<Stmt>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    /// `float a = 1, b[3];`
    Decl(VarDecl),
    Expr(Expr),
    If {
        cond: Expr,
        then_branch: Box<Stmt>,
        else_branch: Option<Box<Stmt>>,
    },
    While {
        cond: Expr,
        body: Box<Stmt>,
    },
    DoWhile {
        body: Box<Stmt>,
        cond: Expr,
    },
    /// `init` is a declaration or expression statement (or absent).
    For {
        init: Option<Box<Stmt>>,
        cond: Option<Expr>,
        step: Option<Expr>,
        body: Box<Stmt>,
    },
    Break,
    Continue,
    Return(Option<Expr>),
    Block(Block),
    /// A function defined (or declared) inside a shader or function body;
    /// its name is visible from here to the end of the enclosing block.
    Function(std::rc::Rc<FunctionDecl>),
    /// A lone `;`.
    Empty,
}

#[derive(Clone, Debug, PartialEq)]
pub struct VarDecl {
    pub ty: TypeSpec,
    pub vars: Vec<Declarator>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Declarator {
    pub name: Ident,
    pub array: Option<ArraySuffix>,
    pub init: Option<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    /// `-x`
    Neg,
    /// `+x`
    Plus,
    /// `!x`
    Not,
    /// `~x`
    BitNot,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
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
    /// `&&` (short-circuit)
    And,
    /// `||` (short-circuit)
    Or,
    BitAnd,
    BitOr,
    BitXor,
    Shl,
    Shr,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    IntLit(i32),
    FloatLit(f32),
    /// Adjacent string literals are concatenated by the parser.
    StringLit(String),
    Ident(String),
    Unary {
        op: UnaryOp,
        operand: Box<Expr>,
    },
    Binary {
        op: BinaryOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
    /// `target = value` (`op == None`) or `target op= value`.
    Assign {
        op: Option<BinaryOp>,
        target: Box<Expr>,
        value: Box<Expr>,
    },
    /// `++x`, `x--`, ...
    IncDec {
        prefix: bool,
        increment: bool,
        target: Box<Expr>,
    },
    Ternary {
        cond: Box<Expr>,
        then_expr: Box<Expr>,
        else_expr: Box<Expr>,
    },
    /// A call by name: user function, builtin, closure or struct constructor.
    Call {
        callee: Ident,
        args: Vec<Expr>,
    },
    /// `color(...)`, `point("world", x, y, z)`, `matrix(...)`, `float(x)`,
    /// `int(x)`: a constructor spelled with a type keyword.
    TypeCtor {
        ty: TypeSpec,
        args: Vec<Expr>,
    },
    /// C-style cast `(float) x`.
    Cast {
        ty: TypeSpec,
        operand: Box<Expr>,
    },
    /// `base[index]` (arrays, triple components; `m[i][j]` nests twice).
    Index {
        base: Box<Expr>,
        index: Box<Expr>,
    },
    /// `base.name`: struct field, or a component `.x .y .z .r .g .b`.
    Field {
        base: Box<Expr>,
        field: Ident,
    },
    /// `{ a, b, c }` in an initializer.
    InitList(Vec<Expr>),
    /// `a, b` (comma operator, e.g. in `for` steps).
    Comma(Vec<Expr>),
}
