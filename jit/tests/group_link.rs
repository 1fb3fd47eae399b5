//! Linking semantics of shader groups, each case run through the reference
//! interpreter AND the JIT (at both optimisation levels), which must agree
//! bit for bit: value precedence, fields bound by name, `isconnected`,
//! layer-local `return`, unsized arrays, user functions and struct-free
//! merging, repeated instances, and equality with a hand-merged shader.
//!
//! Moved from `lang/tests/group_link.rs` (lang may not dev-depend on the
//! JIT, which comes after it); the shaders the cases link are the
//! transform crate's test data. Needs `nimbus-shaders` as a dev-dependency
//! of `nimbus-jit` (`nimbus_shaders::GROUPS`).

use nimbus_jit::{Jit, JitOptions, OptLevel};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::diagnostics::Diagnostic;
use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::group::{self, FieldInput, LibraryResolver, LinkOptions, LinkedGroup};
use nimbus_lang::interp::{InterpOptions, ShaderInputs, Value, run_shader};
use nimbus_lang::ir::{Literal, Module};
use nimbus_lang::report;
use nimbus_lang::span::SourceMap;

#[path = "../../lang/transform/tests/group_data/shaders.rs"]
mod shaders;
use shaders::SHADERS;

fn library() -> &'static [(&'static str, &'static str)] {
    SHADERS
}

/// Parses and links group text; the source map renders any diagnostics.
fn link_text(text: &str, fields: &[FieldInput]) -> (SourceMap, Result<LinkedGroup, Vec<Diagnostic>>) {
    let mut sm = SourceMap::new();
    let file = sm.add("test.group", text).unwrap();
    let (g, diags) = group::parse(&sm, file);
    let Some(g) = g else { return (sm, Err(diags)) };
    let opts = LinkOptions { fields: fields.to_vec(), optimize: false };
    let mut r = LibraryResolver::new(&mut sm, ".");
    r.library = library();
    let res = group::link(&g, &opts, &mut |req| r.resolve(req));
    (sm, res)
}

fn linked(text: &str, fields: &[FieldInput]) -> LinkedGroup {
    let (sm, res) = link_text(text, fields);
    match res {
        Ok(l) => {
            nimbus_lang::validate::validate(&l.module).expect("linked module is valid IR");
            l
        }
        Err(d) => panic!("link failed:\n{}", report::render(&d, &sm, false)),
    }
}

/// Evaluates the group's module in the interpreter and the JIT (both
/// levels), asserts they agree bit for bit, and returns the outputs and Ci.
fn eval(m: &Module, params: &[Option<Literal>], p: [f32; 3]) -> (Vec<(String, Value)>, ClosureValue) {
    let globals = ShaderGlobals { P: p, ..ShaderGlobals::default() };
    let inputs =
        ShaderInputs { params: params.iter().map(|o| o.as_ref().map(Value::from_literal)).collect() };
    let r = run_shader(m, &inputs, &globals, &InterpOptions::default()).expect("interpreter runs");
    for level in [OptLevel::None, OptLevel::Speed] {
        let c = Jit::compile(m, &JitOptions { opt_level: level, verify: true, ..JitOptions::default() })
            .expect("JIT compiles");
        let j = c.run(&globals, params, 1 << 20).expect("JIT runs");
        let jo: Vec<(String, Value)> =
            j.outputs.iter().map(|(n, l)| (n.clone(), Value::from_literal(l))).collect();
        let bits = |v: &[(String, Value)]| format!("{v:?}");
        assert_eq!(bits(&r.outputs), bits(&jo), "interpreter and JIT ({level:?}) differ");
        assert_eq!(format!("{:?}", r.ci), format!("{:?}", j.ci), "Ci differs ({level:?})");
    }
    (r.outputs, r.ci)
}

fn out_f(outs: &[(String, Value)], name: &str) -> f32 {
    outs.iter()
        .find(|(n, _)| n == name)
        .and_then(|(_, v)| v.as_float())
        .unwrap_or_else(|| panic!("no float `{name}`"))
}
fn out_i(outs: &[(String, Value)], name: &str) -> i32 {
    outs.iter()
        .find(|(n, _)| n == name)
        .and_then(|(_, v)| v.as_int())
        .unwrap_or_else(|| panic!("no int `{name}`"))
}

