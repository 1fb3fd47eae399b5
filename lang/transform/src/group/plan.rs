//! The linker's plan of a group, shared by its steps ([`super::link`]) and
//! the layer copier ([`super::copy`]): where each layer parameter's value
//! comes from ([`Source`]), each layer's module and `isconnected` values
//! ([`LayerInfo`]), and where a parameter lives in the group function
//! ([`Storage`]). A leaf: it imports only the IR.

use nimbus_lang_front::ir::{Argument, Expression, Function, Handle, Literal, LocalVariable, Module};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::{BaseType, Type};

/// Where a layer parameter's value comes from.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Source {
    /// From layer `.0`'s parameter `.1`.
    Connection(usize, usize),
    /// From field `.0` of `LinkOptions::fields`.
    Field(usize),
    /// From an instance value (index into the layer's values).
    Instance(Literal),
    Default,
}

pub(super) struct LayerInfo {
    /// Index into `modules`.
    pub(super) module: usize,
    pub(super) sources: Vec<Source>,
    /// isconnected value per parameter.
    pub(super) connected: Vec<i32>,
}

#[derive(Copy, Clone, Debug)]
pub(super) enum Storage {
    Local(Handle<LocalVariable>, Type),
    Arg(u32, Type),
}

impl Storage {
    pub(super) fn expr(self) -> (Expression, Type) {
        match self {
            Storage::Local(l, t) => (Expression::Local(l), t),
            Storage::Arg(i, t) => (Expression::Argument(i), t),
        }
    }
}

pub(super) fn shader_fn(m: &Module) -> &Function {
    // Checked when the module was resolved.
    &m.functions[m.shader.expect("resolved modules have a shader")]
}

pub(super) fn plain_argument(name: &str, ty: Type, is_output: bool) -> Argument {
    Argument {
        name: name.to_string(),
        ty,
        is_output,
        default: None,
        default_value: None,
        unsized_array: false,
        metadata: Vec::new(),
        span: Span::DUMMY,
    }
}

/// The zero value of a type.
pub(super) fn zero_literal(m: &Module, ty: Type) -> Literal {
    if let Some(n) = ty.array {
        return Literal::Aggregate(vec![zero_literal(m, ty.element()); n as usize]);
    }
    match ty.base {
        BaseType::Int | BaseType::Void => Literal::Int(0),
        BaseType::Float => Literal::Float(0.0),
        BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => Literal::Triple([0.0; 3]),
        BaseType::Matrix => Literal::Matrix([0.0; 16]),
        BaseType::String => Literal::String(String::new()),
        BaseType::Closure => Literal::NullClosure,
        BaseType::Struct(id) => Literal::Aggregate(
            m.structs
                .get(id.0 as usize)
                .map(|s| s.fields.iter().map(|f| zero_literal(m, f.ty)).collect())
                .unwrap_or_default(),
        ),
    }
}
