//! Derivatives (`nimbus_lang::deriv`) through the reference interpreter
//! and the JIT at both opt levels (`common::Both`): every expression of a
//! battery, differentiated along x, y and z, agrees bit for bit at a grid
//! of points and ray differentials. (That the derivatives are right is
//! `lang/tests/derivatives.rs`: finite differences.)

use crate::common;

use nimbus_jit::ShaderGlobals;
use nimbus_lang::ir::Module;
use nimbus_lang::parser::{FrontEndOptions, parse_str};

fn front_end(text: &str) -> Module {
    let mut sm = nimbus_lang::span::SourceMap::default();
    let opts = FrontEndOptions {
        include_paths: vec![common::lib_dir()],
        implicit_includes: vec!["stdosl.h".into()],
        ..FrontEndOptions::default()
    };
    let (unit, diags) = parse_str(&mut sm, "t.osl", text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("parse failed: {diags:?}"));
    let (module, diags) = nimbus_lang::check::check(&unit);
    module.unwrap_or_else(|| panic!("check failed: {diags:?}\n{text}"))
}

const EXPRS: &[&str] = &[
    "P[0] * P[1] + sin(P[2]) / (1 + P[0] * P[0])",
    "sqrt(dot(P, P)) + length(P - point(1, 2, 3)) + pow(abs(P[0]) + 1, P[1])",
    "atan2(P[1], P[0]) + exp(0.5 * P[2]) + log(P[0] + 3) + inversesqrt(P[1] * P[1] + 1)",
    "smoothstep(0, 2, P[0]) + clamp(P[2] * 0.3, 0, 1) + mix(P[0], P[1], 0.3 * P[2]) + min(P[0], P[1])",
    "noise(P * 3) + snoise(P * 1.7) + noise(P, P[0]) + noise(P[1] * 2) + noise(P[0], P[2])",
    "noise(\"perlin\", P * 2) + pnoise(P * 2, point(4)) + psnoise(P * 2, P[1], point(3), 5)",
    "noise(\"simplex\", P * 1.3) + noise(\"usimplex\", P[0], P[1]) + cellnoise(P)",
    "luminance(color(noise(P * 2)) * color(0.2, 0.7, 0.1)) + length(normalize(P) * P[0])",
    "P[0] > 0.5 ? P[1] * P[1] : -P[2]",
];

#[test]
fn derivatives_agree_in_the_interpreter_and_the_jit() {
    let mut grid = Vec::new();
    for &x in &[-2.75f32, -0.6, 0.3, 1.5] {
        for &y in &[-0.5f32, 0.7] {
            for &z in &[-1.25f32, 0.45] {
                let w = 0.01 * (1.0 + x.abs());
                grid.push(ShaderGlobals {
                    P: [x, y, z],
                    dPdx: [w, 0.1 * w, 0.0],
                    dPdy: [-0.2 * w, w, 0.3 * w],
                    dPdz: [0.0, 0.5 * w, w],
                    ..ShaderGlobals::default()
                });
            }
        }
    }
    for e in EXPRS {
        let text = format!(
            "shader t(float k = 1, output float v = 0, output float dx = 0, output float dy = 0,
                      output float dz = 0, output vector fw = 0, output float a = 0) {{
                point Q = P * k;
                float s = 0;
                for (int i = 0; i < 3; i++) s += noise(Q * (i + 1)) / (i + 1);
                float e = ({e}) + s;
                v = e; dx = Dx(e); dy = Dy(e); dz = Dz(e);
                fw = filterwidth(Q) + calculatenormal(Q);
                a = area(Q);
            }}"
        );
        let m = front_end(&text);
        let both = common::Both::new(&m);
        for g in &grid {
            both.check(g, &vec![None; 7], 100_000);
        }
    }
}
