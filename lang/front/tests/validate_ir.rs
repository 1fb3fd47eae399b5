//! The IR validator rejects each broken invariant of `ir.rs` with a
//! message that names it, and accepts well-formed IR.

use crate::support::ir_builder::*;
use nimbus_lang_front::ir::{BinaryOp, Expression, Global, Handle, Literal, Module, Range, Statement};
use nimbus_lang_front::types::Type;
use nimbus_lang_front::validate::validate;

/// The validation messages of a module (which must be invalid).
fn errors(m: &Module) -> Vec<String> {
    match validate(m) {
        Ok(()) => panic!("expected invalid IR:\n{}", nimbus_lang_front::dump::dump_module(m)),
        Err(errs) => errs.iter().map(|e| e.to_string()).collect(),
    }
}

fn assert_error(m: &Module, needle: &str) {
    let errs = errors(m);
    assert!(errs.iter().any(|e| e.contains(needle)), "no error containing {needle:?} in {errs:#?}");
}

#[test]
fn well_formed_ir_passes() {
    let mut b = FnBuilder::shader("ok");
    let o = b.arg("o", Type::FLOAT, true);
    let po = b.arg_ptr(o);
    let one = b.float(1.0);
    let x = b.bin(BinaryOp::Add, one, one);
    b.store(po, x);
    assert_eq!(validate(&module_of(vec![b.finish()])), Ok(()));
}

#[test]
fn operands_must_come_before_their_users() {
    let mut b = FnBuilder::shader("order");
    let one = b.float(1.0);
    // %1 refers to %2.
    let later = Handle::from_index(one.index() + 2);
    b.emit(Expression::Binary { op: BinaryOp::Add, left: one, right: later }, Type::FLOAT);
    b.float(2.0);
    assert_error(&module_of(vec![b.finish()]), "is not earlier");
}

#[test]
fn values_must_be_emitted_before_use_and_in_scope() {
    // Never emitted.
    let mut b = FnBuilder::shader("unemitted");
    let o = b.arg("o", Type::FLOAT, true);
    let po = b.arg_ptr(o);
    let one = b.float(1.0);
    let sum = b.raw(Expression::Binary { op: BinaryOp::Add, left: one, right: one }, Type::FLOAT);
    b.store(po, sum);
    assert_error(&module_of(vec![b.finish()]), "used before it is emitted");

    // Emitted inside an `if`, used after it.
    let mut b = FnBuilder::shader("scope");
    let o = b.arg("o", Type::FLOAT, true);
    let po = b.arg_ptr(o);
    let one = b.float(1.0);
    let c = b.int(1);
    let mut inner = None;
    b.if_(c, |b| inner = Some(b.bin(BinaryOp::Add, one, one)), |_| {});
    b.store(po, inner.unwrap());
    assert_error(&module_of(vec![b.finish()]), "out of its scope");
}

#[test]
fn emit_never_covers_literals_or_pointers() {
    let mut b = FnBuilder::shader("emit_literal");
    let one = b.float(1.0);
    b.push(Statement::Emit(Range::new_inclusive(one, one)));
    assert_error(&module_of(vec![b.finish()]), "needs no evaluation");
}

#[test]
fn break_and_continue_only_in_loop_bodies() {
    let mut b = FnBuilder::shader("brk");
    b.brk();
    assert_error(&module_of(vec![b.finish()]), "`break` outside of a loop body");

    let mut b = FnBuilder::shader("cont_in_continuing");
    b.loop_(
        |b| b.brk(),
        |b| {
            b.cont();
            None
        },
    );
    assert_error(&module_of(vec![b.finish()]), "`continue` outside of a loop body");
}

#[test]
fn stores_need_writable_pointers_of_the_right_type() {
    let mut b = FnBuilder::shader("store_p");
    let p = b.global(Global::P);
    let v = b.triple([0.0; 3], Type::POINT);
    b.store(p, v);
    assert_error(&module_of(vec![b.finish()]), "read-only global `P`");

    let mut b = FnBuilder::shader("store_type");
    let o = b.arg("o", Type::FLOAT, true);
    let po = b.arg_ptr(o);
    let i = b.int(3);
    b.store(po, i);
    assert_error(&module_of(vec![b.finish()]), "store of a int into a float");

    let mut b = FnBuilder::shader("store_value");
    let one = b.float(1.0);
    let two = b.float(2.0);
    b.store(one, two);
    assert_error(&module_of(vec![b.finish()]), "must be a pointer here");
}

#[test]
fn operand_types_and_pointer_value_rules() {
    let mut b = FnBuilder::shader("mixed");
    let i = b.int(1);
    let f = b.float(1.0);
    b.emit(Expression::Binary { op: BinaryOp::Add, left: i, right: f }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "Add of int and float");

    let mut b = FnBuilder::shader("ptr_as_value");
    let l = b.local("x", Type::FLOAT);
    let pl = b.local_ptr(l);
    b.emit(Expression::Binary { op: BinaryOp::Add, left: pl, right: pl }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "must be a value");

    let mut b = FnBuilder::shader("load_value");
    let one = b.float(1.0);
    b.emit(Expression::Load { pointer: one }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "must be a pointer");

    let mut b = FnBuilder::shader("bad_field");
    let c = b.triple([1.0; 3], Type::COLOR);
    b.emit(Expression::AccessIndex { base: c, index: 3 }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "index 3 of a color");

    let mut b = FnBuilder::shader("float_index");
    let c = b.triple([1.0; 3], Type::COLOR);
    let f = b.float(0.0);
    b.emit(Expression::Access { base: c, index: f }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "dynamic index must be an int");

    let mut b = FnBuilder::shader("literal_type");
    b.raw(Expression::Literal(Literal::Int(1)), Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "does not fit type float");
}

