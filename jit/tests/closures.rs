//! Closure lowering: the static-shape fast path (inline arithmetic, no
//! shim) and the general path (closures in memory, run-time lobe merges)
//! against the reference interpreter, bit for bit (`common::run_both`
//! compares outputs, `Ci` and counters at both opt levels), on ordinary
//! and edge weights (NaN, infinities, negative and signed-zero values) and
//! edge anisotropies.

use crate::common::*;
use nimbus_jit::{CompiledShader, ShaderGlobals};
use nimbus_lang::ir::{Literal, Module};

fn compiled(m: &Module) -> CompiledShader {
    compile(m, nimbus_jit::OptLevel::Speed)
}

fn volume(params: &str, body: &str) -> Module {
    let text = format!("#include \"stdosl.h\"\nvolume t({params}, output color o = 0) {{\n{body}\n}}\n");
    front_end("t.osl", &text)
}

const WEIGHTS: &[f32] = &[0.5, 2.0, 0.0, -0.0, -1.5, f32::INFINITY, f32::NEG_INFINITY, f32::NAN];
const GS: &[f32] = &[0.0, -0.0, 0.3, 0.999, 0.9995, -2.0, f32::INFINITY, f32::NAN];

/// Runs `m` (params `a`, `b` floats, `w` a color) over the edge values and
/// the grid of `g`s: every result must match the interpreter.
fn agree(m: &Module) {
    let both = Both::new(m);
    for (i, &w) in WEIGHTS.iter().enumerate() {
        for (j, &g) in GS.iter().enumerate() {
            let a = g;
            // Half the cases with `b == a` (lobes with equal g merge), half
            // with another value.
            let b = if (i + j) % 2 == 0 { a } else { GS[(j + 3) % GS.len()] };
            let params =
                [Some(Literal::Float(a)), Some(Literal::Float(b)), Some(Literal::Triple([w, 1.0, -w]))];
            let gl = ShaderGlobals { P: [w, 0.5, -0.25], u: 0.25 * i as f32, ..ShaderGlobals::default() };
            both.check(&gl, &params, 1000);
        }
    }
}

const PARAMS: &str = "float a = 0, float b = 0, color w = 1";

#[test]
fn static_shapes_need_no_closure_shim_and_are_exact() {
    for body in [
        "Ci = henyey_greenstein(a) * w + absorption() * (w * 2) + emission() * b;",
        "Ci = emission();",
        "Ci = absorption() * a;",
        "Ci = isotropic() * w + diffuse(N) * b;",
        "Ci = anisotropic_vdf(w, color(a, b, 1), a) * 0.5;",
        "Ci = (emission() + absorption()) * w * b;",
        "Ci = u > 0.3 ? henyey_greenstein(a) * w : henyey_greenstein(b) * 2;",
        "Ci = (u > 0.3 ? emission() : absorption()) * w;",
        "Ci = 0; o = w;",
        "Ci = emission() * w; Ci = absorption() * a;",
        // A closure in memory plus a lobe-free shape needs no merge either.
        "Ci = henyey_greenstein(a) * w; Ci += emission() * b; Ci += absorption();",
        // A select of different shapes goes through memory, without a shim.
        "Ci = u > 0.3 ? henyey_greenstein(a) * w : emission() * b;",
        // Cycles' and MaterialX's volume closures (issue 17), with
        // parameters in and out of range (`agree` tries edge values).
        "Ci = rayleigh() * w + absorption() * a;",
        "Ci = draine(a, b) * w + emission() * b;",
        "Ci = fournier_forand(a, b * 4) * w;",
        "Ci = medium_vdf(w, a, color(b, 0.5, 2), a, 1.5, 0) + transparent();",
        "Ci = u > 0.3 ? draine(a, b) * w : fournier_forand(b, a + 1) * 2;",
        "Ci = (u > 0.3 ? rayleigh() : henyey_greenstein(a)) * w + transparent() * b;",
    ] {
        let m = volume(PARAMS, body);
        assert_eq!(compiled(&m).closure_shim_calls(), 0, "`{body}` calls a closure shim");
        agree(&m);
    }
}

/// Two lobes merge when their `g` are equal at run time (`agree` gives
/// `a == b` for half the cases), closures in memory (locals, `Ci` loads,
/// `Ci +=`), sums whose lobes overflow `MAX_LOBES`, and selects of
/// different shapes: all take the general path and must still match.
#[test]
fn general_path_matches_the_interpreter() {
    for body in [
        "Ci = henyey_greenstein(a) * w + henyey_greenstein(b) * 2;",
        "Ci = henyey_greenstein(a) * w; Ci += henyey_greenstein(b) * w;",
        "Ci += emission() * b; Ci = Ci * w;",
        "closure color c = emission() * w; c = c + henyey_greenstein(a); c += absorption() * b; Ci = c * 0.5;",
        "closure color c = henyey_greenstein(a); if (u > 0.3) c = c + henyey_greenstein(b); Ci = c * w + c;",
        "for (int i = 0; i < 6; i++) Ci += henyey_greenstein(a + 0.1 * i) * w;",
        "Ci = anisotropic_vdf(w, color(2), a) + henyey_greenstein(b) * w + isotropic();",
        "closure color cs[2]; cs[0] = emission() * w; cs[1] = henyey_greenstein(a); Ci = cs[int(u * 4)] + cs[0];",
        // Lobes merge only with the same phase function and parameters.
        "Ci = draine(a, b) * w + draine(b, a) + henyey_greenstein(a) + rayleigh() + fournier_forand(a, 1.2);",
        "Ci = (1 - b) * henyey_greenstein(a) + b * draine(a, 250);",
        "for (int i = 0; i < 5; i++) Ci += fournier_forand(0.1 * i, 1.1 + a) * w + rayleigh();",
    ] {
        let m = volume(PARAMS, body);
        agree(&m);
        // Every one of these needs a run-time merge or a closure in memory.
        assert!(compiled(&m).closure_shim_calls() > 0, "`{body}` took no general path");
    }
}

