#!/usr/bin/env bash
# The main job: build octoftc in release if needed, then fly the paper's total-loss scenario
# (four successive total rotor losses on the helix) and print the summary.
#
#   launch/run.sh                 # total-loss, method sta, in-process
#   launch/run.sh --method pid    # other arguments pass through to `octo sim`
#
# The multi-process runtime (lockstep / real-time over iceoryx2) replaces the in-process run
# here once it lands; see the README.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet --bin octo
exec "$root/target/release/octo" sim --scenario "$root/launch/scenarios/total-loss.toml" "$@"
