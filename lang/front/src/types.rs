//! The checked type system, shared by the checker, the IR, the interpreter
//! and the JIT.
//!
//! A [`Type`] is a small `Copy` value: a [`BaseType`] and an optional fixed
//! array length. OSL has no arrays of arrays, so one level is enough.
//! Struct types refer to a [`StructId`] in the module's struct table.
//! An unsized array parameter (`float k[] = {...}`) gets the length of its
//! default at check time; shader-group linking may re-specialize it to the
//! length of an instance value.

use std::fmt;

/// Index into `ir::Module::structs`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StructId(pub u32);

/// The scalar-or-aggregate kind of a value, without array-ness.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum BaseType {
    Void,
    Int,
    Float,
    /// The four triple types share one layout (three f32) and differ only
    /// in how transforms treat them and in overload resolution.
    Color,
    Point,
    Vector,
    Normal,
    /// 4x4 f32, row-major as OSL (row-vector convention: `p * M`).
    Matrix,
    String,
    /// `closure color`.
    Closure,
    Struct(StructId),
}

impl BaseType {
    pub fn is_triple(self) -> bool {
        matches!(self, BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal)
    }
    /// Point-like: the triples that transform geometrically.
    pub fn is_point_like(self) -> bool {
        matches!(self, BaseType::Point | BaseType::Vector | BaseType::Normal)
    }
    pub fn is_numeric(self) -> bool {
        matches!(self, BaseType::Int | BaseType::Float) || self.is_triple() || self == BaseType::Matrix
    }
    /// Number of f32/i32 words in the value (structs: not known here).
    pub fn scalar_count(self) -> Option<u32> {
        match self {
            BaseType::Int | BaseType::Float => Some(1),
            BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => Some(3),
            BaseType::Matrix => Some(16),
            _ => None,
        }
    }
    /// The base type a type keyword names (`int` ... `string`, `void`): the
    /// inverse of [`BaseType::name`] for the keyword types. The one table
    /// from names to types, read by the checker's builtin signatures, the
    /// validator and the group parser.
    pub fn from_name(name: &str) -> Option<BaseType> {
        Some(match name {
            "void" => BaseType::Void,
            "int" => BaseType::Int,
            "float" => BaseType::Float,
            "color" => BaseType::Color,
            "point" => BaseType::Point,
            "vector" => BaseType::Vector,
            "normal" => BaseType::Normal,
            "matrix" => BaseType::Matrix,
            "string" => BaseType::String,
            _ => return None,
        })
    }
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Void => "void",
            BaseType::Int => "int",
            BaseType::Float => "float",
            BaseType::Color => "color",
            BaseType::Point => "point",
            BaseType::Vector => "vector",
            BaseType::Normal => "normal",
            BaseType::Matrix => "matrix",
            BaseType::String => "string",
            BaseType::Closure => "closure color",
            BaseType::Struct(_) => "struct",
        }
    }
}

/// A checked type: a base type, optionally as a fixed-length array.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Type {
    pub base: BaseType,
    /// `Some(n)`: an array of `n` elements of `base`.
    pub array: Option<u32>,
}

impl Type {
    pub const VOID: Type = Type::scalar(BaseType::Void);
    pub const INT: Type = Type::scalar(BaseType::Int);
    pub const FLOAT: Type = Type::scalar(BaseType::Float);
    pub const COLOR: Type = Type::scalar(BaseType::Color);
    pub const POINT: Type = Type::scalar(BaseType::Point);
    pub const VECTOR: Type = Type::scalar(BaseType::Vector);
    pub const NORMAL: Type = Type::scalar(BaseType::Normal);
    pub const MATRIX: Type = Type::scalar(BaseType::Matrix);
    pub const STRING: Type = Type::scalar(BaseType::String);
    pub const CLOSURE: Type = Type::scalar(BaseType::Closure);

    pub const fn scalar(base: BaseType) -> Type {
        Type { base, array: None }
    }
    pub const fn array_of(base: BaseType, len: u32) -> Type {
        Type { base, array: Some(len) }
    }
    pub fn is_array(self) -> bool {
        self.array.is_some()
    }
    /// The element type of an array, or the type itself.
    pub fn element(self) -> Type {
        Type::scalar(self.base)
    }
    pub fn is_triple(self) -> bool {
        self.array.is_none() && self.base.is_triple()
    }
}

impl fmt::Display for Type {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.base.name())?;
        if let Some(n) = self.array {
            write!(f, "[{n}]")?;
        }
        Ok(())
    }
}
