//! Specialization: shader parameters become constants (a layer's instance
//! values).
//!
//! For each `(name, value)`, the parameter's default block is replaced by a
//! single store of the literal into the parameter (so the value is there
//! however the parameter is read), its `default_value` becomes the literal,
//! and every read of the parameter folds to the literal — provided nothing
//! but that store writes the parameter. Reads are loads of the parameter
//! or of constant elements of it (`p[1]`, `c.r`, struct fields); a read
//! through a dynamic index keeps reading the storage, which holds the same
//! value.
//!
//! - An **output** parameter is handled like any other: the instance value
//!   is its initial value. When the shader body writes the output, its
//!   reads are not folded (they must see the writes) and the store of the
//!   initial value stays; the output's final value is whatever the body
//!   leaves, exactly as when the value is passed at run time.
//! - An **unsized array** parameter (`float k[] = {...}`) has, in a checked
//!   module, the length of its default: the checker has already folded
//!   `arraylength` and bounded loops with it. A value of that length
//!   specializes as usual; a value of another length is an error asking for
//!   the shader to be checked again with that length (an IR rewrite cannot
//!   re-derive what the checker computed from the length).
//!
//! After specialization the parameter is a constant of the module: a run
//! must not pass a value for it (`ShaderInputs` would skip the default
//! block but folded reads would still see the literal).

use super::walk::{pointer_root, visit_function};
use nimbus_lang_exec::interp::Value;
use nimbus_lang_front::ir::{Block, Expression, Function, Literal, Module, Statement};

/// The constant element path of pointer `h` down to `Argument(i)`:
/// `Some((i, path))` for a chain of `AccessIndex` only.
fn constant_path(func: &Function, h: super::walk::H) -> Option<(u32, Vec<u32>)> {
    let mut path = Vec::new();
    let mut cur = h;
    loop {
        match &func.expressions[cur] {
            Expression::Argument(i) => {
                path.reverse();
                return Some((*i, path));
            }
            Expression::AccessIndex { base, index } if *base < cur => {
                path.push(*index);
                cur = *base;
            }
            _ => return None,
        }
    }
}

fn literal_at(lit: &Literal, path: &[u32]) -> Option<Literal> {
    let Some((&first, rest)) = path.split_first() else { return Some(lit.clone()) };
    match lit {
        Literal::Aggregate(items) => literal_at(items.get(first as usize)?, rest),
        Literal::Triple(t) if rest.is_empty() => t.get(first as usize).map(|x| Literal::Float(*x)),
        _ => None,
    }
}

fn argument_root(func: &Function, h: super::walk::H) -> Option<u32> {
    match func.expressions[pointer_root(func, h)?] {
        Expression::Argument(i) => Some(i),
        _ => None,
    }
}

/// True if argument `i` of a builtin call with signature `sig` is an `out`
/// parameter.
fn is_out_param(func: nimbus_lang_front::builtins::BuiltinRef, i: usize) -> bool {
    let params = func.signature().params;
    let word = params.get(i.min(params.len().saturating_sub(1))).copied().unwrap_or("");
    word.starts_with("out ")
}

/// Turns the named shader parameters into constants (see the module docs).
/// Fails, changing nothing, if the module is invalid or has no shader, a
/// name is not a parameter or is given twice, or a value does not fit the
/// parameter's type.
pub fn specialize(module: &mut Module, values: &[(String, Literal)]) -> Result<(), String> {
    if let Err(errors) = nimbus_lang_front::validate::validate(module) {
        return Err(format!("specialize: the module is not valid IR: {}", errors[0]));
    }
    let sh = module.shader.ok_or_else(|| "specialize: the module has no shader".to_string())?;
    let func = &module.functions[sh];
    let mut indices = Vec::with_capacity(values.len());
    for (name, lit) in values {
        let i = func
            .arguments
            .iter()
            .position(|a| &a.name == name)
            .ok_or_else(|| format!("specialize: shader `{}` has no parameter `{name}`", func.name))?;
        if indices.contains(&i) {
            return Err(format!("specialize: parameter `{name}` of shader `{}` is given twice", func.name));
        }
        let arg = &func.arguments[i];
        let v = Value::from_literal(lit);
        if !v.fits(module, arg.ty, false) {
            if arg.unsized_array
                && let (Literal::Aggregate(items), true) = (lit, v.fits(module, arg.ty, true))
            {
                return Err(format!(
                    "specialize: parameter `{name}` of shader `{}` is an unsized array checked with {} \
                     elements; a value of {} elements needs the shader checked again with that length",
                    func.name,
                    arg.ty.array.unwrap_or(0),
                    items.len()
                ));
            }
            return Err(format!(
                "specialize: the value {lit:?} does not fit parameter `{name}` of shader `{}` (type {})",
                func.name, arg.ty
            ));
        }
        indices.push(i);
    }

    let func = &mut module.functions[sh];
    for (&i, (_, lit)) in indices.iter().zip(values) {
        let arg = &func.arguments[i];
        let (ty, span) = (arg.ty, arg.span);
        let ptr = func.add_expr(Expression::Argument(i as u32), ty, span);
        let val = func.add_expr(Expression::Literal(lit.clone()), ty, span);
        let mut block = Block::new();
        block.push(Statement::Store { pointer: ptr, value: val }, span);
        let arg = &mut func.arguments[i];
        arg.default = Some(block);
        arg.default_value = Some(lit.clone());
    }

    // Which specialized parameters are written by anything but their own
    // default store.
    let mut written = vec![false; func.arguments.len()];
    {
        let f: &Function = func;
        let default_stores: Vec<Option<super::walk::H>> = f
            .arguments
            .iter()
            .map(|a| match a.default.as_ref().and_then(|d| d.stmts.first()) {
                Some(Statement::Store { pointer, .. }) => Some(*pointer),
                _ => None,
            })
            .collect();
        visit_function(f, &mut |s| match s {
            Statement::Store { pointer, .. } => {
                if let Some(i) = argument_root(f, *pointer)
                    && default_stores.get(i as usize) != Some(&Some(*pointer))
                {
                    written[i as usize] = true;
                }
            }
            Statement::Call { arguments, .. } => {
                for a in arguments {
                    if let Some(i) = argument_root(f, *a) {
                        written[i as usize] = true;
                    }
                }
            }
            Statement::CallBuiltin { func: b, arguments, .. } => {
                for (k, a) in arguments.iter().enumerate() {
                    if is_out_param(*b, k)
                        && let Some(i) = argument_root(f, *a)
                    {
                        written[i as usize] = true;
                    }
                }
            }
            _ => {}
        });
    }
    let foldable: Vec<Option<&Literal>> = (0..func.arguments.len())
        .map(|i| match indices.iter().position(|&j| j == i) {
            Some(k) if !written[i] => Some(&values[k].1),
            _ => None,
        })
        .collect();
    let mut replacements = Vec::new();
    for (h, e) in func.expressions.iter() {
        if let Expression::Load { pointer } = e
            && let Some((i, path)) = constant_path(func, *pointer)
            && let Some(Some(lit)) = foldable.get(i as usize)
            && let Some(value) = literal_at(lit, &path)
        {
            replacements.push((h, value));
        }
    }
    for (h, value) in replacements {
        func.expressions[h] = Expression::Literal(value);
    }
    // Folded loads sit in Emit ranges; one clean-up pass takes them out
    // (and removes what became dead), keeping the module valid.
    let mut stats = super::stats::OptStats::default();
    super::dce::eliminate(func, &mut stats);
    debug_assert!(nimbus_lang_front::validate::validate(module).is_ok(), "specialize produced invalid IR");
    Ok(())
}
