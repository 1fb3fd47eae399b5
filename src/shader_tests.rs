//! Shader unit tests (`nimbus test-shaders`): finding the `*_test.osl`
//! files, their test points, and running each in the reference
//! interpreter and in the JIT.
//!
//! A test is a file named `*_test.osl` whose shader's parameters are
//! `NIMBUS_TEST_OUTPUTS` from `nimbus_test.h` and whose body makes
//! `CHECK`, `CHECK_EQUAL`, `CHECK_CLOSE` and `CHECK_RANGE` checks, which
//! record into those outputs (the contract is documented in
//! `shaders/lib/nimbus_test.h`). It runs once per `// test-point: X,Y,Z
//! [time=T]` comment line (the shading point `P` and the shutter `time`),
//! or once at the origin at time 0 when it has none; the globals are those
//! of [`crate::shade`].
//!
//! Invariant: a test passes only when both engines record zero failures,
//! neither stops on an error or the loop budget, and their records agree
//! exactly (the same checks, failures, lines and values, compared bit for
//! bit). Nothing here prints: [`run_test`] returns what the command
//! prints, in order.

use std::path::{Path, PathBuf};

use nimbus_jit::{Jit, JitOptions};
use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::interp::{self, InterpOptions, ShaderInputs, Value};
use nimbus_lang::ir::Literal;
use nimbus_lang::parser::FrontEndOptions;

use crate::shade::Report;

/// The names `nimbus_test.h` gives the outputs (its contract).
const CHECKS: &str = "nimbus_checks";
const FAILURES: &str = "nimbus_failures";
const FAIL_LINE: &str = "nimbus_fail_line";
const FAIL_KIND: &str = "nimbus_fail_kind";
const FAIL_COUNT: &str = "nimbus_fail_count";
const FAIL_GOT: &str = "nimbus_fail_got";
const FAIL_WANT: &str = "nimbus_fail_want";

/// One distinct failing check, as recorded by the shader.
#[derive(Clone, Debug)]
pub struct Failure {
    pub line: i32,
    pub kind: i32,
    pub count: i32,
    pub got: [f32; 3],
    pub want: [f32; 3],
}

/// What one evaluation recorded.
#[derive(Clone, Debug)]
pub struct Record {
    pub checks: i32,
    pub failures: i32,
    pub list: Vec<Failure>,
}

impl Record {
    /// Bitwise equality, so NaNs compare equal to themselves.
    pub fn same_as(&self, o: &Record) -> bool {
        let bits = |t: &[f32; 3]| t.map(f32::to_bits);
        self.checks == o.checks
            && self.failures == o.failures
            && self.list.len() == o.list.len()
            && self.list.iter().zip(&o.list).all(|(a, b)| {
                a.line == b.line
                    && a.kind == b.kind
                    && a.count == b.count
                    && bits(&a.got) == bits(&b.got)
                    && bits(&a.want) == bits(&b.want)
            })
    }
}

/// An output value of either engine, reduced to what the record needs.
enum Out {
    Int(i32),
    Triple([f32; 3]),
    List(Vec<Out>),
    Other,
}

impl Out {
    fn from_value(v: &Value) -> Out {
        match v {
            Value::Int(i) => Out::Int(*i),
            Value::Triple(t) => Out::Triple(*t),
            Value::Aggregate(a) => Out::List(a.iter().map(Out::from_value).collect()),
            _ => Out::Other,
        }
    }
    fn from_literal(v: &Literal) -> Out {
        match v {
            Literal::Int(i) => Out::Int(*i),
            Literal::Triple(t) => Out::Triple(*t),
            Literal::Aggregate(a) => Out::List(a.iter().map(Out::from_literal).collect()),
            _ => Out::Other,
        }
    }
}

