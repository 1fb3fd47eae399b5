//! Operators and conversions, with OSL's semantics.
//!
//! Pinned against OSL's code generator (`llvm_make_safe_div` /
//! `llvm_make_safe_mod` in `liboslexec`):
//! - int `/` is a signed division truncating toward zero (`SDiv`), and
//!   `x / 0 == 0`;
//! - int `%` is the C remainder, with the sign of the dividend (`SRem`), and
//!   `x % 0 == 0`;
//! - float `/` by zero is 0, float `%` is `fmod` (sign of the dividend) and
//!   `x % 0.0 == 0`;
//! - triple `/` and `%` apply the scalar rule per component.
//!
//! Where OSL (LLVM) leaves a result undefined, Nimbus defines it, and the JIT
//! must do the same: integer overflow wraps (two's complement; so
//! `i32::MIN / -1 == i32::MIN` and `i32::MIN % -1 == 0`), shift counts are
//! taken modulo 32, `>>` is arithmetic, and float->int conversion truncates
//! toward zero, saturating at the int range, with NaN -> 0.

use super::value::{Value, mat_inverse, mat_mul, scaled_identity};
use nimbus_lang_front::ir::{BinaryOp, UnaryOp};
use nimbus_lang_front::types::{BaseType, Type};

/// Integer division with OSL's rules (see the module docs).
pub fn int_div(a: i32, b: i32) -> i32 {
    crate::library::math::div_i(a, b)
}

/// Integer remainder with OSL's rules (see the module docs).
pub fn int_mod(a: i32, b: i32) -> i32 {
    crate::library::math::rem_i(a, b)
}

/// Float division with OSL's rule `x / 0 == 0`.
pub fn float_div(a: f32, b: f32) -> f32 {
    crate::library::math::div(a, b)
}

/// Float remainder (`fmod`) with OSL's rule `x % 0 == 0`.
pub fn float_mod(a: f32, b: f32) -> f32 {
    crate::library::math::fmod(a, b)
}

/// Float to int: truncate toward zero, saturating, NaN -> 0.
pub fn float_to_int(f: f32) -> i32 {
    f as i32
}

pub fn unary(op: UnaryOp, v: &Value) -> Result<Value, String> {
    Ok(match (op, v) {
        (UnaryOp::Negate, Value::Int(i)) => Value::Int(i.wrapping_neg()),
        (UnaryOp::Negate, Value::Float(f)) => Value::Float(-f),
        (UnaryOp::Negate, Value::Triple(t)) => Value::Triple(t.map(|x| -x)),
        (UnaryOp::Negate, Value::Matrix(m)) => Value::Matrix(m.map(|x| -x)),
        (UnaryOp::Not, Value::Int(i)) => Value::Int((*i == 0) as i32),
        (UnaryOp::Not, Value::Float(f)) => Value::Int((*f == 0.0) as i32),
        (UnaryOp::BitNot, Value::Int(i)) => Value::Int(!i),
        _ => return Err(format!("operator {op:?} is not defined on a {} value", v.kind_name())),
    })
}

fn cmp<T: PartialOrd>(op: BinaryOp, a: T, b: T) -> Option<i32> {
    let r = match op {
        BinaryOp::Eq => a == b,
        BinaryOp::Ne => a != b,
        BinaryOp::Lt => a < b,
        BinaryOp::Le => a <= b,
        BinaryOp::Gt => a > b,
        BinaryOp::Ge => a >= b,
        _ => return None,
    };
    Some(r as i32)
}

fn zip3(a: [f32; 3], b: [f32; 3], f: impl Fn(f32, f32) -> f32) -> [f32; 3] {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
}

pub fn binary(op: BinaryOp, l: &Value, r: &Value) -> Result<Value, String> {
    use BinaryOp::*;
    let bad = || format!("operator {op:?} is not defined on {} and {} values", l.kind_name(), r.kind_name());
    Ok(match (l, r) {
        (Value::Int(a), Value::Int(b)) => {
            let (a, b) = (*a, *b);
            Value::Int(match op {
                Add => a.wrapping_add(b),
                Sub => a.wrapping_sub(b),
                Mul => a.wrapping_mul(b),
                Div => int_div(a, b),
                Mod => int_mod(a, b),
                LogicalAnd => (a != 0 && b != 0) as i32,
                LogicalOr => (a != 0 || b != 0) as i32,
                BitAnd => a & b,
                BitOr => a | b,
                BitXor => a ^ b,
                Shl => a.wrapping_shl(b as u32),
                Shr => a.wrapping_shr(b as u32),
                _ => cmp(op, a, b).ok_or_else(bad)?,
            })
        }
        (Value::Float(a), Value::Float(b)) => {
            let (a, b) = (*a, *b);
            match op {
                Add => Value::Float(a + b),
                Sub => Value::Float(a - b),
                Mul => Value::Float(a * b),
                Div => Value::Float(float_div(a, b)),
                Mod => Value::Float(float_mod(a, b)),
                LogicalAnd => Value::Int((a != 0.0 && b != 0.0) as i32),
                LogicalOr => Value::Int((a != 0.0 || b != 0.0) as i32),
                _ => Value::Int(cmp(op, a, b).ok_or_else(bad)?),
            }
        }
        (Value::Triple(a), Value::Triple(b)) => match op {
            Add => Value::Triple(zip3(*a, *b, |x, y| x + y)),
            Sub => Value::Triple(zip3(*a, *b, |x, y| x - y)),
            Mul => Value::Triple(zip3(*a, *b, |x, y| x * y)),
            Div => Value::Triple(zip3(*a, *b, float_div)),
            Mod => Value::Triple(zip3(*a, *b, float_mod)),
            // Triples compare as wholes: equal when every component is.
            Eq => Value::Int((a == b) as i32),
            Ne => Value::Int((a != b) as i32),
            _ => return Err(bad()),
        },
        (Value::Matrix(a), Value::Matrix(b)) => match op {
            Add => Value::Matrix(std::array::from_fn(|i| a[i] + b[i])),
            Sub => Value::Matrix(std::array::from_fn(|i| a[i] - b[i])),
            Mul => Value::Matrix(mat_mul(a, b)),
            // OSL: A / B = A * inverse(B).
            Div => Value::Matrix(mat_mul(a, &mat_inverse(b))),
            Eq => Value::Int((a == b) as i32),
            Ne => Value::Int((a != b) as i32),
            _ => return Err(bad()),
        },
        // matrix * float and float * matrix scale every element (OSL's
        // `osl_mul_mmf`); matrix / float divides each element safely.
        (Value::Matrix(a), Value::Float(s)) => match op {
            Mul => Value::Matrix(a.map(|x| x * s)),
            Div => Value::Matrix(a.map(|x| float_div(x, *s))),
            _ => return Err(bad()),
        },
        (Value::Float(s), Value::Matrix(b)) => match op {
            Mul => Value::Matrix(b.map(|x| s * x)),
            Div => Value::Matrix(mat_mul(&scaled_identity(*s), &mat_inverse(b))),
            _ => return Err(bad()),
        },
        (Value::String(a), Value::String(b)) => match op {
            Eq => Value::Int((a == b) as i32),
            Ne => Value::Int((a != b) as i32),
            _ => return Err(bad()),
        },
        _ => return Err(bad()),
    })
}

