//! Random well-typed programs agree before and after optimization.
//!
//! A seeded generator writes OSL shaders (the idea of
//! `interp_differential.rs`, widened to statements): float, int and color
//! locals, assignments and compound assignments, `if`/`else` on random
//! conditions, `for` loops with literal trip counts (including zero),
//! `while (0)`, early `return`, builtin calls, conditionals, component
//! reads with constant indices (some out of range, so clamps are counted)
//! and dynamic ones, user functions (one with a local read before it is
//! written, one with an output parameter), a `printf`. Operands are literals
//! half of the time, so much of each program folds. Each program runs in
//! the interpreter before and after `optimize` at several globals; outputs,
//! `Ci`, messages and clamp counts must be identical (bit for bit via
//! `Debug`). 400 programs, fixed seed: a failure reproduces exactly.

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;

struct Gen {
    state: u64,
    depth: u32,
    /// While declaring the locals: only globals and literals as leaves.
    no_vars: bool,
}

impl Gen {
    fn next(&mut self) -> u32 {
        self.state = self.state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.state >> 33) as u32
    }
    fn pick(&mut self, n: u32) -> u32 {
        self.next() % n
    }
    fn chance(&mut self, percent: u32) -> bool {
        self.pick(100) < percent
    }

    fn float_lit(&mut self) -> String {
        ["0.0", "1.0", "-0.0", "2.5", "-3.0", "0.5", "1e-3", "7.0"][self.pick(8) as usize].to_string()
    }

    fn fexpr(&mut self) -> String {
        if self.depth > 3 || self.chance(35) {
            return match self.pick(6) {
                0 | 1 => self.float_lit(),
                2 => "u".into(),
                3 => "v".into(),
                _ if self.no_vars => "u".into(),
                4 if self.chance(30) => "g0".into(),
                _ => format!("f{}", self.pick(3)),
            };
        }
        self.depth += 1;
        let e = match self.pick(12) {
            11 => {
                let id = ["(-0.0)", "0.0", "1.0"][self.pick(3) as usize];
                let op = ["+", "-", "*"][self.pick(3) as usize];
                if self.chance(50) {
                    format!("({} {op} {id})", self.fexpr())
                } else {
                    format!("({id} {op} {})", self.fexpr())
                }
            }
            0..=3 => {
                let op = ["+", "-", "*", "/"][self.pick(4) as usize];
                format!("({} {op} {})", self.fexpr(), self.fexpr())
            }
            4 => format!("float({})", self.iexpr()),
            5 => {
                let f = ["sin", "sqrt", "abs", "floor", "exp"][self.pick(5) as usize];
                format!("{f}({})", self.fexpr())
            }
            6 => format!("({} ? {} : {})", self.cond(), self.fexpr(), self.fexpr()),
            7 if !self.no_vars => format!("c{}[{}]", self.pick(2), self.pick(3)),
            7 => "v".into(),
            8 => format!("clamp({}, {}, {})", self.fexpr(), self.float_lit(), "4.0"),
            9 if self.chance(50) => format!("twice({})", self.fexpr()),
            9 => format!("acc({})", self.fexpr()),
            _ => format!("mix({}, {}, {})", self.fexpr(), self.fexpr(), self.float_lit()),
        };
        self.depth -= 1;
        e
    }

    fn iexpr(&mut self) -> String {
        if self.depth > 3 || self.chance(35) {
            return match self.pick(5) {
                0 | 1 => ["0", "1", "-7", "3", "2"][self.pick(5) as usize].to_string(),
                _ if self.no_vars => "2".into(),
                _ => format!("i{}", self.pick(2)),
            };
        }
        self.depth += 1;
        let e = match self.pick(6) {
            0..=2 => {
                let op = ["+", "-", "*", "/", "%"][self.pick(5) as usize];
                format!("({} {op} {})", self.iexpr(), self.iexpr())
            }
            3 => format!("int({})", self.fexpr()),
            4 => self.cond(),
            _ => format!("(!{})", self.iexpr()),
        };
        self.depth -= 1;
        e
    }

    fn cond(&mut self) -> String {
        match self.pick(4) {
            0 => format!("({} < {})", self.fexpr(), self.fexpr()),
            1 => format!("({} == {})", self.iexpr(), self.iexpr()),
            2 => ["1", "0"][self.pick(2) as usize].to_string(),
            _ => format!("({} && {})", self.iexpr(), self.iexpr()),
        }
    }

    fn cexpr(&mut self) -> String {
        match self.pick(4) {
            0 => format!("color({}, {}, {})", self.fexpr(), self.fexpr(), self.fexpr()),
            1 => format!("c{} * {}", self.pick(2), self.fexpr()),
            2 => format!("(c{} + color({}))", self.pick(2), self.float_lit()),
            _ => format!("c{}", self.pick(2)),
        }
    }

    fn stmt(&mut self, out: &mut String, indent: usize, loops: u32) {
        let pad = " ".repeat(indent);
        match self.pick(if self.depth > 2 { 6 } else { 11 }) {
            0 | 1 => {
                let k = self.pick(3);
                let e = self.fexpr();
                out.push_str(&format!("{pad}f{k} = {e};\n"));
            }
            2 => {
                let k = self.pick(3);
                let op = ["+=", "-=", "*="][self.pick(3) as usize];
                let e = self.fexpr();
                out.push_str(&format!("{pad}f{k} {op} {e};\n"));
            }
            3 => {
                let k = self.pick(2);
                let e = self.iexpr();
                out.push_str(&format!("{pad}i{k} = {e};\n"));
            }
            4 => {
                let k = self.pick(2);
                let e = self.cexpr();
                out.push_str(&format!("{pad}c{k} = {e};\n"));
            }
            5 if self.chance(50) => {
                let k = self.pick(2);
                let e = self.fexpr();
                out.push_str(&format!("{pad}c{k}[i{}] = {e};\n", self.pick(2)));
            }
            5 => {
                // The one local declared without a value: its single store
                // may sit in a branch or loop with reads before or after.
                let e = self.fexpr();
                out.push_str(&format!("{pad}g0 = {e};\n"));
            }
            6 | 7 => {
                let c = self.cond();
                out.push_str(&format!("{pad}if ({c}) {{\n"));
                self.depth += 1;
                for _ in 0..1 + self.pick(2) {
                    self.stmt(out, indent + 4, loops);
                }
                if self.chance(50) {
                    out.push_str(&format!("{pad}}} else {{\n"));
                    self.stmt(out, indent + 4, loops);
                }
                self.depth -= 1;
                out.push_str(&format!("{pad}}}\n"));
            }
            8 => {
                let n = self.pick(4);
                let j = format!("j{loops}");
                out.push_str(&format!("{pad}for (int {j} = 0; {j} < {n}; {j}++) {{\n"));
                self.depth += 1;
                for _ in 0..1 + self.pick(2) {
                    self.stmt(out, indent + 4, loops + 1);
                }
                if self.chance(20) {
                    out.push_str(&format!("{pad}    if ({}) break;\n", self.cond()));
                }
                self.depth -= 1;
                out.push_str(&format!("{pad}}}\n"));
            }
            9 => {
                out.push_str(&format!("{pad}while (0) {{\n"));
                self.depth += 1;
                self.stmt(out, indent + 4, loops);
                self.depth -= 1;
                out.push_str(&format!("{pad}}}\n"));
            }
            _ => {
                if self.chance(50) {
                    let c = self.cond();
                    out.push_str(&format!("{pad}if ({c}) {{ of = f0; return; }}\n"));
                } else if self.chance(50) {
                    let e = self.fexpr();
                    out.push_str(&format!("{pad}printf(\"%g %d\\n\", {e}, i0);\n"));
                } else {
                    let e = self.fexpr();
                    out.push_str(&format!("{pad}nudge(f{}, {e});\n", self.pick(3)));
                }
            }
        }
    }

    fn program(&mut self) -> String {
        let mut s = String::from(
            "float twice(float x) { return x * 2; }\n\
             float acc(float x) { float s; s += x; if (x > 1) { s *= 2; } return s; }\n\
             void nudge(output float a, float d) { a += d; a *= 0.5; }\n\n\
             shader rnd(output float of = 0, output int oi = 0, output color oc = 0)\n{\n",
        );
        self.depth = 0;
        self.no_vars = true;
        for k in 0..3 {
            let e = self.fexpr();
            s.push_str(&format!("    float f{k} = {e};\n"));
        }
        for k in 0..2 {
            let e = self.iexpr();
            s.push_str(&format!("    int i{k} = {e};\n"));
        }
        for k in 0..2 {
            let e = format!("color({}, {}, {})", self.fexpr(), self.fexpr(), self.fexpr());
            s.push_str(&format!("    color c{k} = {e};\n"));
        }
        self.no_vars = false;
        s.push_str("    float g0;\n");
        for _ in 0..3 + self.pick(5) {
            self.stmt(&mut s, 4, 0);
        }
        s.push_str("    of = f0 + f1 * f2 + g0;\n    oi = i0 - i1;\n    oc = c0 + c1;\n");
        s.push_str("    Ci = emission() * oc + henyey_greenstein(0.3) * color(f1);\n}\n");
        s
    }
}

