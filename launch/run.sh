#!/usr/bin/env bash
# The main job: build octoftc in release if needed, then fly the paper's total-loss scenario
# (four successive total rotor losses on the helix) as five processes over iceoryx2 shared
# memory — plant, controller, FDD observer, allocator, under the supervisor — in lockstep
# with the hybrid method, and print the summary.
#
#   launch/run.sh                  # lockstep: as fast as the chain allows, = `octo sim` bit for bit
#   launch/run.sh --realtime       # against the wall clock at 1 kHz (400 s)
#   launch/run.sh --method sta     # other arguments pass through to `octo run`; a --method,
#                                  # --mode or --scenario of yours replaces the default
#
# The first build compiles every crate (several minutes on two cores); cargo shows its progress.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
if [ ! -x "$root/target/release/octo" ]; then
  echo "run.sh: building octoftc in release (first build: several minutes)" >&2
fi
cargo build --release --bins
args=()
mode=lockstep
user_mode=no
method=(--method hybrid)
scenario=(--scenario "$root/launch/scenarios/total-loss.toml")
for a in "$@"; do
  case "$a" in
    --realtime) mode=realtime ;;
    -m | --method | --method=*) method=(); args+=("$a") ;;
    -s | --scenario | --scenario=*) scenario=(); args+=("$a") ;;
    --mode | --mode=*) user_mode=yes; args+=("$a") ;;
    *) args+=("$a") ;;
  esac
done
modes=(--mode "$mode")
if [ "$user_mode" = yes ]; then modes=(); fi
exec "$root/target/release/octo" run ${scenario[@]+"${scenario[@]}"} \
  ${method[@]+"${method[@]}"} ${modes[@]+"${modes[@]}"} ${args[@]+"${args[@]}"}
