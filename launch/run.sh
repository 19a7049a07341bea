#!/usr/bin/env bash
# The main job: build octoftc in release if needed, then fly the paper's total-loss scenario
# (four successive total rotor losses on the helix) as five processes over iceoryx2 shared
# memory — plant, controller, FDD observer, allocator, under the supervisor — in lockstep
# with the hybrid method, and print the summary.
#
#   launch/run.sh                  # lockstep: as fast as the chain allows, = `octo sim` bit for bit
#   launch/run.sh --realtime       # against the wall clock at 1 kHz (400 s)
#   launch/run.sh --method sta     # other arguments pass through to `octo run`
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet --bins
args=()
mode=lockstep
for a in "$@"; do
  if [ "$a" = "--realtime" ]; then mode=realtime; else args+=("$a"); fi
done
exec "$root/target/release/octo" run --scenario "$root/launch/scenarios/total-loss.toml" \
  --method hybrid --mode "$mode" ${args[@]+"${args[@]}"}
