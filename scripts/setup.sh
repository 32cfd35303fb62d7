#!/usr/bin/env bash
# Installs what the build needs beyond the Rust toolchain: libclang, for the bindgen step of
# iceoryx2's POSIX layer. Safe to run again; does nothing when it is there.
set -euo pipefail
if ! ls /usr/lib/llvm-*/lib/libclang.so >/dev/null 2>&1 && ! ls /usr/lib/*/libclang*.so* >/dev/null 2>&1; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libclang-dev >/dev/null
fi
