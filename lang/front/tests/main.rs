//! The front end's tests, one binary: the parser and preprocessor
//! (`syntax`, `syntax_errors`, `no_panic`), the checker (`check`,
//! `check_errors`) and the IR validator (`validate_ir`). Data lives beside
//! them: `errors/` (diagnostic goldens) and `check_corpus/`.

mod support;

mod syntax;
mod syntax_errors;
mod no_panic;
mod check;
mod check_errors;
mod validate_ir;