fn record(outputs: &[(String, Out)]) -> Result<Record, String> {
    let get = |name: &str| {
        outputs.iter().find(|(n, _)| n == name).map(|(_, v)| v).ok_or_else(|| {
            format!("the shader has no output `{name}`; declare its parameters as NIMBUS_TEST_OUTPUTS")
        })
    };
    let int = |name: &str| match get(name)? {
        Out::Int(i) => Ok(*i),
        _ => Err(format!("output `{name}` is not an int")),
    };
    let ints = |name: &str| {
        match get(name)? {
            Out::List(l) => l.iter().map(|v| if let Out::Int(i) = v { Ok(*i) } else { Err(()) }).collect(),
            _ => Err(()),
        }
        .map_err(|()| format!("output `{name}` is not an int array"))
    };
    let triples = |name: &str| {
        match get(name)? {
            Out::List(l) => l.iter().map(|v| if let Out::Triple(t) = v { Ok(*t) } else { Err(()) }).collect(),
            _ => Err(()),
        }
        .map_err(|()| format!("output `{name}` is not a colour array"))
    };
    // The counters first: a shader without them is not a test at all.
    let (checks, failures) = (int(CHECKS)?, int(FAILURES)?);
    let (lines, kinds, counts): (Vec<i32>, Vec<i32>, Vec<i32>) =
        (ints(FAIL_LINE)?, ints(FAIL_KIND)?, ints(FAIL_COUNT)?);
    let (got, want): (Vec<[f32; 3]>, Vec<[f32; 3]>) = (triples(FAIL_GOT)?, triples(FAIL_WANT)?);
    let n = [lines.len(), kinds.len(), counts.len(), got.len(), want.len()].into_iter().min().unwrap_or(0);
    let list = (0..n)
        .filter(|&k| counts[k] > 0)
        .map(|k| Failure { line: lines[k], kind: kinds[k], count: counts[k], got: got[k], want: want[k] })
        .collect();
    Ok(Record { checks, failures, list })
}

/// A point to run a test at: P and time.
pub struct TestPoint {
    pub p: [f32; 3],
    pub time: f32,
}

/// The `// test-point:` directives of a test file (or the origin).
pub fn test_points(path: &Path, text: &str) -> Result<Vec<TestPoint>, String> {
    let mut pts = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(rest) = line.trim_start().strip_prefix("//").map(str::trim_start) else { continue };
        let Some(spec) = rest.strip_prefix("test-point:") else { continue };
        let place = format!("{}:{}", path.display(), i + 1);
        let mut words = spec.split_whitespace();
        let bad = |m: &str| format!("{place}: bad test-point: {m}; expected `// test-point: X,Y,Z [time=T]`");
        let coords = words.next().ok_or_else(|| bad("no point"))?;
        let v: Vec<f32> = coords
            .split(',')
            .map(|c| c.trim().parse::<f32>().map_err(|_| bad(&format!("`{c}` is not a number"))))
            .collect::<Result<_, _>>()?;
        let [x, y, z] = v[..] else { return Err(bad(&format!("`{coords}` has {} numbers, not 3", v.len()))) };
        let mut time = 0.0;
        for w in words {
            let t = w.strip_prefix("time=").ok_or_else(|| bad(&format!("unknown `{w}`")))?;
            time = t.parse::<f32>().map_err(|_| bad(&format!("`{t}` is not a number")))?;
        }
        if ![x, y, z, time].iter().all(|c| c.is_finite()) {
            return Err(bad("values must be finite"));
        }
        pts.push(TestPoint { p: [x, y, z], time });
    }
    if pts.is_empty() {
        pts.push(TestPoint { p: [0.0; 3], time: 0.0 });
    }
    Ok(pts)
}

/// Every `*_test.osl` under `root` (or `root` itself if it is a file).
pub fn find_tests(root: &Path, out: &mut Vec<PathBuf>) -> Result<(), String> {
    if root.is_file() {
        out.push(root.to_path_buf());
        return Ok(());
    }
    let rd = std::fs::read_dir(root).map_err(|e| format!("{}: {e}", root.display()))?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            find_tests(&p, out)?;
        } else if p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.ends_with("_test.osl")) {
            out.push(p);
        }
    }
    Ok(())
}

pub fn kind_name(kind: i32) -> &'static str {
    match kind {
        1 => "CHECK",
        2 => "CHECK_EQUAL",
        3 => "CHECK_CLOSE",
        4 => "CHECK_RANGE",
        _ => "check",
    }
}

fn triple_text(t: &[f32; 3]) -> String {
    if t[0].to_bits() == t[1].to_bits() && t[1].to_bits() == t[2].to_bits() {
        t[0].to_string()
    } else {
        format!("({} {} {})", t[0], t[1], t[2])
    }
}

/// The failure's message after "file:line: ".
pub fn failure_text(f: &Failure) -> String {
    let values = match f.kind {
        2 | 3 => format!(": got {}, expected {}", triple_text(&f.got), triple_text(&f.want)),
        4 => format!(": got {}, outside [{}, {}]", triple_text(&f.got), f.want[0], f.want[1]),
        _ => String::new(),
    };
    let times = if f.count > 1 { format!(" ({} times)", f.count) } else { String::new() };
    format!("{} failed{values}{times}", kind_name(f.kind))
}

