#!/usr/bin/env bash
# Runs every test of the project on a fresh machine: formatting and lints, the Rust unit and
# integration tests (components, seed claims, the C ABI of the built library), then the
# packaged FMU under fmpy and libcosim against an independent scipy reference. Installs what
# it needs: a Python venv in target/venv with the pinned packages of tests/python/requirements.txt.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --check
cargo clippy --release --all-targets -- -D warnings
cargo fmu --package-only           # target/fmu/ServoCylinder.fmu and target/release/*.so
cargo test --release

venv=target/venv
req=tests/python/requirements.txt
stamp="$venv/.requirements"
if ! cmp -s "$req" "$stamp" 2>/dev/null; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$req"
    cp "$req" "$stamp"
fi
SERVO_FMU="$PWD/target/fmu/ServoCylinder.fmu" "$venv/bin/python" -m pytest -q tests/python
