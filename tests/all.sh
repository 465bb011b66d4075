#!/usr/bin/env bash
# Runs every test of the project on a fresh machine: formatting and lints, the Rust unit and
# integration tests (components, seed claims, the C ABI of the built library), then the
# packaged FMU under fmpy, libcosim and a Rust master (rust-fmi) against an independent scipy
# reference and against each other, and the FMUs' win64 DLL under Wine. Installs what it needs:
# libclang-dev for the Rust master's bindgen, a Python venv in target/venv with the pinned
# packages of tests/python/requirements.txt, Wine and the Windows cross toolchain (pinned).
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --check
cargo clippy --release --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --lib --quiet   # units in brackets are escaped, \[Pa\]
cargo fmu --package-only           # target/fmu/*.fmu (linux64 and win64 binaries), target/release/*.so
cargo test --release

# The win64 DLL of every FMU under Wine against the linux64 .so: the same C master built for
# both, transcripts bit-identical (installs Wine and mingw-w64).
bash tests/win64/run.sh

# Memory: the complete master call sequence, misuse and FMU-state round trips under memcheck.
command -v valgrind >/dev/null || { apt-get update -qq && apt-get install -y -qq valgrind; }
c_abi=$(cargo test --release --test c_abi --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "c_abi" and m.get("executable"):
        print(m["executable"])')
valgrind --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect -q \
    "$c_abi" --test-threads=1 whole_call misuse fmu_state all_34

# Fuzzing: a short bounded libFuzzer run of random FMI call sequences through the C ABI
# (the long campaign's figures are in docs/reference.md).
bash tests/fuzz.sh 20000

# The third master and the C-signature check (tests/rust-master, its own package and lock file:
# rust-fmi's importer and fmi-sys, whose bindgen build needs libclang). Its tests check the
# packaged FMU's exports; tests/python/test_rust_master.py runs its binary against fmpy.
dpkg -s libclang-dev >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq libclang-dev; }
master=tests/rust-master/Cargo.toml
cargo fmt --check --manifest-path "$master"
cargo clippy --release --all-targets --manifest-path "$master" -- -D warnings
cargo build --release --manifest-path "$master"
SERVO_FMU="$PWD/target/fmu/ServoCylinder.fmu" cargo test --release --manifest-path "$master"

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
