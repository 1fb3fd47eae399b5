//! The workspace-wide tests of the `nimbus-tests` crate: checks over the
//! whole source tree and its documentation rather than over one crate's
//! behaviour.

mod docs;
mod layout;
