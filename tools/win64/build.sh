#!/usr/bin/env bash
# Builds the FMU's Windows binary (x86_64-pc-windows-gnu, a DLL needing Windows 10 or later)
# and prints its path. The DLL is cached under target/win64/ by a hash of everything it is built
# from, so an unchanged source costs nothing; a changed one costs a full -Zbuild-std build
# (about 3.5 min on 2 cores).
#
# Exit status 0: the DLL's path is on stdout. Otherwise the reason is the last line on stderr.
set -euo pipefail
cd "$(dirname "$0")/../.."

fail() { echo "win64 build: $*" >&2; exit 1; }

# The DLL's inputs: the library's sources and its derive macros (the packager binary's are left out), the build
# script and what it reads, the manifest and lock file, and these scripts (toolchain versions).
inputs=$(find src derive build.rs Cargo.toml Cargo.lock modelDescription tools/win64/toolchain.sh tools/win64/build.sh \
    -path src/bin -prune -o -type f -print | LC_ALL=C sort)
hash=$(for f in $inputs; do printf '%s\n' "$f"; sha256sum < "$f"; done | sha256sum | cut -c1-16)
out="$PWD/target/win64/ServoCylinder-$hash.dll"
if [ -s "$out" ]; then
    echo "$out"
    exit 0
fi

root=$(bash tools/win64/toolchain.sh) || exit 1   # its last line says why
linker=x86_64-w64-mingw32-gcc-win32   # win32 threads: the DLL imports no libwinpthread-1.dll
command -v "$linker" >/dev/null || fail "$linker not found"

echo "win64 build: cargo build --target x86_64-pc-windows-gnu -Zbuild-std (a few minutes; cached by source hash)" >&2
export LD_LIBRARY_PATH="$root/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RUSTC="$root/usr/bin/rustc" RUSTDOC="$root/usr/bin/rustdoc" RUSTC_BOOTSTRAP=1
export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=$linker
# Its own target directory: the rustup toolchain's artefacts in target/release stay untouched.
export CARGO_TARGET_DIR="$PWD/target/win64/build"
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET
# cargo-web reads rust-src from its own sysroot (usr/lib/rustlib/src/rust).
"$root/usr/bin/cargo" build --release --lib --locked --target x86_64-pc-windows-gnu \
    -Zbuild-std=std,panic_unwind >&2 || fail "cargo build for x86_64-pc-windows-gnu failed"
dll="$CARGO_TARGET_DIR/x86_64-pc-windows-gnu/release/servo_cylinder.dll"
[ -s "$dll" ] || fail "$dll missing after the build"
rm -f target/win64/ServoCylinder-*.dll
cp "$dll" "$out.tmp" && mv "$out.tmp" "$out"
echo "$out"
