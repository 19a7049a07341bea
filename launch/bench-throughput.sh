#!/usr/bin/env bash
# Throughput benchmark: in-process vs lockstep multi-process vs raw iceoryx2 ping-pong, in one
# run. Set OCTO_README=docs/runtime.md to rewrite its table there ("Throughput").
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet --bins
cargo bench --quiet -p octo --bench throughput