#[test]
fn connection_beats_instance_value_beats_default() {
    let l = linked(
        "param float x 10 ; shader src up ;\n\
         param float a 99 ; param float b 5 ; shader probe root ;\n\
         connect up.out root.a ;",
        &[],
    );
    assert!(l.field_params.is_empty());
    let names: Vec<&str> = l.outputs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["oa", "ob", "oc"]);
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "oa"), 20.0, "connection wins over the instance value 99");
    assert_eq!(out_f(&o, "ob"), 5.0, "instance value wins over the default 4");
    assert_eq!(out_f(&o, "oc"), 6.0, "the default `b + 1` sees b's instance value");
    assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
    assert!(l.warnings[0].message.contains("instance value of `root.a` is ignored"));
}

#[test]
fn fields_bind_by_name_below_connections_and_are_shared() {
    let fields = [FieldInput::scalar("density"), FieldInput::scalar("temperature")];
    // Both layers read `density`: one group argument serves both; the
    // field beats the instance value 0.25.
    let l = linked(
        "param float density 0.25 ; shader usefield a ;\nshader root2 root ;\nconnect a.o root.in1 ;",
        &fields,
    );
    assert_eq!(l.field_params, ["density"], "temperature is read by nobody");
    let (o, _) = eval(&l.module, &[Some(Literal::Float(0.75))], [0.0; 3]);
    assert_eq!(out_f(&o, "od"), 0.75);
    assert_eq!(out_f(&o, "o1"), 0.75, "layer a read the same field");
    // A connection beats the field.
    let l = linked(
        "param float density 0.25 ; shader usefield a ;\nshader root2 root ;\nconnect a.o root.density ;",
        &fields,
    );
    assert_eq!(l.field_params, ["density"]);
    let (o, _) = eval(&l.module, &[Some(Literal::Float(0.5))], [0.0; 3]);
    assert_eq!(out_f(&o, "od"), 0.5, "root.density takes a.o, which read the field");
    // Without the field, the instance value applies.
    let l = linked(
        "param float density 0.25 ; shader usefield a ;\nshader root2 root ;\nconnect a.o root.density ;",
        &[],
    );
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "od"), 0.25);
}

#[test]
fn field_types_must_be_compatible() {
    // A scalar `density` field does not bind a color parameter; a
    // 3-component field binds color and vector parameters alike.
    let l = linked("shader colfield root ;", &[FieldInput::scalar("density"), FieldInput::vector("vel")]);
    assert_eq!(l.field_params, ["vel"]);
    let (o, _) = eval(&l.module, &[Some(Literal::Triple([1.0, 2.0, 3.0]))], [0.0; 3]);
    assert_eq!(out_f(&o, "o"), 0.5, "default, not the scalar field");
    assert_eq!(out_f(&o, "ov"), 3.0);
    let l = linked("shader colfield root ;", &[FieldInput::vector("density")]);
    assert_eq!(l.field_params, ["density"]);
    let (o, _) = eval(&l.module, &[Some(Literal::Triple([1.0, 2.0, 3.0]))], [0.0; 3]);
    assert_eq!(out_f(&o, "o"), 2.0);
}

#[test]
fn isconnected_folds_and_decides_which_fields_are_read() {
    let l = linked(
        "shader src up ;\nshader ic mid ;\nshader collect root ;\n\
         connect up.out mid.a ;\nconnect mid.ia root.i1 ;\nconnect mid.ib root.i2 ;\n\
         connect mid.io root.i3 ;\nconnect mid.o root.f ;",
        &[],
    );
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_i(&o, "r1"), 1, "mid.a is connected upstream");
    assert_eq!(out_i(&o, "r2"), 0, "mid.b is not connected");
    assert_eq!(out_i(&o, "r3"), 2, "mid.o feeds a downstream layer");
    assert_eq!(out_i(&o, "rf"), 1);
    assert_eq!(out_f(&o, "ff"), 3.0, "src.out = 2, mid.o = a + 1");
    let text = nimbus_lang::dump::dump_module(&l.module);
    assert!(!text.contains("isconnected"), "every isconnected is folded:\n{text}");
    // `cond` reads density only when it is connected: unconnected, the
    // folded branch does not read it, so the field is not bound.
    let l = linked("shader cond root ;", &[FieldInput::scalar("density")]);
    assert!(l.field_params.is_empty(), "{:?}", l.field_params);
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "o"), -1.0);
}

