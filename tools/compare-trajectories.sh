#!/usr/bin/env bash
# Compares the trajectories of this checkout with those of another revision (default: main):
# the default experiment, the shipped scenarios and every variant's default experiment, run
# through each revision's own command line into CSV. Prints, per run, "bit-identical" or the
# largest difference of each column that differs (absolute, and relative to the column's
# largest magnitude). Exit status 1 when anything differs.
#
#   bash tools/compare-trajectories.sh [REV]
set -euo pipefail
cd "$(dirname "$0")/.."
rev="${1:-main}"
work=$(mktemp -d)
trap 'git worktree remove --force "$work/old" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add -q --detach "$work/old" "$rev"

runs() {   # DIR OUT: every comparison run of the checkout in DIR, CSVs into OUT
    local dir=$1 out=$2 exe
    (cd "$dir" && CARGO_TARGET_DIR="$dir/target" cargo build -q --release --bin servo-fmu)
    exe="$dir/target/release/servo-fmu"
    for s in default open-loop-step closed-loop-step sine-tracking; do
        "$exe" run "$s" --out-dir "$out" --no-plot --quiet >/dev/null
    done
    for m in ideal_servo:2 proportional:2 solenoid:2 ehsv:2 pilot_operated:0.5; do
        "$exe" run default --set "valve.model=${m%%:*}" --stop-time "${m##*:}" \
            --out-dir "$out/${m%%:*}" --no-plot --quiet >/dev/null
    done
}
runs "$work/old" "$work/a"
runs "$PWD" "$work/b"

python3 - "$work/a" "$work/b" <<'PY'
import csv, pathlib, sys
a, b = map(pathlib.Path, sys.argv[1:3])
differ = False
for fa in sorted(a.rglob("*.csv")):
    rel = fa.relative_to(a)
    ra = list(csv.reader(fa.open()))
    rb = list(csv.reader((b / rel).open()))
    if ra == rb:
        print(f"{rel}: bit-identical")
        continue
    differ = True
    if ra[0] != rb[0] or len(ra) != len(rb):
        print(f"{rel}: columns or rows differ ({len(ra)} vs {len(rb)} rows)")
        continue
    worst = []
    for k, name in enumerate(ra[0]):
        xa = [float(r[k]) for r in ra[1:]]
        xb = [float(r[k]) for r in rb[1:]]
        d = max(abs(p - q) for p, q in zip(xa, xb))
        if d > 0:
            scale = max(max(abs(p) for p in xa), 1e-300)
            worst.append(f"{name} {d:.3g} ({d / scale:.2g})")
    print(f"{rel}: " + "; ".join(worst))
sys.exit(1 if differ else 0)
PY
