#!/usr/bin/env bash
# The win64 DLL under Wine against the linux64 .so on scenario S2 (closed-loop-step: PI spool
# loop, fixed pump and relief valve, 3 s of 1 ms communication steps at rtol 1e-6), in the same
# run: tests/win64/master.c (gcc natively, mingw-w64 under Wine) times whole runs in-process
# (instantiate ... free, no output), the best of REPEATS per round, rounds alternating
# Linux, Wine, Linux, Wine ... Writes bench/win64.md. Wine is not Windows: its figures say how
# the DLL runs under Wine 8.0 on this machine, not on a Windows PC.
#
# usage: bash bench/win64.sh [ROUNDS [REPEATS]]   (after cargo fmu --package-only; tests/win64/run.sh
#        installs Wine and mingw-w64)
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-7}
repeats=${2:-10}
work=target/win64/bench
rm -rf "$work" && mkdir -p "$work"
python3 -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' target/fmu/ServoCylinder.fmu "$work/fmu"
cflags=(-std=c11 -O2 -Wall -Wextra -Werror)
gcc "${cflags[@]}" -D_POSIX_C_SOURCE=200809L -o "$work/master" tests/win64/master.c -ldl -lm
x86_64-w64-mingw32-gcc-win32 "${cflags[@]}" -o "$work/master.exe" tests/win64/master.c
x86_64-w64-mingw32-gcc-win32 "${cflags[@]}" -shared -o "$work/bcryptprimitives.dll" tests/win64/bcryptprimitives.c -ladvapi32
export WINEPREFIX="$PWD/target/win64/wineprefix" WINEDEBUG=-all WINEDLLOVERRIDES="bcryptprimitives=n,b"
wine=/usr/lib/wine/wine64
[ -f "$WINEPREFIX/system.reg" ] || "$wine" wineboot --init >/dev/null 2>&1
read -ra s2 < <(python3 tests/win64/scenario_args.py scenarios/closed-loop-step.toml "$work/fmu/modelDescription.xml")

best() { sed -n 's/^best_ms //p'; }
: > "$work/rounds.txt"
for r in $(seq "$rounds"); do
    l=$(cd "$work" && ./master bench fmu/binaries/linux64/ServoCylinder.so fmu/modelDescription.xml "$repeats" "${s2[@]}" 2>/dev/null | best)
    w=$(cd "$work" && "$wine" ./master.exe bench fmu/binaries/win64/ServoCylinder.dll fmu/modelDescription.xml "$repeats" "${s2[@]}" 2>/dev/null | best)
    echo "$l $w" | tee -a "$work/rounds.txt"
done
python3 - "$work/rounds.txt" "$rounds" "$repeats" "$(wine --version 2>/dev/null || "$wine" --version)" <<'EOF' | tee bench/win64.md
import statistics, sys
rows = [tuple(map(float, l.split())) for l in open(sys.argv[1]) if l.strip()]
lin, win = [r[0] for r in rows], [r[1] for r in rows]
ratio = [w / l for l, w in rows]
f = lambda xs: f"{statistics.median(xs):.2f} ({min(xs):.2f} – {max(xs):.2f})"
print(f"""# The win64 DLL under Wine against the linux64 .so (scenario S2)

`bash bench/win64.sh {sys.argv[2]} {sys.argv[3]}`: {sys.argv[2]} rounds, each the best of {sys.argv[3]} in-process
runs (fmi2Instantiate … fmi2FreeInstance, 3000 DoSteps of 1 ms) of `tests/win64/master.c`,
gcc-built against the `.so` and mingw-built under {sys.argv[4]} against the DLL, rounds
alternating. Median (min – max) over the rounds; the ratio is taken round by round.
This is Wine on Linux, not Windows.

| | ms per run |
|---|---|
| linux64 `.so`, native | {f(lin)} |
| win64 DLL, Wine | {f(win)} |
| Wine / native | {f(ratio)} |""")
EOF
