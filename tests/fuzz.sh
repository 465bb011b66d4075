#!/usr/bin/env bash
# Fuzzes the FMU's C ABI: random sequences of FMI 2.0 calls with random arguments through the
# exported extern "C" functions (fuzz/fuzz_targets/fmi_calls.rs, libFuzzer via cargo-fuzz,
# AddressSanitizer and its leak check on). Exits non-zero on a crash, an escaped or caught
# panic, a timeout (-timeout=10 per input), a leak or a violated invariant; libFuzzer then
# saves the input under fuzz/artifacts/fmi_calls/ (reproduce and read it with
# `FMI_FUZZ_TRACE=1 fuzz/target/x86_64-unknown-linux-gnu/release/fmi_calls FILE`).
#
#   bash tests/fuzz.sh [RUNS] [extra libFuzzer flags...]     RUNS defaults to 20000
#
# Works from a clean clone: installs cargo-fuzz if missing and writes a seed corpus into
# fuzz/corpus/fmi_calls (ignored by git; inputs found by earlier runs stay there and are
# replayed first). cargo-fuzz needs nightly features: the stable toolchain gets them through
# RUSTC_BOOTSTRAP=1, set for the cargo-fuzz command alone.
set -euo pipefail
cd "$(dirname "$0")/.."

runs="${1:-20000}"
shift || true
case "$runs" in
    '' | *[!0-9]*)
        echo "fuzz.sh: RUNS must be a number, got '$runs'" >&2
        exit 2
        ;;
esac

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked || cargo install cargo-fuzz
fi

corpus=fuzz/corpus/fmi_calls
mkdir -p "$corpus"
# Seeds in the harness's input language (see the decoder in fuzz_targets/fmi_calls.rs): one
# instance through setup, 16 steps, FMU state get/serialize/deserialize/set, more steps,
# outputs, a step, terminate and reset; and two instances with parameters set, where one's
# serialized state is restored into the other.
printf '\x00\x03\x00\x05\x07\x03\x00\x02\x00\x00\x01\x01\x00\x01\x01\x0f\x03\x01\x00\x00\x00\x00\x01\x00\x00\x00\x01\x0e\x03\x0f\x07\x12\x03\x04\x16\x03\x04\x01\x03\x01\x00\x18\x03\x00\x01\x00\x01\x01\x01\x01\x14\x03\x05\x0e\x03\x0f\x07\x08\x03\x01\x08\x01\x02\x04\x02\x05\x02\x06\x02\x07\x02\x08\x02\x09\x02\x0a\x02\x0b\x03\x0b\x03\x00\x04\x04\x01\x10\x03\x11\x03' \
    >"$corpus/seed-lifecycle"
printf '\x00\x03\x00\x05\x07\x03\x00\x02\x00\x00\x01\x01\x00\x01\x01\x00\x03\x01\x05\x07\x03\x00\x02\x00\x00\x01\x01\x00\x01\x01\x0f\x03\x01\x00\x00\x00\x00\x01\x00\x00\x03\x00\x00\x00\xe0\x01\x00\x00\x90\x21\x03\x00\x40\x01\x0f\x04\x01\x00\x00\x00\x00\x01\x00\x00\x02\x00\x05\x20\x22\x09\x01\x0e\x03\x0f\x06\x0e\x04\x07\x05\x12\x03\x06\x16\x03\x06\x01\x03\x01\x01\x18\x04\x01\x01\x00\x01\x01\x03\x01\x14\x04\x07\x0e\x04\x0f\x07\x08\x04\x01\x08\x01\x02\x04\x02\x05\x02\x06\x02\x07\x02\x08\x02\x09\x02\x0a\x02\x0b\x03' \
    >"$corpus/seed-two-instances"

cd fuzz
# Every input that once crashed, hung or broke an invariant (fuzz/regressions/, named after
# what it found) is replayed first and must pass; then the campaign.
RUSTC_BOOTSTRAP=1 cargo fuzz run fmi_calls --release regressions -- \
    -runs=0 -timeout=10
RUSTC_BOOTSTRAP=1 cargo fuzz run fmi_calls --release -- \
    -runs="$runs" -max_len=4096 -timeout=10 -print_final_stats=1 "$@"
