//! The facade's tests, one binary: what spans every phase through the
//! `nimbus_lang` paths its callers use. `osl_compat`: OSL that TDs bring,
//! parsed, checked, expanded, dumped and run (data in `osl_compat/`).

mod support;

mod osl_compat;
