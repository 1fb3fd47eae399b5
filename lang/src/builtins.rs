//! THE table of builtin functions: one entry per name, with every overload
//! and its purity. The checker resolves calls against it, the interpreter
//! and the JIT dispatch on it, so they cannot drift apart.
//!
//! (Skeleton: the checker work fills in the full standard library of
//! DESIGN.md §2. The contract the other phases rely on is only
//! [`BuiltinRef`], [`TABLE`], [`Builtin::name`] and
//! [`Builtin::overloads`]; the concrete argument and result types of a call
//! are the IR types of its argument and result expressions.)

/// A resolved builtin call: entry `builtin` of [`TABLE`], overload
/// `overload` of that entry.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct BuiltinRef {
    pub builtin: u16,
    pub overload: u16,
}

impl BuiltinRef {
    pub fn entry(self) -> &'static Builtin {
        &TABLE[self.builtin as usize]
    }
    pub fn name(self) -> &'static str {
        self.entry().name
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Purity {
    /// No side effects: may be folded, deduplicated, or removed if unused.
    Pure,
    /// Writes to the log, reads renderer state, or has output arguments.
    Impure,
}

#[derive(Debug)]
pub struct Builtin {
    pub name: &'static str,
    pub purity: Purity,
    pub overloads: &'static [Overload],
}

#[derive(Debug)]
pub struct Overload {
    pub params: &'static [&'static str],
    pub ret: &'static str,
}

pub static TABLE: &[Builtin] = &[];
