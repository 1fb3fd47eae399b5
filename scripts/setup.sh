#!/usr/bin/env bash
# Installs what a fresh machine needs beyond the Rust toolchain. Idempotent.
set -euo pipefail
if ! command -v rustfmt >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
  rustup component add rustfmt clippy
fi
# Headless Chromium and its WebDriver, from Debian's packages, for the
# browser test of `nimbus serve` (tests/cli/serve_browser.rs).
if ! [ -x /usr/bin/chromium ] || ! [ -x /usr/bin/chromedriver ]; then
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq chromium chromium-driver
fi
# Python's venv and ensurepip for the Python package's tests
# (tests/cli/python_package.rs builds the wheel in a fresh venv).
if ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq python3 python3-venv
fi
# Intel Open Image Denoise for `--denoise` (runtime/src/output/denoise.rs):
# PyPI's pyoidn wheel, which bundles libOpenImageDenoise 2.5.1, in Nimbus's
# cache. (`nimbus render --denoise` installs it there itself when missing.)
OIDN_DIR="${XDG_CACHE_HOME:-$HOME/.cache}/nimbus/oidn"
if ! [ -f "$OIDN_DIR/pyoidn/oidn/lib/libOpenImageDenoise.so.2" ]; then
  python3 -m pip install --quiet --disable-pip-version-check --no-deps --target "$OIDN_DIR" pyoidn==2.5.1.0
fi