#[test]
fn closures_through_user_functions() {
    let text = "#include \"stdosl.h\"\n\
        closure color medium(color s, float g) { return henyey_greenstein(g) * s + absorption() * 0.1; }\n\
        void add_glow(output closure color c, color e) { c += emission() * e; }\n\
        volume t(float a = 0, float b = 0, color w = 1, output color o = 0) {\n\
          closure color m = medium(w, a);\n\
          add_glow(m, color(b));\n\
          Ci = m;\n\
          o = w;\n\
        }\n";
    agree(&front_end("t.osl", text));
}

/// The goal of the fast path: the shader library and its groups build
/// their closures without one closure shim call.
#[test]
fn library_shaders_and_groups_call_no_closure_shim() {
    let mut all = library_modules();
    all.extend(library_groups());
    assert!(all.iter().any(|(n, _)| n.starts_with("group:")));
    for (name, m) in &all {
        let s = compiled(m);
        eprintln!("{name}: shim calls {:?}", s.shim_calls());
        assert_eq!(s.closure_shim_calls(), 0, "{name} calls closure shims: {:?}", s.shim_calls());
    }
    // And the groups agree with the interpreter (the shaders alone are
    // covered by `source_diff`).
    for (name, m) in all.iter().filter(|(n, _)| n.starts_with("group:")) {
        let both = Both::new(m);
        let n = m.shader.map(|h| m.functions[h].arguments.len()).unwrap_or(0);
        for k in 0..40 {
            let t = k as f32 * 0.37;
            let g = ShaderGlobals {
                P: [t.sin() * 3.0, t.cos() * 2.0, t - 7.0],
                time: (k % 3) as f32 * 0.5,
                u: (k % 5) as f32 * 0.25,
                ..ShaderGlobals::default()
            };
            both.check(&g, &vec![None; n], 10_000);
        }
        eprintln!("{name}: agrees");
    }
}

/// The ABI promises that the shader sets `Ci` on entry, so a caller may
/// pass any bytes: whether the prologue clears `Ci` or the first store
/// overwrites all of it, the result must be the interpreter's, every word
/// (lobes past `lobe_count` zero), on every path out: normal, early
/// return, budget stop before the store, a store on one branch only.
#[test]
fn ci_is_fully_written_whatever_the_caller_left_in_it() {
    use nimbus_jit::ExecContext;
    use nimbus_lang::closure::ClosureValue;
    for body in [
        "o = w;",
        "Ci = emission() * w;",
        "Ci = henyey_greenstein(a) * w + absorption() * b; o = w;",
        "o = w; Ci = henyey_greenstein(a) * w + henyey_greenstein(b);",
        "if (u > 0.5) return; Ci = emission() * w;",
        "if (u > 0.5) Ci = absorption() * w; o = w;",
        "while (u > 0.5) { o += w; } Ci = emission() * w;",
        "Ci = emission() * w; while (u > 0.5) { o += w; } Ci += absorption();",
        "Ci = isotropic() * a; Ci = Ci * w;",
    ] {
        let m = volume(PARAMS, body);
        let both = Both::new(&m);
        for u in [0.25f32, 0.75] {
            let gl = ShaderGlobals { u, ..ShaderGlobals::default() };
            let params = [
                Some(Literal::Float(0.3)),
                Some(Literal::Float(2.0)),
                Some(Literal::Triple([1.0, -2.0, 0.5])),
            ];
            // Interpreter and JIT agree, from a clean `Ci` (`run`).
            let want = both.check(&gl, &params, 100);
            for s in &both.shaders {
                // The same call with `Ci` full of garbage (a NaN pattern,
                // so a left-over word would also change the counts).
                let lay = s.layout();
                let mut block = vec![0u32; (lay.params_size as usize).div_ceil(4)];
                let mut enc = Vec::new();
                for (i, (a, p)) in lay.args.iter().zip(&params).enumerate() {
                    enc.clear();
                    s.encode(a.ty, p.as_ref().unwrap(), &mut enc).unwrap();
                    let bytes: &mut [u8] = bytemuck_bytes(&mut block);
                    bytes[a.offset as usize..][..enc.len()].copy_from_slice(&enc);
                    bytes[i] = 1;
                }
                let mut out = vec![0u32; (lay.out_size as usize).div_ceil(4).max(1)];
                let mut ci = ClosureValue::NULL;
                // SAFETY: ClosureValue is plain old data of 4-byte words.
                unsafe {
                    std::ptr::write_bytes(
                        &mut ci as *mut ClosureValue as *mut u8,
                        0xff,
                        size_of::<ClosureValue>(),
                    )
                };
                let mut ctx = ExecContext::new(100);
                // SAFETY: buffers of the layout's sizes, 4-byte aligned.
                unsafe {
                    (s.function())(
                        &gl,
                        block.as_ptr() as *const u8,
                        out.as_mut_ptr() as *mut u8,
                        &mut ci,
                        &mut ctx,
                    )
                };
                assert_eq!(format!("{ci:?}"), format!("{:?}", want.ci), "`{body}` at u = {u}");
                assert_eq!(ctx, want.stats, "`{body}` at u = {u}: counters");
            }
        }
    }
}

fn bytemuck_bytes(v: &mut [u32]) -> &mut [u8] {
    // SAFETY: any u32 buffer is a valid byte buffer of 4x the length.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut u8, v.len() * 4) }
}
