#!/usr/bin/env bash
# The packaged FMUs' win64 DLL against their linux64 .so, through one C master (master.c) built
# with mingw-w64 for Windows (run under Wine) and with gcc natively: the whole call sequence,
# misuse, FMU states and model exchange; the DefaultExperiment and the closed-loop scenario;
# FMU states serialized on one platform and restored on the other; each variant FMU's default
# experiment. Every transcript (statuses, log messages, reals as IEEE 754 bits) must be
# byte-identical between the platforms. Installs Wine and mingw-w64 (pinned) if missing.
#
# usage: bash tests/win64/run.sh   (after `cargo fmu --package-only`)
set -euo pipefail
cd "$(dirname "$0")/../.."

WINE_VERSION=8.0~repack-4
fmu_dir=target/fmu
work=target/win64/test
rm -rf "$work"
mkdir -p "$work"

bash tools/win64/toolchain.sh >/dev/null   # mingw-w64 (and the Rust cross toolchain)
wine=/usr/lib/wine/wine64                  # Debian's wine64 puts no wine64 on PATH
if [ "$(dpkg-query -W -f='${Version}' wine64 2>/dev/null)" != "$WINE_VERSION" ]; then
    apt-get install -y -qq --no-install-recommends "wine64=$WINE_VERSION" "libwine=$WINE_VERSION" >/dev/null ||
        { apt-get update -qq && apt-get install -y -qq --no-install-recommends "wine64=$WINE_VERSION" "libwine=$WINE_VERSION" >/dev/null; }
fi
export WINEPREFIX="$PWD/target/win64/wineprefix" WINEDEBUG=-all WINEDLLOVERRIDES="bcryptprimitives=n,b"
[ -f "$WINEPREFIX/system.reg" ] || "$wine" wineboot --init >/dev/null 2>&1

# Each FMU's modelDescription.xml and both binaries, as a master unpacks them.
python3 - "$fmu_dir" "$work" <<'EOF'
import pathlib, sys, zipfile
fmu_dir, work = map(pathlib.Path, sys.argv[1:])
fmus = sorted(fmu_dir.glob("*.fmu"))
assert fmus, f"no FMUs in {fmu_dir}: run cargo fmu --package-only first"
for fmu in fmus:
    names = zipfile.ZipFile(fmu).namelist()
    for need in ("binaries/linux64/ServoCylinder.so", "binaries/win64/ServoCylinder.dll"):
        assert need in names, f"{fmu} has no {need} (cargo fmu's stderr says why)"
    zipfile.ZipFile(fmu).extractall(work / fmu.stem)
print(f"{len(fmus)} FMUs, each with binaries/linux64 and binaries/win64")
EOF

# The DLL needs nothing beyond Windows' own DLLs (no mingw runtime DLL beside it).
dll="$work/ServoCylinder/binaries/win64/ServoCylinder.dll"
imports=$(x86_64-w64-mingw32-objdump -p "$dll" | sed -n 's/^\s*DLL Name: //p' | tr 'A-Z' 'a-z' | sort -u | tr '\n' ' ')
echo "ServoCylinder.dll imports: $imports"
for d in $imports; do
    case "$d" in
        kernel32.dll | ntdll.dll | bcryptprimitives.dll | advapi32.dll | userenv.dll | ws2_32.dll | msvcrt.dll | api-ms-win-*) ;;
        *) echo "ServoCylinder.dll imports $d, which Windows does not ship" >&2; exit 1 ;;
    esac
done
table=$(x86_64-w64-mingw32-objdump -p "$dll")
# Elementary functions come from the libm crate inside the DLL, not from the machine's
# msvcrt.dll (whose last bits differ from glibc's and between Windows versions).
math=$(awk '/DLL Name: msvcrt.dll/ {m = 1; next} /DLL Name/ {m = 0} m {print $NF}' <<< "$table" |
    grep -xE '_?(exp|exp2|expm1|log|log2|log10|log1p|pow|sqrt|sin|cos|tan|sinh|cosh|tanh|asin|acos|atan|atan2|hypot|cbrt)f?' || true)
