#!/usr/bin/env bash
# Install what a fresh Debian machine lacks to build and test serra: a C++
# compiler (the opencv crate builds C++ glue),
# OpenCV's development files, clang/libclang (for the opencv crate's
# binding generator), fontconfig/freetype (for plot labels) and a font.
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
if ! command -v cargo >/dev/null; then
    echo "bootstrap: cargo not found; install the Rust toolchain (rustup, stable >= 1.88, the workspace's rust-version) first" >&2
    exit 1
fi
for comp in rustfmt clippy; do
    if ! cargo "${comp/rustfmt/fmt}" --version >/dev/null 2>&1; then
        rustup component add "$comp"
    fi
done
