#!/usr/bin/env bash
# Builds the Python package (python/) into a fresh virtual environment and
# runs its pytest suite (python/tests/). tests/cli/python_package.rs runs
# this from `cargo test --workspace`; it can also be run by hand.
#
# Environment:
#   NIMBUS_BIN        the `nimbus` binary the tests compare against
#                     (default: $CARGO_TARGET_DIR/debug/nimbus)
#   CARGO_TARGET_DIR  where cargo builds (default: target/); the venv is
#                     made in its python-venv/ folder
#   NIMBUS_WHEEL_PROFILE  the cargo profile of the wheel (default: dev,
#                     which reuses the test build's compiled crates; a
#                     user's `pip install ./python` builds release)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR:-$root/target}
case "$target" in /*) ;; *) target="$root/$target" ;; esac
venv="$target/python-venv"
profile=${NIMBUS_WHEEL_PROFILE:-dev}
export NIMBUS_BIN=${NIMBUS_BIN:-$target/debug/nimbus}

rm -rf "$venv"
python3 -m venv "$venv"
# mypy: python/tests/test_stubs.py type-checks a usage file against the
# package's stubs.
"$venv/bin/python" -m pip install -q --disable-pip-version-check pytest mypy
# The package's install command with the `farm` extra (Ray, for
# python/tests/test_farm.py), with the build's profile and target.
CARGO_TARGET_DIR="$target" MATURIN_PEP517_ARGS="--profile $profile" \
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "$root/python[farm]"
# From python/tests, so `import nimbus` finds the installed package and
# not the source folder python/nimbus.
cd "$root/python/tests"
exec "$venv/bin/python" -m pytest -q -p no:cacheprovider "$@"
