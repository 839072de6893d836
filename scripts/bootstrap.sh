#!/usr/bin/env bash
# Install what a fresh Debian machine lacks to build and test serra: a C++
# compiler (the opencv crate builds C++ glue),
# OpenCV's development files, clang/libclang (for the opencv crate's
# binding generator), fontconfig/freetype (for plot labels), a font, and
# the Rust toolchain through rustup when cargo is missing.
# Idempotent: packages already present are not touched.
set -euo pipefail

packages=(g++ libopencv-dev clang libclang-dev pkg-config libfontconfig1-dev libfreetype-dev fonts-dejavu-core ca-certificates)
missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done
if ((${#missing[@]})); then
    echo "bootstrap: installing ${missing[*]}" >&2
    sudo_cmd=()
    if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
    "${sudo_cmd[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# Rust: rustup's toolchain when cargo is missing, or when the cargo found
# is older than the workspace's rust-version and no rustup manages it
# (Debian's own cargo: apt's rustc is older than 1.88).
export PATH="$HOME/.cargo/bin:$PATH"
need_rust="1.88"
rust_ok() {
    command -v cargo >/dev/null && command -v rustc >/dev/null || return 1
    local have
    have="$(rustc --version | awk '{print $2}')"
    [ "$(printf '%s\n%s\n' "$need_rust" "$have" | sort -V | head -1)" = "$need_rust" ]
}
install_rust() {
    if command -v rustup >/dev/null; then
        rustup toolchain install stable --profile minimal -c rustfmt -c clippy
        rustup default stable
        return
    fi
    if ! command -v curl >/dev/null; then
        sudo_cmd=()
        if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
        "${sudo_cmd[@]}" apt-get update -qq
        DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends curl >/dev/null
    fi
    if ! curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal --default-toolchain stable -c rustfmt -c clippy; then
        echo "bootstrap: could not install Rust with rustup (is https://static.rust-lang.org reachable?); install stable >= $need_rust by hand" >&2
        exit 1
    fi
    # rustup's cargo before any other on PATH.
    export PATH="$HOME/.cargo/bin:$PATH"
}
if ! rust_ok; then
    if command -v cargo >/dev/null; then
        echo "bootstrap: rustc $(rustc --version 2>/dev/null | awk '{print $2}') is older than the workspace's rust-version $need_rust; installing the stable toolchain with rustup" >&2
    else
        echo "bootstrap: cargo not found; installing the stable Rust toolchain with rustup" >&2
    fi
    install_rust
    if ! rust_ok; then
        echo "bootstrap: rustc $(rustc --version 2>/dev/null | awk '{print $2}') is still older than $need_rust (an older toolchain first on PATH?); run 'rustup update stable'" >&2
        exit 1
    fi
fi
for comp in rustfmt clippy; do
    if ! cargo "${comp/rustfmt/fmt}" --version >/dev/null 2>&1; then
        rustup component add "$comp"
    fi
done
