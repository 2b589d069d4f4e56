#!/usr/bin/env bash
# The whole test suite of mvg: Rust unit, property and integration tests, the command-line
# tests, and the Python tests against a freshly built wheel.
#
# Heavy numerical tests run in release mode. The wheel is installed into a private virtual
# environment under target/ (reusing the system's numpy and pytest when present).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Rust: core, CLI and whole-system tests (release)"
cargo test --release

echo "== Python: build the wheel and run pytest"
venv=target/py-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv --system-site-packages "$venv"
fi
py="$venv/bin/python"
"$py" -c "import numpy, pytest" 2>/dev/null || "$py" -m pip install --quiet numpy pytest
command -v maturin >/dev/null 2>&1 || "$py" -m pip install --quiet maturin
maturin_bin=$(command -v maturin || echo "$venv/bin/maturin")
rm -rf target/wheels
"$maturin_bin" build --release --quiet -m crates/py/Cargo.toml -o target/wheels
"$py" -m pip install --quiet --force-reinstall --no-deps target/wheels/mvg-*.whl
"$py" -m pytest tests/python -q
