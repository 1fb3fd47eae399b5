//! Checked IR as every consumer receives it: the front end's checker
//! followed by derivative expansion ([`crate::deriv::expand`]), so the
//! optimizer, the group linker, the interpreter and the JIT see no
//! derivative calls. `nimbus_lang::check::check` is [`check`].

use nimbus_lang_front::ast;
use nimbus_lang_front::diagnostics::Diagnostic;
use nimbus_lang_front::ir;

/// Checks a translation unit, lowers it to IR and expands its derivative
/// calls into ordinary IR. Returns a module only when there are no errors;
/// the diagnostics are [`nimbus_lang_front::check::check`]'s. A module
/// without derivative calls is the checker's, untouched.
pub fn check(unit: &ast::TranslationUnit) -> (Option<ir::Module>, Vec<Diagnostic>) {
    let (module, diags) = nimbus_lang_front::check::check(unit);
    let module = module.map(|mut module| {
        crate::deriv::expand(&mut module);
        module
    });
    (module, diags)
}