#[test]
fn return_ends_only_its_layer() {
    for (x, want) in [(1.0, 1.0), (-1.0, 2.0)] {
        let l = linked(
            &format!("param float x {x} ; shader early e ;\nshader after root ;\nconnect e.o root.a ;"),
            &[],
        );
        let (o, _) = eval(&l.module, &[], [0.0; 3]);
        assert_eq!(out_f(&o, "oa"), want, "x = {x}");
    }
    // exit() from two nested loops ends the layer, and the next one runs.
    let l = linked(
        "param int stop 4 ; shader loopy a ;\nshader loopy b ;\nshader after root ;\n\
         connect a.o root.a ;\nconnect b.o root.b ;",
        &[],
    );
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "oa"), 42.0);
    assert_eq!(out_f(&o, "ob"), 32.0);
}

#[test]
fn unsized_array_instance_value_with_another_length() {
    let l = linked(
        "param float k[] 1 2 3 4 5 ; shader ramp r ;\nshader after root ;\nconnect r.n root.a ;\nconnect r.s root.b ;",
        &[],
    );
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "oa"), 5.0, "arraylength sees the instance value's length");
    assert_eq!(out_f(&o, "ob"), 1.0 + 4.0 + 9.0 + 16.0 + 25.0);
    // The default length still works in another instance of the same shader.
    let l = linked("shader ramp r ;\nshader after root ;\nconnect r.n root.a ;\nconnect r.s root.b ;", &[]);
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "oa"), 3.0);
    assert_eq!(out_f(&o, "ob"), 1.0 + 4.0 + 9.0);
}

#[test]
fn user_functions_with_the_same_name_stay_apart() {
    let l = linked("shader fa a ;\nshader fb root ;\nconnect a.o root.x ;", &[]);
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "o"), 30.0, "fb's f(fa's f(2)) = (2 + 1) * 10");
    let fs: Vec<&str> = l.module.functions.iter().map(|(_, f)| f.name.as_str()).collect();
    assert_eq!(fs.iter().filter(|n| **n == "f").count(), 2, "{fs:?}");
}

#[test]
fn two_instances_of_one_shader_keep_their_values() {
    let l = linked(
        "param float x 1.5 ; shader src one ;\nparam float x 4 ; shader src two ;\nshader sum2 root ;\n\
         connect one.out root.a ;\nconnect two.out root.b ;",
        &[],
    );
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!(out_f(&o, "s"), 3.0 + 8.0);
    assert_eq!(out_f(&o, "d"), 3.0 - 8.0);
    // One copy of the shader's code per instance, one module resolved.
    let srcs = l.module.functions.iter().count();
    assert_eq!(srcs, 1, "no user functions, only the group function");
}

#[test]
fn group_equals_the_hand_merged_shader_on_a_grid() {
    let l = linked(
        "param float freq 3 ; param vector offset 0.5 0.25 0 ; shader noisy n ;\n\
         param color tint 0.5 0.6 0.7 ; shader shade root ;\nconnect n.d root.density ;",
        &[],
    );
    let (sm, merged) = {
        let mut sm = SourceMap::new();
        let mut r = LibraryResolver::new(&mut sm, ".");
        r.library = library();
        let req = group::ShaderRequest { shader: "merged", array_lengths: &[], span: Default::default() };
        let m = r.resolve(&req).unwrap_or_else(|d| panic!("{d:?}"));
        (sm, m)
    };
    drop(sm);
    let mut nonzero = 0;
    for i in 0..6 {
        for j in 0..6 {
            let p = [i as f32 * 0.37 - 1.0, j as f32 * 0.29 - 0.5, 0.123 * (i + j) as f32];
            let (go, gci) = eval(&l.module, &[], p);
            let (mo, mci) = eval(&merged, &[], p);
            assert_eq!(format!("{go:?}"), format!("{mo:?}"), "outputs at {p:?}");
            assert_eq!(format!("{gci:?}"), format!("{mci:?}"), "Ci at {p:?}");
            nonzero += usize::from(go[0].1.as_triple().is_some_and(|c| c[0] != 0.0));
        }
    }
    assert!(nonzero > 20, "the noise is not trivially zero ({nonzero} of 36)");
}