/// What a test run reports, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Note {
    /// A message the shader printed in the interpreter (for stderr).
    Message(String),
    /// A failed check, or the count of failures beyond those recorded
    /// (for stdout; a failed check's source line follows on its own line).
    Failure(String),
}

/// One test file's run.
#[derive(Clone, Debug, Default)]
pub struct TestRun {
    /// Messages and failures, in the order they came.
    pub notes: Vec<Note>,
    pub checks: u64,
    pub failures: u64,
    /// What stopped the test (it fails then, whatever the counts say): it
    /// does not compile, an engine stopped, or the engines disagree.
    pub error: Option<String>,
}

/// Runs the test file `path` at each of its points in both engines.
/// `report` receives the compile's diagnostics.
pub fn run_test(path: &Path, opts: &FrontEndOptions, report: &mut Report) -> TestRun {
    let mut run = TestRun::default();
    if let Err(e) = run_points(path, opts, report, &mut run) {
        run.error = Some(e);
    }
    run
}

fn run_points(
    path: &Path,
    opts: &FrontEndOptions,
    report: &mut Report,
    run: &mut TestRun,
) -> Result<(), String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
    let points = test_points(path, &text)?;
    let c = crate::compile::compile_file(path, opts);
    report(&c.sm, &c.diagnostics);
    let (sm, Some(module)) = (c.sm, c.result) else {
        return Err(format!("{file}: does not compile"));
    };
    let jit = Jit::compile(&module, &JitOptions::default())
        .map_err(|e| format!("{file}: the JIT cannot compile this test: {e}"))?;
    let source_lines: Vec<&str> = text.lines().collect();
    for pt in &points {
        let at = format!("P = ({} {} {}), time = {}", pt.p[0], pt.p[1], pt.p[2], pt.time);
        let globals = ShaderGlobals { P: pt.p, Ps: pt.p, time: pt.time, ..ShaderGlobals::default() };

        let r = interp::run_shader(&module, &ShaderInputs::defaults(), &globals, &InterpOptions::default())
            .map_err(|e| {
            let place = match sm.location(e.span.lo) {
                Some((id, line, col)) => format!("{}:{line}:{col}", sm.file(id).name),
                None => file.clone(),
            };
            format!("{place}: the interpreter stopped at {at}: {e}")
        })?;
        for m in &r.stats.messages {
            run.notes.push(Note::Message(format!("{file}: {:?} at {at}: {}", m.kind, m.text.trim_end())));
        }
        if r.stats.budget_stopped {
            return Err(format!("{file}: the loop budget stopped the interpreter at {at}"));
        }
        let outs: Vec<(String, Out)> =
            r.outputs.iter().map(|(n, v)| (n.clone(), Out::from_value(v))).collect();
        let by_interp = record(&outs).map_err(|e| format!("{file}: {e}"))?;

        let j = jit
            .run(&globals, &[], interp::DEFAULT_LOOP_BUDGET)
            .map_err(|e| format!("{file}: the JIT stopped at {at}: {e}"))?;
        if j.stats.budget_stops > 0 {
            return Err(format!("{file}: the loop budget stopped the JIT at {at}"));
        }
        let outs: Vec<(String, Out)> =
            j.outputs.iter().map(|(n, v)| (n.clone(), Out::from_literal(v))).collect();
        let by_jit = record(&outs).map_err(|e| format!("{file}: {e}"))?;

        for f in &by_interp.list {
            let src =
                usize::try_from(f.line - 1).ok().and_then(|i| source_lines.get(i)).map_or("", |s| s.trim());
            let mut text = format!("{file}:{}: {} at {at}", f.line, failure_text(f));
            if !src.is_empty() {
                text += &format!("\n    | {src}");
            }
            run.notes.push(Note::Failure(text));
        }
        let listed: i32 = by_interp.list.iter().map(|f| f.count).sum();
        if listed < by_interp.failures {
            run.notes.push(Note::Failure(format!(
                "{file}: {} more failures on lines beyond the first {} (not recorded)",
                by_interp.failures - listed,
                by_interp.list.len()
            )));
        }
        if !by_interp.same_as(&by_jit) {
            return Err(format!(
                "{file}: the interpreter and the JIT disagree at {at}: interpreter {} checks, {} failures; JIT {} checks, {} failures",
                by_interp.checks, by_interp.failures, by_jit.checks, by_jit.failures
            ));
        }
        run.checks += by_interp.checks.max(0) as u64;
        run.failures += by_interp.failures.max(0) as u64;
    }
    Ok(())
}
