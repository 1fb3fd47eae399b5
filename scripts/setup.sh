#!/usr/bin/env bash
# Installs what a fresh machine needs beyond the Rust toolchain. Idempotent.
set -euo pipefail
if ! command -v rustfmt >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
  rustup component add rustfmt clippy
fi
