#!/usr/bin/env bash
# The whole check, as CI runs it: formatting, lints, then every test (unit, end-to-end and the
# paper's scenarios) in release mode. The end-to-end tests build the binaries they need.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo test"
cargo test --workspace --release
