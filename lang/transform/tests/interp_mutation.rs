//! Robustness: the validator, the dump and the interpreter never panic on
//! malformed IR. Real modules (the shipped library shaders) are mutated
//! thousands of times (operand handles, indices, emit ranges, statement
//! order); each mutant is validated, dumped and run, and every outcome must
//! be an `Ok` or an `Err`, never a panic. A module the validator accepts
//! must also run without an interpreter error about malformed IR.

use nimbus_lang_exec::interp::{self, InterpOptions, ShaderInputs};
use nimbus_lang_front::globals::ShaderGlobals;
use nimbus_lang_front::ir::{Expression, Handle, Module, Range, Statement};
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::span::SourceMap;
use std::path::PathBuf;

/// A small deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
}

fn library_modules() -> Vec<Module> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    paths.sort();
    let opts = FrontEndOptions { include_paths: vec![dir.clone()], ..FrontEndOptions::default() };
    paths
        .iter()
        .filter_map(|p| {
            let mut sm = SourceMap::new();
            let text = std::fs::read_to_string(p).unwrap();
            let (unit, _) = parse_str(&mut sm, &p.display().to_string(), &text, &opts);
            nimbus_lang_transform::checked::check(&unit?).0
        })
        .collect()
}

fn mutate_expr(e: &mut Expression, rng: &mut Rng, len: usize) {
    let h = |rng: &mut Rng| Handle::from_index(rng.below(len + 3));
    match e {
        Expression::Access { base, index } => {
            if rng.below(2) == 0 {
                *base = h(rng)
            } else {
                *index = h(rng)
            }
        }
        Expression::AccessIndex { base, index } => {
            if rng.below(2) == 0 {
                *base = h(rng)
            } else {
                *index = rng.below(6) as u32
            }
        }
        Expression::AccessMatrix { row, .. } => *row = h(rng),
        Expression::Load { pointer } => *pointer = h(rng),
        Expression::Unary { operand, .. } => *operand = h(rng),
        Expression::Binary { left, right, .. } => {
            if rng.below(2) == 0 {
                *left = h(rng)
            } else {
                *right = h(rng)
            }
        }
        Expression::Select { condition, .. } => *condition = h(rng),
        Expression::Convert { operand, .. } => *operand = h(rng),
        Expression::Compose { components } => {
            if !components.is_empty() && rng.below(2) == 0 {
                components.pop();
            } else if let Some(c) = components.first_mut() {
                *c = h(rng);
            }
        }
        Expression::Builtin { args, .. } | Expression::Closure { args, .. } => {
            if let Some(a) = args.first_mut() { *a = h(rng) } else { args.push(h(rng)) }
        }
        Expression::ClosureMul { weight, .. } => *weight = h(rng),
        Expression::ClosureAdd { left, .. } => *left = h(rng),
        Expression::Argument(i) => *i = rng.below(40) as u32,
        Expression::Local(l) => *l = Handle::from_index(rng.below(40)),
        Expression::Literal(_) | Expression::Global(_) | Expression::CallResult => {
            *e = Expression::CallResult;
        }
    }
}

fn mutate_block(stmts: &mut Vec<Statement>, rng: &mut Rng, len: usize) -> bool {
    if stmts.is_empty() {
        return false;
    }
    let i = rng.below(stmts.len());
    match rng.below(4) {
        0 => {
            let j = rng.below(stmts.len());
            stmts.swap(i, j);
            true
        }
        1 => {
            stmts.remove(i);
            true
        }
        _ => match &mut stmts[i] {
            Statement::Emit(r) => {
                let a = rng.below(len + 2);
                *r = Range::from_indices(a, a + rng.below(4));
                true
            }
            Statement::Store { value, .. } => {
                *value = Handle::from_index(rng.below(len + 2));
                true
            }
            Statement::If { accept, .. } => mutate_block(&mut accept.stmts, rng, len),
            Statement::Loop { body, .. } => mutate_block(&mut body.stmts, rng, len),
            Statement::Block(b) => mutate_block(&mut b.stmts, rng, len),
            Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
                arguments.pop();
                true
            }
            _ => false,
        },
    }
}

#[test]
fn mutated_modules_never_panic() {
    let modules = library_modules();
    assert!(modules.len() >= 10);
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let opts = InterpOptions { loop_budget: 10_000, ..InterpOptions::default() };
    let globals = ShaderGlobals { P: [0.3, -1.2, 2.5], ..Default::default() };
    let mut accepted = 0;
    for case in 0..3000 {
        let mut m = modules[rng.below(modules.len())].clone();
        for _ in 0..1 + rng.below(2) {
            let fi = Handle::from_index(rng.below(m.functions.len()));
            let f = &mut m.functions[fi];
            let len = f.expressions.len();
            if rng.below(3) == 0 {
                let body = std::mem::take(&mut f.body.stmts);
                let mut stmts = body;
                mutate_block(&mut stmts, &mut rng, len);
                f.body.spans.truncate(stmts.len());
                while f.body.spans.len() < stmts.len() {
                    f.body.spans.push(Default::default());
                }
                f.body.stmts = stmts;
            } else if len > 0 {
                let h = Handle::from_index(rng.below(len));
                mutate_expr(&mut f.expressions[h], &mut rng, len);
            }
        }
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let valid = nimbus_lang_front::validate::validate(&m).is_ok();
            let _ = nimbus_lang_front::dump::dump_module(&m);
            let run = interp::run_shader(&m, &ShaderInputs::defaults(), &globals, &opts);
            (valid, run)
        }));
        match outcome {
            Ok((true, Err(e)))
                if !e.message.contains("not implemented") && !e.message.contains("library") =>
            {
                panic!("case {case}: validated module failed in the interpreter: {e}")
            }
            Ok((valid, _)) => accepted += valid as usize,
            Err(_) => panic!("case {case}: panic on a mutated module"),
        }
    }
    // Some mutations are harmless (e.g. swapping independent stores); the
    // validator must not reject everything.
    assert!(accepted > 0);
}
