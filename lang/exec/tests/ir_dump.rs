//! Golden tests of the IR text dump. The expected text lives in
//! `tests/ir_dump/<name>.txt`; run with `NIMBUS_BLESS=1` to rewrite them,
//! then review the diff.

use crate::support::golden;

use crate::support::interp::*;
use nimbus_lang_front::ir::{
    BinaryOp, ClosureKind, Global, Literal, Metadata, Module, StructDef, StructFieldDef, UnaryOp,
};
use nimbus_lang_front::types::{BaseType, StructId, Type};

fn check_golden(name: &str, module: &Module) {
    nimbus_lang_front::validate::validate(module).unwrap_or_else(|e| panic!("{name}: invalid IR {e:#?}"));
    let text = nimbus_lang_front::dump::dump_module(module);
    // The dump is a pure function of the module.
    assert_eq!(text, nimbus_lang_front::dump::dump_module(&module.clone()));
    golden::assert_golden(&format!("tests/ir_dump/{name}.txt"), &text);
}

#[test]
fn params_defaults_and_arithmetic() {
    let mut b = FnBuilder::shader("divmod");
    let a = b.arg("a", Type::INT, false);
    b.f.arguments[a as usize].default_value = Some(Literal::Int(7));
    b.f.arguments[a as usize].metadata.push(Metadata {
        name: "help".into(),
        ty: Type::STRING,
        value: Literal::String("dividend".into()),
    });
    let d = b.arg("d", Type::INT, false);
    let q = b.arg("q", Type::FLOAT, true);
    let (pa, pd, pq) = (b.arg_ptr(a), b.arg_ptr(d), b.arg_ptr(q));
    let seven = b.int(7);
    b.default_of(a, |b| b.store(pa, seven));
    b.default_of(d, |b| {
        let av = b.load(pa);
        let two = b.int(2);
        let v = b.bin(BinaryOp::Sub, av, two);
        b.store(pd, v);
    });
    let av = b.load(pa);
    let dv = b.load(pd);
    let div = b.bin(BinaryOp::Div, av, dv);
    let f = b.convert(div, Type::FLOAT);
    let n = b.un(UnaryOp::Negate, f);
    b.store(pq, n);
    check_golden("params_defaults_and_arithmetic", &module_of(vec![b.finish()]));
}

#[test]
fn loops_and_control_flow() {
    let mut b = FnBuilder::shader("loops");
    let sum = b.arg("sum", Type::INT, true);
    let i = b.local("i", Type::INT);
    let (pi, ps) = (b.local_ptr(i), b.arg_ptr(sum));
    let zero = b.int(0);
    let one = b.int(1);
    let ten = b.int(10);
    b.store(pi, zero);
    b.loop_(
        |b| {
            let iv = b.load(pi);
            let lt = b.bin(BinaryOp::Lt, iv, ten);
            let not = b.un(UnaryOp::Not, lt);
            b.if_(not, |b| b.brk(), |_| {});
            let odd = b.bin(BinaryOp::BitAnd, iv, one);
            b.if_(
                odd,
                |b| b.cont(),
                |b| {
                    let s = b.load(ps);
                    let s2 = b.bin(BinaryOp::Add, s, iv);
                    b.store(ps, s2);
                },
            );
        },
        |b| {
            let iv = b.load(pi);
            let inc = b.bin(BinaryOp::Add, iv, one);
            b.store(pi, inc);
            None
        },
    );
    b.ret(None);
    check_golden("loops_and_control_flow", &module_of(vec![b.finish()]));
}

#[test]
fn structs_calls_and_closures() {
    let sty = Type::scalar(BaseType::Struct(StructId(0)));
    let mut f = FnBuilder::user("scale", Type::COLOR);
    let m = f.arg("m", sty, false);
    let out_w = f.arg("w", Type::FLOAT, true);
    let pm = f.arg_ptr(m);
    let mv = f.load(pm);
    let tint = f.field(mv, 1, Type::COLOR, false);
    let w = f.field(mv, 0, Type::FLOAT, false);
    let pw = f.arg_ptr(out_w);
    f.store(pw, w);
    f.ret(Some(tint));
    let scale = f.finish();

    let mut b = FnBuilder::shader("smoke");
    let arr = b.arg("ramp", Type::array_of(BaseType::Float, 2), false);
    let medium = b.local("medium", sty);
    let weight = b.local("weight", Type::FLOAT);
    let pmed = b.local_ptr(medium);
    let pramp = b.arg_ptr(arr);
    let idx = b.int(1);
    let elem = b.index(pramp, idx, Type::FLOAT, true);
    let d = b.load(elem);
    let pfield = b.field(pmed, 0, Type::FLOAT, true);
    b.store(pfield, d);
    let tint = b.triple([0.5, 0.25, 1.0], Type::COLOR);
    let pt = b.field(pmed, 1, Type::COLOR, true);
    b.store(pt, tint);
    let mv = b.load(pmed);
    let pweight = b.local_ptr(weight);
    let c = b.call(nimbus_lang_front::ir::Handle::from_index(0), &[mv, pweight], Some(Type::COLOR)).unwrap();
    let g = b.float(0.2);
    let hg = b.closure(ClosureKind::HenyeyGreenstein, &[g]);
    let scat = b.closure_mul(hg, c);
    let ab = b.closure(ClosureKind::Absorption, &[]);
    let wv = b.load(pweight);
    let abw = b.closure_mul(ab, wv);
    let sum = b.closure_add(scat, abw);
    let ci = b.global(Global::Ci);
    b.store(ci, sum);
    let mut module = module_of(vec![scale, b.finish()]);
    module.structs.push(StructDef {
        name: "Medium".into(),
        fields: vec![
            StructFieldDef { name: "density".into(), ty: Type::FLOAT },
            StructFieldDef { name: "tint".into(), ty: Type::COLOR },
        ],
        span: Default::default(),
    });
    check_golden("structs_calls_and_closures", &module);
    // And it means what it says.
    let ramp = nimbus_lang_exec::interp::Value::Aggregate(vec![
        nimbus_lang_exec::interp::Value::Float(1.0),
        nimbus_lang_exec::interp::Value::Float(4.0),
    ]);
    let inputs = nimbus_lang_exec::interp::ShaderInputs::defaults().with(&module, "ramp", ramp).unwrap();
    let r = run(&module, &inputs);
    assert_eq!(r.ci.sigma_a, [4.0; 3]);
    assert_eq!(r.ci.sigma_s(), [0.5, 0.25, 1.0]);
}
