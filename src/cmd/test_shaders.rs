//! `nimbus test-shaders DIR...`: run shader unit tests and report pass/fail
//! per check with `file:line` locations and a summary.
//!
//! Tests are the files named `*_test.osl`, found recursively under each DIR
//! in sorted order (a DIR may also be one test file); each runs at its
//! test points in the reference interpreter and in the JIT
//! ([`nimbus::shader_tests`] says what a test is and when it passes).
//!
//! Exit codes: 0 every test passed; 1 a check failed, a test did not
//! compile or run, the engines disagreed, or no test was found; 2 bad
//! command-line values.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use nimbus::shader_tests::{Note, find_tests, run_test};

#[derive(clap::Args)]
pub struct Args {
    /// Folders to search for `*_test.osl` files (or test files).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Add a folder to the #include search path.
    #[arg(short = 'I', value_name = "DIR")]
    include: Vec<PathBuf>,
    /// Also list every passing test file.
    #[arg(short, long)]
    verbose: bool,
}

/// The totals over all test files.
#[derive(Default)]
struct Summary {
    files: usize,
    failed_files: usize,
    checks: u64,
    failures: u64,
}

pub fn run(args: Args) -> ExitCode {
    let mut tests = Vec::new();
    for root in &args.paths {
        if let Err(e) = find_tests(root, &mut tests) {
            eprintln!("nimbus test-shaders: {e}");
            return ExitCode::from(2);
        }
    }
    if tests.is_empty() {
        let roots = args.paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
        eprintln!("nimbus test-shaders: no `*_test.osl` files under {roots}");
        return ExitCode::FAILURE;
    }
    let opts = nimbus::compile::front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let mut sum = Summary::default();
    for t in &tests {
        sum.files += 1;
        let run = run_test(t, &opts, &mut |sm, diags| {
            crate::cmd::check::report(t, diags, sm, color);
        });
        for n in &run.notes {
            match n {
                Note::Message(m) => eprintln!("{m}"),
                Note::Failure(f) => println!("{f}"),
            }
        }
        let result = match run.error {
            Some(e) => Err(e),
            None => Ok((run.checks, run.failures)),
        };
        match result {
            Ok((checks, 0)) => {
                sum.checks += checks;
                if args.verbose {
                    println!("ok   {} ({checks} checks)", t.display());
                }
            }
            Ok((checks, failures)) => {
                sum.checks += checks;
                sum.failures += failures;
                sum.failed_files += 1;
                println!("FAIL {} ({failures} of {checks} checks failed)", t.display());
            }
            Err(e) => {
                sum.failed_files += 1;
                println!("FAIL {e}");
            }
        }
    }
    println!(
        "test-shaders: {} files, {} passed, {} failed; {} checks, {} failed",
        sum.files,
        sum.files - sum.failed_files,
        sum.failed_files,
        sum.checks,
        sum.failures
    );
    if sum.failed_files > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS }
}
