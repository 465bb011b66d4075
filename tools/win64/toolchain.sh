#!/usr/bin/env bash
# Installs what the win64 build of the FMU needs, at pinned Debian bookworm versions, and prints
# the private folder holding the Rust toolchain (its usr/bin/rustc and usr/bin/cargo).
#
# rustup's Rust has no Windows target and no rust-src here, so the DLL is built with Debian's
# rustc-web/cargo-web (Rust 1.96, bookworm-security) and -Zbuild-std from rust-web-src. Those
# packages conflict with Debian's plain rustc, so they are unpacked (apt-get download +
# dpkg-deb -x) into target/win64/toolchain instead of being installed: rustup's toolchain stays
# the default for everything else. The linker, mingw-w64's gcc, is installed with apt.
#
# Exit status 0: the folder is on stdout. Otherwise the reason is the last line on stderr.
set -euo pipefail
cd "$(dirname "$0")/../.."

# Versions of 2026-12 (apt-cache policy on Debian bookworm + bookworm-security).
RUST_WEB_VERSION=1.96.0+dfsg1-1~deb12u2
LLVM_VERSION=1:22.1.8-1~deb12u1
# gcc-mingw-w64-x86-64 12.2.0-14+25.2 pulls gcc-mingw-w64-x86-64-{posix,win32}
# 12.2.0-14+deb12u1+25.2+b1, binutils-mingw-w64-x86-64 2.40-2+10.4, mingw-w64-x86-64-dev 10.0.0-3.
MINGW_VERSION=12.2.0-14+25.2
RUST_DEBS=(rustc-web cargo-web rust-web-src libstd-rust-web-1.96 libstd-rust-web-dev)
# Shared libraries rustc and cargo load that a minimal bookworm may lack (plain runtime
# libraries: any bookworm version will do).
RUNTIME_LIBS=(libgit2-1.5 libz3-4 libcurl4 libssh2-1 libsqlite3-0 libedit2 libxml2 libffi8 libzstd1)

root=${SERVO_WIN64_TOOLCHAIN:-$PWD/target/win64/toolchain}
stamp="$root/.versions"
want="rust-web $RUST_WEB_VERSION llvm $LLVM_VERSION"

fail() { echo "win64 toolchain: $*" >&2; exit 1; }

apt_install() {
    [ "$(id -u)" = 0 ] || fail "apt-get install $* needs root (install them, or run as root)"
    command -v apt-get >/dev/null || fail "no apt-get (not a Debian system): install $* by hand"
    apt-get install -y -qq "$@" >&2 ||
        { apt-get update -qq >&2 && apt-get install -y -qq "$@" >&2; } ||
        fail "apt-get install $* failed"
}

installed() { [ "$(dpkg-query -W -f='${Version}' "$1" 2>/dev/null)" = "$2" ]; }

installed gcc-mingw-w64-x86-64 "$MINGW_VERSION" ||
    apt_install --no-install-recommends "gcc-mingw-w64-x86-64=$MINGW_VERSION"

missing=()
for p in "${RUNTIME_LIBS[@]}"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p"); done
[ ${#missing[@]} = 0 ] || apt_install "${missing[@]}"

if ! cmp -s <(echo "$want") "$stamp" 2>/dev/null; then
    rm -rf "$root"
    mkdir -p "$root/debs" 2>/dev/null || fail "cannot create $root"
    pkgs=("libllvm22=$LLVM_VERSION")
    for p in "${RUST_DEBS[@]}"; do pkgs+=("$p=$RUST_WEB_VERSION"); done
    download() { ( cd "$root/debs" && apt-get download -qq -o APT::Sandbox::User=root "${pkgs[@]}" >&2 ); }
    download || { apt-get update -qq >&2 || true; download; } ||
        fail "apt-get download of ${pkgs[*]} failed (are bookworm-security and these versions reachable?)"
    for d in "$root"/debs/*.deb; do dpkg-deb -x "$d" "$root"; done
    rm -rf "$root/debs"
    echo "$want" > "$stamp"
fi
[ -x "$root/usr/bin/rustc" ] && [ -x "$root/usr/bin/cargo" ] || fail "$root/usr/bin/rustc or cargo missing after unpacking"
LD_LIBRARY_PATH="$root/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" "$root/usr/bin/rustc" -V >/dev/null ||
    fail "$root/usr/bin/rustc does not run"
echo "$root"
