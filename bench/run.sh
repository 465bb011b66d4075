#!/usr/bin/env bash
# The benchmark suite of the ServoCylinder FMU (bench/README.md): builds what it needs, measures
# the FMU and its peers in one run and writes bench/results.md (also printed).
#   bash bench/run.sh            # the full run (about 4-6 minutes)
#   bash bench/run.sh --quick    # fewer repetitions (development)
# Writes only below bench/ (and cargo's own target/ when it builds the FMU).
set -euo pipefail
cd "$(dirname "$0")/.."
out=bench/out
mkdir -p "$out"
say() { echo "[bench] $*" >&2; }

# 1. The FMU: the documented build; if the packager binary does not build (it is being
#    restructured), the library alone and bench's own packaging of the same files.
packaged="cargo run --release --bin servo-fmu -- --package-only"
if ! { cargo build --release && cargo run --release --bin servo-fmu -- --package-only; } >"$out/build.log" 2>&1; then
    say "cargo build --release / the packager failed (tail of $out/build.log below); building the library only"
    tail -n 5 "$out/build.log" >&2 || true
    cargo build --release --lib
    packaged="bench (cargo build --release --lib; the packager binary did not build)"
fi
# A snapshot of the library, so that a concurrent rebuild cannot change it during the run.
cp target/release/libservo_cylinder.so "$out/libservo_cylinder.so"

# 2. The harness (its own workspace; links the crate as an rlib, dlopens the snapshot).
cargo build --release --manifest-path bench/harness/Cargo.toml
harness=bench/harness/target/release/servo-bench

# 3. The FMU that fmpy loads: the packaged one if it carries exactly the snapshot's binary,
#    otherwise the same three files zipped here (modelDescription.xml from the linked crate).
"$harness" md --out "$out/modelDescription.xml" >/dev/null

# 5. Python: target/venv (tests/all.sh) if it has the pinned packages, else bench/.venv.
req=tests/python/requirements.txt
pin() { grep -i "^$1==" "$req" | cut -d= -f3; }
want="$(pin numpy) $(pin scipy) $(pin FMPy)"
py=target/venv/bin/python
have=$("$py" -c 'import numpy, scipy, fmpy; print(numpy.__version__, scipy.__version__, fmpy.__version__)' 2>/dev/null || true)
if [ "$have" != "$want" ]; then
    py=bench/.venv/bin/python
    have=$("$py" -c 'import numpy, scipy, fmpy; print(numpy.__version__, scipy.__version__, fmpy.__version__)' 2>/dev/null || true)
    if [ "$have" != "$want" ]; then
        say "creating bench/.venv from $req"
        rm -rf bench/.venv
        python3 -m venv bench/.venv
        bench/.venv/bin/pip install --quiet --disable-pip-version-check -r "$req"
    fi
fi
"$py" - "$out" <<'EOF'
import hashlib, os, sys, zipfile
out = sys.argv[1]
so = open(os.path.join(out, "libservo_cylinder.so"), "rb").read()
fmu, target = "target/fmu/ServoCylinder.fmu", os.path.join(out, "ServoCylinder.fmu")
try:
    with zipfile.ZipFile(fmu) as z:
        same = z.read("binaries/linux64/ServoCylinder.so") == so
except (OSError, KeyError, zipfile.BadZipFile):
    same = False
if same:
    with open(fmu, "rb") as a, open(target, "wb") as b:
        b.write(a.read())
    print("[bench] FMU: target/fmu/ServoCylinder.fmu (its binary is the snapshot)", file=sys.stderr)
else:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(os.path.join(out, "modelDescription.xml"), "modelDescription.xml")
        z.writestr("binaries/linux64/ServoCylinder.so", so)
        z.write("docs/model.md", "documentation/model.md")
    print("[bench] FMU: packaged here from the snapshot (target/fmu/ServoCylinder.fmu missing or older)", file=sys.stderr)
EOF

# 6. valgrind for the profile (as tests/all.sh gets it).
skip=()
if ! command -v valgrind >/dev/null; then
    { apt-get update -qq && apt-get install -y -qq valgrind; } >/dev/null 2>&1 || { say "no valgrind: profile skipped"; skip=(--skip-profile); }
fi

# 7. Measure and report.
"$py" bench/bench.py --packaged "$packaged" "${skip[@]}" "$@"
