//! nimbus-lang-transform: what rewrites Nimbus IR into other IR.
//!
//! Modules, in stage order; each imports only modules declared before it:
//! - [`opt`]: the optimizer (specialization of parameters, inlining,
//!   constant folding with the interpreter's own operations, forwarding,
//!   unrolling, dead-code elimination) and the IR walkers it shares;
//! - [`deriv`]: derivative expansion (`Dx`, `filterwidth`, ...) into
//!   dual-number IR, with the optimizer's inliner;
//! - [`checked`]: the checker followed by derivative expansion, the checked
//!   IR every consumer receives (`nimbus_lang::check::check`);
//! - [`group`]: shader networks (layers, connections, instance values,
//!   fields bound by name) linked into one shader function.
//!
//! It reads and writes IR from `nimbus-lang-front` and runs it with
//! `nimbus-lang-exec` (constant folding); it may not import the JIT, the
//! runtime or anything else after it. See `docs/architecture.md`.

pub mod opt;
pub mod deriv;
pub mod checked;
pub mod group;