#[test]
fn random_programs_agree_before_and_after_optimization() {
    let mut g = Gen { state: 0x0dd_ba11, depth: 0, no_vars: false };
    let mut folded = 0;
    let mut shrunk = 0;
    for n in 0..400 {
        let src = g.program();
        let mut sm = SourceMap::new();
        let (unit, diags) = parse_str(&mut sm, "rnd.osl", &src, &FrontEndOptions::default());
        let unit = unit.unwrap_or_else(|| panic!("program {n} does not parse: {diags:#?}\n{src}"));
        let (module, diags) = nimbus_lang_transform::checked::check(&unit);
        assert!(diags.iter().all(|d| !d.is_error()), "program {n} does not check: {diags:#?}\n{src}");
        let module = module.unwrap();
        let mut opt = module.clone();
        let stats = nimbus_lang_transform::opt::optimize(&mut opt);
        nimbus_lang_front::validate::validate(&opt)
            .unwrap_or_else(|e| panic!("program {n}: invalid {e:#?}\n{src}"));
        folded += stats.folded_constants + stats.aliased;
        shrunk += usize::from(stats.expressions_after < stats.expressions_before);
        for (u, v) in [(-0.0, 0.0), (0.3, -1.25), (2.0, -0.0)] {
            let globals = ShaderGlobals { u, v, ..Default::default() };
            let opts = InterpOptions { loop_budget: 1000, ..InterpOptions::default() };
            let a = interp::run_shader(&module, &ShaderInputs::defaults(), &globals, &opts).unwrap();
            let b = interp::run_shader(&opt, &ShaderInputs::defaults(), &globals, &opts).unwrap();
            let what = format!("program {n} at u={u} v={v}:\n{src}");
            assert_eq!(format!("{:?}", a.outputs), format!("{:?}", b.outputs), "{what}");
            assert_eq!(format!("{:?}", a.ci), format!("{:?}", b.ci), "{what}");
            assert_eq!(a.stats.messages, b.stats.messages, "{what}");
            assert_eq!(a.stats.index_clamps, b.stats.index_clamps, "{what}");
            assert!(!a.stats.budget_stopped && !b.stats.budget_stopped, "{what}");
        }
    }
    // The generator exercises the optimizer, not only the interpreter.
    assert!(folded > 400, "only {folded} folds");
    assert!(shrunk > 350, "only {shrunk} of 400 programs shrank");
}
