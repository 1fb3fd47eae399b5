//! OSL's implicit conversions and how overload resolution ranks them.
//!
//! Implicit (assignment, argument passing, `return`):
//! - `int -> float`;
//! - `int`/`float` -> any triple (splat) and -> `matrix` (scaled identity);
//! - any triple -> any other triple (OSL treats `color point vector normal`
//!   as interchangeable storage; only transforms tell them apart);
//! - arrays never convert (only the same element type and length fits);
//! - the literal `0` -> `closure color` (the empty closure) is handled by the
//!   expression lowering, since it depends on the expression, not its type.
//!
//! Never implicit: `float -> int` (use `int(x)`), anything to or from
//! `string`, closures to anything else.

use crate::types::{BaseType, Type};

/// How well a value of one type fits a slot of another; higher is better.
/// The ordering is OSL's: exact > int->float > triple relabel > splat.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rank {
    Splat = 1,
    Relabel = 2,
    Promote = 3,
    Exact = 4,
}

/// The rank of the implicit conversion `from -> to`, if there is one.
pub fn rank(from: Type, to: Type) -> Option<Rank> {
    if from == to {
        return Some(Rank::Exact);
    }
    if from.array != to.array {
        return None;
    }
    if from.array.is_some() {
        // Arrays convert only to themselves (OSL assigns arrays whole, of
        // one type; there is no element-wise conversion of an array value).
        return None;
    }
    let (f, t) = (from.base, to.base);
    match (f, t) {
        (BaseType::Int, BaseType::Float) => Some(Rank::Promote),
        (BaseType::Int | BaseType::Float, t) if t.is_triple() || t == BaseType::Matrix => Some(Rank::Splat),
        (f, t) if f.is_triple() && t.is_triple() => Some(Rank::Relabel),
        _ => None,
    }
}

/// True if a value of type `from` may be assigned to storage of type `to`.
pub fn assignable(from: Type, to: Type) -> bool {
    rank(from, to).is_some()
}

/// The common type of the operands of an arithmetic operator, following
/// OSL: int op int is int; with a float, float; with a triple, that triple
/// (two different triples give the left operand's type); with a matrix,
/// matrix. `None` if the operands cannot be combined.
pub fn arith_common(a: Type, b: Type) -> Option<Type> {
    if a.is_array() || b.is_array() {
        return None;
    }
    let num = |t: BaseType| t.is_numeric();
    if !num(a.base) || !num(b.base) {
        return None;
    }
    let level = |t: BaseType| match t {
        BaseType::Int => 0,
        BaseType::Float => 1,
        BaseType::Matrix => 3,
        _ => 2,
    };
    let (la, lb) = (level(a.base), level(b.base));
    if la == 3 || lb == 3 {
        // matrix with matrix/float/int only
        if (la == 2) || (lb == 2) {
            return None;
        }
        return Some(Type::MATRIX);
    }
    if la >= lb { Some(a) } else { Some(b) }
}