#[test]
fn expr_types_must_cover_every_expression() {
    let mut b = FnBuilder::shader("types");
    b.float(1.0);
    let mut m = module_of(vec![b.finish()]);
    let h = m.shader.unwrap();
    m.functions[h].expr_types.clear();
    assert_error(&m, "expr_types has 0 entries for 1 expressions");
}

#[test]
fn calls_check_arity_outputs_results_and_returns() {
    let mut f = FnBuilder::user("f", Type::FLOAT);
    let x = f.arg("x", Type::FLOAT, true);
    let px = f.arg_ptr(x);
    let xv = f.load(px);
    f.ret(Some(xv));
    let callee = f.finish();

    // Output argument given as a value.
    let mut b = FnBuilder::shader("out_value");
    let one = b.float(1.0);
    b.call(Handle::from_index(0), &[one], Some(Type::FLOAT));
    assert_error(&module_of(vec![callee.clone(), b.finish()]), "must be a pointer here");

    // Wrong arity.
    let mut b = FnBuilder::shader("arity");
    b.call(Handle::from_index(0), &[], Some(Type::FLOAT));
    assert_error(&module_of(vec![callee.clone(), b.finish()]), "takes 1 arguments, given 0");

    // A call result used before its call runs.
    let mut b = FnBuilder::shader("early_result");
    let o = b.arg("o", Type::FLOAT, true);
    let po = b.arg_ptr(o);
    let l = b.local("l", Type::FLOAT);
    let pl = b.local_ptr(l);
    let r = b.raw(Expression::CallResult, Type::FLOAT);
    b.store(po, r);
    b.push(Statement::Call { function: Handle::from_index(0), arguments: vec![pl], result: Some(r) });
    assert_error(&module_of(vec![callee.clone(), b.finish()]), "used before its call");

    // Returning the wrong type, and no value from a non-void function.
    let mut f = FnBuilder::user("g", Type::FLOAT);
    let s = f.string("no");
    f.ret(Some(s));
    f.ret(None);
    let b = FnBuilder::shader("main");
    let errs = errors(&module_of(vec![f.finish(), b.finish()]));
    assert!(errs.iter().any(|e| e.contains("returns a string")), "{errs:#?}");
    assert!(errs.iter().any(|e| e.contains("return without a value")), "{errs:#?}");
}

#[test]
fn builtin_calls_match_their_table_signature() {
    use nimbus_lang_front::builtins::{BuiltinRef, lookup};
    let sqrt = BuiltinRef { builtin: lookup("sqrt").unwrap(), overload: 0 };
    // sqrt(T) -> T with T = float: fine.
    let mut b = FnBuilder::shader("ok");
    let x = b.float(4.0);
    b.emit(Expression::Builtin { func: sqrt, args: vec![x] }, Type::FLOAT);
    assert_eq!(validate(&module_of(vec![b.finish()])), Ok(()));
    // A string is no gentype.
    let mut b = FnBuilder::shader("bad_arg");
    let s = b.string("x");
    b.emit(Expression::Builtin { func: sqrt, args: vec![s] }, Type::FLOAT);
    assert_error(&module_of(vec![b.finish()]), "the signature says `T`");
    // The result must be the same T.
    let mut b = FnBuilder::shader("bad_result");
    let x = b.float(4.0);
    b.emit(Expression::Builtin { func: sqrt, args: vec![x] }, Type::COLOR);
    assert_error(&module_of(vec![b.finish()]), "the result is a color");
    // Wrong count, and an overload index out of range.
    let mut b = FnBuilder::shader("bad_count");
    b.emit(Expression::Builtin { func: sqrt, args: vec![] }, Type::FLOAT);
    b.emit(Expression::Builtin { func: BuiltinRef { overload: 99, ..sqrt }, args: vec![] }, Type::FLOAT);
    let errs = errors(&module_of(vec![b.finish()]));
    assert!(errs.iter().any(|e| e.contains("takes 1 arguments, given 0")), "{errs:#?}");
    assert!(errs.iter().any(|e| e.contains("has no overload 99")), "{errs:#?}");
    // sincos has outputs: it must be a CallBuiltin with pointers.
    let sincos = BuiltinRef { builtin: lookup("sincos").unwrap(), overload: 0 };
    let mut b = FnBuilder::shader("sincos_values");
    let x = b.float(1.0);
    b.push(Statement::CallBuiltin { func: sincos, arguments: vec![x, x, x], result: None });
    assert_error(&module_of(vec![b.finish()]), "must be a pointer (output)");
}
