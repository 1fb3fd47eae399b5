//! Closures of statically known shape, lowered to SSA values.
//!
//! A `closure color` value is a [`ClosureValue`]: emission, sigma_a and
//! diffuse (three floats each) and up to `MAX_LOBES` phase lobes (sigma_s,
//! a phase kind and two phase parameters, `g` and `param`). Most
//! closure expressions of real shaders (`henyey_greenstein(g) * sigma_s +
//! absorption() * sigma_a + emission() * Le`) have a *shape* known at
//! compile time: the number of lobes is fixed by the expression tree, and
//! with at most one lobe no run-time lobe merging (which depends on `g`
//! equality) can happen. Such an expression is lowered to a [`Shape`]: one
//! SSA value per coefficient (emission[3], sigma_a[3], diffuse[3]) and, for
//! a present lobe, its sigma_s[3], kind (an `i32` value, a constant unless a
//! `select` picks between two kinds), `g` and `param`. Emitted shape
//! expressions live in
//! Cranelift variables ([`ShapeVars`]), so a use in another block reads a
//! defined value, as for triples.
//!
//! What has a shape ([`static_lobes`]): closure primitives (0 lobes for
//! `emission absorption diffuse transparent`, 1 for `henyey_greenstein
//! isotropic anisotropic_vdf rayleigh draine fournier_forand medium_vdf`),
//! the null-closure literal (0), `c * w` of a shape, `a +
//! b` of two shapes with at most one lobe between them, and `cond ? a : b`
//! of two shapes with the same lobe count. Everything else (closure locals,
//! loads of `Ci`, arguments, struct fields, array elements, call results,
//! sums with two lobes) is a closure in memory and takes the general path:
//! the shape operand is written to a stack slot ([`Lower::materialize`])
//! and the shims (`nimbus_closure_scale`/`_add`, which call
//! `ClosureValue`'s methods) do the work.
//!
//! The lowering of closure expressions (shape arithmetic, the general
//! path, the memory layout of a shape store) is in `closures`.
//!
//! Types and a pure analysis of the IR: imports nothing of `lower/`.

use cranelift_codegen::ir::Value;
use cranelift_frontend::Variable;
use nimbus_lang::ir::{ClosureKind, Expression, Function, Handle, Literal};
use nimbus_lang::types::Type;

/// A closure value of known shape: SSA values for its coefficients.
#[derive(Copy, Clone, Debug)]
pub(super) struct Shape {
    pub emission: [Value; 3],
    pub sigma_a: [Value; 3],
    pub diffuse: [Value; 3],
    /// The one lobe.
    pub lobe: Option<ShapeLobe>,
}

/// The lobe of a [`Shape`]: sigma_s, the phase kind (`i32`) and the two
/// phase parameters.
#[derive(Copy, Clone, Debug)]
pub(super) struct ShapeLobe {
    pub sigma_s: [Value; 3],
    pub kind: Value,
    pub g: Value,
    pub param: Value,
}

impl Shape {
    pub(super) fn lobes(&self) -> u8 {
        self.lobe.is_some() as u8
    }

    /// Every float of the value that can be non-zero (the statically
    /// absent lobes are zero), in the order the non-finite count reads
    /// them.
    pub fn floats(&self) -> Vec<Value> {
        let mut v = Vec::with_capacity(14);
        v.extend(self.emission);
        v.extend(self.sigma_a);
        v.extend(self.diffuse);
        if let Some(l) = self.lobe {
            v.extend(l.sigma_s);
            v.push(l.g);
            v.push(l.param);
        }
        v
    }
}

/// A coerced argument of a closure primitive.
#[derive(Copy, Clone, Debug)]
pub(super) enum PrimArg {
    Float(Value),
    Triple([Value; 3]),
}

/// The variables of an emitted shape expression.
#[derive(Copy, Clone, Debug)]
pub(super) struct ShapeVars {
    pub coeffs: [Variable; 9],
    /// sigma_s[3], kind, g, param.
    pub lobe: Option<[Variable; 6]>,
}

/// For each expression of `f`: its number of lobes if it is a closure of
/// static shape (see the module docs), else `None`. Operands come earlier
/// in the arena, so one forward pass suffices; an out-of-order operand
/// (invalid IR, rejected later) just has no shape.
pub(super) fn static_lobes(f: &Function) -> Vec<Option<u8>> {
    let mut out: Vec<Option<u8>> = Vec::with_capacity(f.expressions.len());
    for (h, e) in f.expressions.iter() {
        let get = |o: &Handle<Expression>, out: &Vec<Option<u8>>| -> Option<u8> {
            if *o < h { out.get(o.index()).copied().flatten() } else { None }
        };
        let closure_ty = f.expr_types.get(h.index()) == Some(&Type::CLOSURE);
        let s = match e {
            _ if !closure_ty => None,
            Expression::Closure { kind, .. } => Some(match kind {
                ClosureKind::Emission
                | ClosureKind::Absorption
                | ClosureKind::Diffuse
                | ClosureKind::Transparent => 0,
                ClosureKind::HenyeyGreenstein
                | ClosureKind::Isotropic
                | ClosureKind::AnisotropicVdf
                | ClosureKind::Rayleigh
                | ClosureKind::Draine
                | ClosureKind::FournierForand
                | ClosureKind::MediumVdf => 1,
            }),
            Expression::Literal(Literal::NullClosure) => Some(0),
            Expression::ClosureMul { closure, .. } => get(closure, &out),
            Expression::ClosureAdd { left, right } => match (get(left, &out), get(right, &out)) {
                (Some(a), Some(b)) if a + b <= 1 => Some(a + b),
                _ => None,
            },
            Expression::Select { accept, reject, .. } => match (get(accept, &out), get(reject, &out)) {
                (Some(a), Some(b)) if a == b => Some(a),
                _ => None,
            },
            _ => None,
        };
        out.push(s);
    }
    out
}