/// `Expression::Convert`: the value converted to type `to`.
pub fn convert(v: &Value, to: Type) -> Result<Value, String> {
    if to.is_array() {
        return match v {
            Value::Aggregate(items) => Ok(Value::Aggregate(
                items.iter().map(|x| convert(x, to.element())).collect::<Result<_, _>>()?,
            )),
            _ => Err(format!("cannot convert a {} value to {to}", v.kind_name())),
        };
    }
    Ok(match (to.base, v) {
        (BaseType::Int, Value::Int(i)) => Value::Int(*i),
        (BaseType::Int, Value::Float(f)) => Value::Int(float_to_int(*f)),
        (BaseType::Float, Value::Float(f)) => Value::Float(*f),
        (BaseType::Float, Value::Int(i)) => Value::Float(*i as f32),
        (b, Value::Triple(t)) if b.is_triple() => Value::Triple(*t),
        (b, Value::Float(f)) if b.is_triple() => Value::Triple([*f; 3]),
        (b, Value::Int(i)) if b.is_triple() => Value::Triple([*i as f32; 3]),
        (BaseType::Matrix, Value::Matrix(m)) => Value::Matrix(*m),
        (BaseType::Matrix, Value::Float(f)) => Value::Matrix(scaled_identity(*f)),
        (BaseType::Matrix, Value::Int(i)) => Value::Matrix(scaled_identity(*i as f32)),
        (BaseType::String, Value::String(s)) => Value::String(s.clone()),
        (BaseType::Closure, Value::Closure(c)) => Value::Closure(*c),
        _ => return Err(format!("cannot convert a {} value to {to}", v.kind_name())),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn int_division_truncates_toward_zero_and_by_zero_is_zero() {
        assert_eq!(int_div(7, 2), 3);
        assert_eq!(int_div(-7, 2), -3);
        assert_eq!(int_div(7, -2), -3);
        assert_eq!(int_div(-7, -2), 3);
        assert_eq!(int_div(5, 0), 0);
        assert_eq!(int_div(i32::MIN, -1), i32::MIN);
    }

    #[test]
    fn int_remainder_has_the_sign_of_the_dividend() {
        assert_eq!(int_mod(7, 3), 1);
        assert_eq!(int_mod(-7, 3), -1);
        assert_eq!(int_mod(7, -3), 1);
        assert_eq!(int_mod(-7, -3), -1);
        assert_eq!(int_mod(7, 0), 0);
        assert_eq!(int_mod(i32::MIN, -1), 0);
    }

    #[test]
    fn float_division_and_fmod() {
        assert_eq!(float_div(1.0, 0.0), 0.0);
        assert_eq!(float_div(-1.0, 4.0), -0.25);
        assert_eq!(float_mod(-7.5, 2.0), -1.5);
        assert_eq!(float_mod(7.5, -2.0), 1.5);
        assert_eq!(float_mod(3.0, 0.0), 0.0);
    }

    #[test]
    fn float_to_int_truncates_and_saturates() {
        assert_eq!(float_to_int(-2.7), -2);
        assert_eq!(float_to_int(2.7), 2);
        assert_eq!(float_to_int(f32::NAN), 0);
        assert_eq!(float_to_int(1e20), i32::MAX);
    }

    #[test]
    fn triple_division_is_safe_per_component() {
        let r =
            binary(BinaryOp::Div, &Value::Triple([1.0, 2.0, 3.0]), &Value::Triple([2.0, 0.0, -3.0])).unwrap();
        assert_eq!(r, Value::Triple([0.5, 0.0, -1.0]));
    }

    #[test]
    fn shifts_wrap_their_count() {
        assert_eq!(binary(BinaryOp::Shl, &Value::Int(1), &Value::Int(33)).unwrap(), Value::Int(2));
        assert_eq!(binary(BinaryOp::Shr, &Value::Int(-8), &Value::Int(1)).unwrap(), Value::Int(-4));
    }
}
