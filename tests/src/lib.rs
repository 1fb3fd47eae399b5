//! Integration tests of the whole Nimbus system live in `tests/tests/`.