[ -z "$math" ] || { echo "ServoCylinder.dll imports math from msvcrt.dll: $math" >&2; exit 1; }
for f in fmi2Instantiate fmi2DoStep fmi2SerializeFMUstate fmi2GetDerivatives; do
    grep -qw "$f" <<< "$table" || { echo "ServoCylinder.dll does not export $f" >&2; exit 1; }
done

# The master: natively with gcc, for Windows with mingw-w64 beside the test-only ProcessPrng stand-in.
cflags=(-std=c11 -O2 -Wall -Wextra -Werror)
gcc "${cflags[@]}" -D_POSIX_C_SOURCE=200809L -o "$work/master" tests/win64/master.c -ldl -lm
x86_64-w64-mingw32-gcc-win32 "${cflags[@]}" -o "$work/master.exe" tests/win64/master.c
x86_64-w64-mingw32-gcc-win32 "${cflags[@]}" -shared -o "$work/bcryptprimitives.dll" tests/win64/bcryptprimitives.c -ladvapi32

# linux FMU MODE ARGS... / windows FMU MODE ARGS...: the master on one platform's binary; paths
# relative to $work (Wine maps them unchanged).
linux() { local f=$1 m=$2; shift 2; (cd "$work" && ./master "$m" "$f/binaries/linux64/ServoCylinder.so" "$f/modelDescription.xml" "$@"); }
windows() { local f=$1 m=$2; shift 2; (cd "$work" && "$wine" ./master.exe "$m" "$f/binaries/win64/ServoCylinder.dll" "$f/modelDescription.xml" "$@"); }
# same NAME: the two transcripts $work/NAME.linux and NAME.windows are byte-identical.
same() {
    if ! cmp -s "$work/$1.linux" "$work/$1.windows"; then
        echo "$1: the win64 DLL's transcript differs from the linux64 .so's; first difference:" >&2
        diff "$work/$1.linux" "$work/$1.windows" | head -5 | cut -c1-300 >&2
        exit 1
    fi
    echo "$1: linux64 and win64 (Wine) identical, $(wc -l < "$work/$1.linux") lines"
}

linux ServoCylinder protocol > "$work/protocol.linux"
windows ServoCylinder protocol > "$work/protocol.windows"
same protocol

linux ServoCylinder run '?y=0.3:0' > "$work/default.linux"
windows ServoCylinder run '?y=0.3:0' > "$work/default.windows"
same default

read -ra closed < <(python3 tests/win64/scenario_args.py scenarios/closed-loop-step.toml "$work/ServoCylinder/modelDescription.xml")
linux ServoCylinder run "${closed[@]}" '?y=0.7:0.05' > "$work/closed-loop.linux"
windows ServoCylinder run "${closed[@]}" '?y=0.7:0.05' > "$work/closed-loop.windows"
same closed-loop

# FMU states across platforms: taken at 1.5 s of the closed-loop run (after the demand step),
# restored in a fresh instance on the other platform; the blobs and every continuation agree.
linux ServoCylinder save 1.5 linux.state "${closed[@]}" > "$work/continued.linux"
windows ServoCylinder save 1.5 windows.state "${closed[@]}" > "$work/continued.windows"
same continued
cmp "$work/linux.state" "$work/windows.state" ||
    { echo "the FMU state blobs of the two platforms differ" >&2; exit 1; }
windows ServoCylinder restore 1.5 linux.state "${closed[@]}" > "$work/linux-state-on.windows"
linux ServoCylinder restore 1.5 windows.state "${closed[@]}" > "$work/windows-state-on.linux"
for f in linux-state-on.windows windows-state-on.linux; do
    cmp -s "$work/continued.linux" "$work/$f" ||
        { echo "$f: the restored run differs from the original's continuation" >&2; diff "$work/continued.linux" "$work/$f" | head -3 | cut -c1-300 >&2; exit 1; }
done
echo "FMU state: a Linux blob restores on Windows and a Windows blob on Linux, bit-identical continuations ($(wc -l < "$work/continued.linux") steps)"

for fmu in "$fmu_dir"/ServoCylinder_*.fmu; do
    v=$(basename "$fmu" .fmu)
    linux "$v" run > "$work/$v.linux"
    windows "$v" run > "$work/$v.windows"
    same "$v"
done
