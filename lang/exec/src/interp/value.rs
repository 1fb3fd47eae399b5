//! Runtime values of the reference interpreter.
//!
//! A [`Value`] carries no type of its own beyond its shape: the four triple
//! types are all [`Value::Triple`], arrays and structs are both
//! [`Value::Aggregate`]. The IR type of the expression or storage a value
//! belongs to says which it is; [`Value::fits`] checks that a value has the
//! shape a type requires.

use crate::closure::ClosureValue;
use nimbus_lang_front::ir::{Literal, Module};
use nimbus_lang_front::types::{BaseType, Type};

/// A value of any Nimbus type.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Int(i32),
    Float(f32),
    /// color, point, vector or normal.
    Triple([f32; 3]),
    /// Row-major 4x4.
    Matrix([f32; 16]),
    String(String),
    Closure(ClosureValue),
    /// Array elements or struct fields, in order.
    Aggregate(Vec<Value>),
}

/// The 4x4 identity, row-major.
pub const IDENTITY: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, 0.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
];

impl Value {
    /// The zero value of a type: what uninitialized storage holds. Numbers
    /// are 0, matrices all-zero, strings empty, closures empty. Zeroing (not
    /// leaving garbage) keeps evaluation deterministic; the JIT zeroes too.
    pub fn zero(module: &Module, ty: Type) -> Value {
        Self::zero_depth(module, ty, 0)
    }

    fn zero_depth(module: &Module, ty: Type, depth: u32) -> Value {
        if let Some(n) = ty.array {
            let elem = Self::zero_depth(module, ty.element(), depth);
            return Value::Aggregate(vec![elem; n as usize]);
        }
        match ty.base {
            BaseType::Int => Value::Int(0),
            BaseType::Float => Value::Float(0.0),
            BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => {
                Value::Triple([0.0; 3])
            }
            BaseType::Matrix => Value::Matrix([0.0; 16]),
            BaseType::String => Value::String(String::new()),
            BaseType::Closure => Value::Closure(ClosureValue::NULL),
            BaseType::Void => Value::Aggregate(Vec::new()),
            BaseType::Struct(id) => {
                // A struct cannot contain itself; the depth bound only guards
                // against malformed modules.
                match module.structs.get(id.0 as usize) {
                    Some(def) if depth < 64 => Value::Aggregate(
                        def.fields.iter().map(|f| Self::zero_depth(module, f.ty, depth + 1)).collect(),
                    ),
                    _ => Value::Aggregate(Vec::new()),
                }
            }
        }
    }

    /// Number of scalars (ints, floats, string and closure slots) storage
    /// of type `ty` holds, saturating; for bounding allocations.
    pub fn storage_size(module: &Module, ty: Type) -> u64 {
        Self::storage_size_depth(module, ty, 0)
    }

    fn storage_size_depth(module: &Module, ty: Type, depth: u32) -> u64 {
        let elem = match ty.base {
            BaseType::Struct(id) => match module.structs.get(id.0 as usize) {
                Some(def) if depth < 64 => def.fields.iter().fold(0u64, |acc, f| {
                    acc.saturating_add(Self::storage_size_depth(module, f.ty, depth + 1))
                }),
                _ => 1,
            },
            b => u64::from(b.scalar_count().unwrap_or(1)),
        };
        elem.saturating_mul(u64::from(ty.array.unwrap_or(1)))
    }

    /// The value of a literal.
    pub fn from_literal(lit: &Literal) -> Value {
        match lit {
            Literal::Int(i) => Value::Int(*i),
            Literal::Float(f) => Value::Float(*f),
            Literal::Triple(t) => Value::Triple(*t),
            Literal::Matrix(m) => Value::Matrix(*m),
            Literal::String(s) => Value::String(s.clone()),
            Literal::Aggregate(items) => Value::Aggregate(items.iter().map(Value::from_literal).collect()),
            Literal::NullClosure => Value::Closure(ClosureValue::NULL),
        }
    }

