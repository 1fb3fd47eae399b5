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