#[test]
fn library_groups_link_and_agree() {
    for (name, text) in nimbus_shaders::GROUPS {
        let mut sm = SourceMap::new();
        let file = sm.add(*name, *text).unwrap();
        let (g, diags) = group::parse(&sm, file);
        let g = g.unwrap_or_else(|| panic!("{name}:\n{}", report::render(&diags, &sm, false)));
        let fields = [FieldInput::scalar("density"), FieldInput::scalar("heat")];
        let opts = LinkOptions { fields: fields.to_vec(), optimize: false };
        let mut r = LibraryResolver::new(&mut sm, ".");
        let res = group::link(&g, &opts, &mut |req| r.resolve(req));
        let l = res.unwrap_or_else(|d| panic!("{name}:\n{}", report::render(&d, &sm, false)));
        assert!(l.warnings.is_empty(), "{name}: {:?}", l.warnings);
        nimbus_lang::validate::validate(&l.module).unwrap();
        let params: Vec<Option<Literal>> = l.field_params.iter().map(|_| Some(Literal::Float(0.6))).collect();
        let mut lit = false;
        for i in 0..4 {
            let (_, ci) = eval(&l.module, &params, [i as f32 * 0.7, 0.3, -0.2]);
            lit |= ci != ClosureValue::NULL;
        }
        assert!(lit, "{name}: the group produces a closure");
        match *name {
            "fire.group" => assert_eq!(l.field_params, ["density", "heat"]),
            "smoke.group" => assert_eq!(l.field_params, ["density"]),
            "fog_fbm.group" => assert!(l.field_params.is_empty()),
            // upres takes density, pyro the heat (of the grids offered here).
            "pyro.group" => assert_eq!(l.field_params, ["density", "heat"]),
            other => panic!("unexpected library group {other}"),
        }
    }
}

#[test]
fn groups_built_in_code_link_like_text() {
    let g = group::ShaderGroup::new("coded")
        .shader("src", "up")
        .param("x", 10.0)
        .shader("probe", "root")
        .param("a", 99.0)
        .param("b", 5)
        .connect("up.out", "root.a");
    let mut sm = SourceMap::new();
    let mut r = LibraryResolver::new(&mut sm, ".");
    r.library = library();
    let l = group::link(&g, &LinkOptions::default(), &mut |req| r.resolve(req)).expect("links");
    let (o, _) = eval(&l.module, &[], [0.0; 3]);
    assert_eq!((out_f(&o, "oa"), out_f(&o, "ob"), out_f(&o, "oc")), (20.0, 5.0, 6.0));
    // A value before any layer, and a connection to a missing layer, are
    // reported, not dropped.
    let bad = group::ShaderGroup::new("bad").param("x", 1.0).shader("src", "a").connect("a.out", "b.x");
    let d = group::link(&bad, &LinkOptions::default(), &mut |req| r.resolve(req)).unwrap_err();
    let msgs: Vec<&str> = d.iter().map(|d| d.message.as_str()).collect();
    assert!(msgs.contains(&"layer 1 has no shader or no name"), "{msgs:?}");
    assert!(msgs.contains(&"no layer named `b`"), "{msgs:?}");
}

#[test]
fn the_ir_dump_of_a_folded_group_is_smaller_and_means_the_same() {
    let text = "param float freq 3 ; param vector offset 0.5 0.25 0 ; shader noisy n ;\n\
                param float x 2 ; shader src unused ;\n\
                param color tint 0.5 0.6 0.7 ; shader shade root ;\nconnect n.d root.density ;";
    let plain = linked(text, &[]);
    let mut sm = SourceMap::new();
    let file = sm.add("test.group", text).unwrap();
    let g = group::parse(&sm, file).0.unwrap();
    let mut r = LibraryResolver::new(&mut sm, ".");
    r.library = library();
    let opts = LinkOptions { fields: Vec::new(), optimize: true };
    let folded = group::link(&g, &opts, &mut |req| r.resolve(req)).expect("links");
    nimbus_lang::validate::validate(&folded.module).expect("optimized group is valid IR");
    let stats = folded.opt_stats.as_ref().expect("optimizer ran");
    assert!(stats.expressions_after < stats.expressions_before, "{stats:?}");
    let (a, b) =
        (nimbus_lang::dump::dump_module(&plain.module), nimbus_lang::dump::dump_module(&folded.module));
    assert!(b.lines().count() < a.lines().count(), "folded dump is not smaller:\n{b}");
    // The unused layer's code is gone: nothing reads `unused.out`.
    assert!(a.contains("unused."), "{a}");
    assert!(!b.contains("unused."), "the unused layer survived folding:\n{b}");
    for i in 0..5 {
        let p = [i as f32 * 0.41 - 1.0, 0.3, i as f32 * 0.17];
        let (po, pci) = eval(&plain.module, &[], p);
        let (fo, fci) = eval(&folded.module, &[], p);
        assert_eq!(format!("{po:?} {pci:?}"), format!("{fo:?} {fci:?}"), "at {p:?}");
    }
}
