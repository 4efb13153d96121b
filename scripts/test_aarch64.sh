#!/usr/bin/env bash
# The SIMD-dispatched traversal's portable path on aarch64 (NEON baseline), under qemu:
# the BVH (packets vs single rays vs brute force), trace and engine tests cross-compiled.
# Debian/Ubuntu; installs the cross linker and qemu-user when they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v aarch64-linux-gnu-gcc >/dev/null || ! command -v qemu-aarch64 >/dev/null; then
  apt-get install -y qemu-user gcc-aarch64-linux-gnu libc6-dev-arm64-cross
fi
rustup target add aarch64-unknown-linux-gnu
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
cargo test --release --target aarch64-unknown-linux-gnu --target-dir target/aarch64 \
  -p kinetrace_bvh -p kinetrace_trace -p kinetrace_engine