    /// True if the value has the shape `ty` requires. `unsized_array`
    /// accepts an array of any length (unsized array parameters).
    pub fn fits(&self, module: &Module, ty: Type, unsized_array: bool) -> bool {
        if let Some(n) = ty.array {
            return match self {
                Value::Aggregate(items) => {
                    (unsized_array || items.len() == n as usize)
                        && items.iter().all(|v| v.fits(module, ty.element(), false))
                }
                _ => false,
            };
        }
        match (ty.base, self) {
            (BaseType::Int, Value::Int(_)) | (BaseType::Float, Value::Float(_)) => true,
            (b, Value::Triple(_)) if b.is_triple() => true,
            (BaseType::Matrix, Value::Matrix(_))
            | (BaseType::String, Value::String(_))
            | (BaseType::Closure, Value::Closure(_)) => true,
            (BaseType::Struct(id), Value::Aggregate(items)) => match module.structs.get(id.0 as usize) {
                Some(def) => {
                    def.fields.len() == items.len()
                        && def.fields.iter().zip(items).all(|(f, v)| v.fits(module, f.ty, false))
                }
                None => false,
            },
            _ => false,
        }
    }

    /// A short name of the value's shape, for error messages.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Triple(_) => "triple",
            Value::Matrix(_) => "matrix",
            Value::String(_) => "string",
            Value::Closure(_) => "closure",
            Value::Aggregate(_) => "aggregate",
        }
    }

    /// Number of NaN or infinite float components (ints and strings have
    /// none; closures count their coefficients).
    pub fn non_finite_count(&self) -> u64 {
        fn count(xs: &[f32]) -> u64 {
            xs.iter().filter(|x| !x.is_finite()).count() as u64
        }
        match self {
            Value::Int(_) | Value::String(_) => 0,
            Value::Float(f) => count(&[*f]),
            Value::Triple(t) => count(t),
            Value::Matrix(m) => count(m),
            Value::Closure(c) => {
                let mut n = count(&c.emission) + count(&c.sigma_a) + count(&c.diffuse);
                for l in &c.lobes[..(c.lobe_count as usize).min(c.lobes.len())] {
                    n += count(&l.sigma_s) + count(&[l.g, l.param]);
                }
                n
            }
            Value::Aggregate(items) => items.iter().map(Value::non_finite_count).sum(),
        }
    }

    pub fn as_int(&self) -> Option<i32> {
        match self {
            Value::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// A float operand; ints are widened (as OSL's implicit int->float).
    pub fn as_float(&self) -> Option<f32> {
        match self {
            Value::Float(f) => Some(*f),
            Value::Int(i) => Some(*i as f32),
            _ => None,
        }
    }

    /// A triple operand; floats and ints are splatted (OSL's promotion).
    pub fn as_triple(&self) -> Option<[f32; 3]> {
        match self {
            Value::Triple(t) => Some(*t),
            Value::Float(f) => Some([*f; 3]),
            Value::Int(i) => Some([*i as f32; 3]),
            _ => None,
        }
    }

    pub fn as_matrix(&self) -> Option<[f32; 16]> {
        match self {
            Value::Matrix(m) => Some(*m),
            _ => None,
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    /// The truth value of a condition: nonzero numbers are true.
    pub fn truthy(&self) -> Option<bool> {
        match self {
            Value::Int(i) => Some(*i != 0),
            Value::Float(f) => Some(*f != 0.0),
            _ => None,
        }
    }
}

/// A matrix whose diagonal is `s` (OSL's float->matrix conversion).
pub fn scaled_identity(s: f32) -> [f32; 16] {
    let mut m = [0.0; 16];
    for i in 0..4 {
        m[i * 5] = s;
    }
    m
}

/// Row-major product `a * b` (`library::math::mat_mul`).
pub fn mat_mul(a: &[f32; 16], b: &[f32; 16]) -> [f32; 16] {
    crate::library::math::mat_mul(a, b)
}

/// Inverse as OSL's matrix division uses it: Imath's Gauss-Jordan
/// inverse, the identity for a singular matrix (`library::math::inverse`).
pub fn mat_inverse(m: &[f32; 16]) -> [f32; 16] {
    crate::library::math::inverse(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = [2.0, 1.0, 0.0, 0.0, 0.0, 3.0, 1.0, 0.0, 1.0, 0.0, 4.0, 0.0, 5.0, -2.0, 1.0, 1.0];
        let p = mat_mul(&m, &mat_inverse(&m));
        for (i, x) in p.iter().enumerate() {
            assert!((x - IDENTITY[i]).abs() < 1e-5, "{i}: {x}");
        }
    }

    #[test]
    fn singular_inverse_is_identity() {
        assert_eq!(mat_inverse(&[0.0; 16]), IDENTITY);
        let mut m = IDENTITY;
        m[10] = 0.0;
        assert_eq!(mat_inverse(&m), IDENTITY);
    }
}
