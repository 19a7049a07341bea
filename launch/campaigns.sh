#!/usr/bin/env bash
# The shipped Monte Carlo campaigns and the comparison built from them:
#  1. the realistic campaigns (launch/campaigns/realistic-*.toml: the paper's four scenarios in
#     the realistic world of docs/world.md; random-total-loss, random-partial-loss and
#     random-fault: one drawn fault) flown by every method in OCTO_FLIGHTS worlds each
#     (default 100) into docs/campaign/, with the campaign block of docs/campaigns.md;
#  2. the same scenarios in the ideal world (launch/campaigns/ideal-*.toml) in OCTO_IDEAL_FLIGHTS
#     worlds (default 20: without dispersion the worlds differ only by motor noise and drawn
#     faults) into docs/campaign-ideal/;
#  3. the paper's single flights (`octo compare --results docs/results.md`) and
#     `octo compare --campaign` over both campaigns: Table III and the method table from campaign
#     statistics, ideal and realistic side by side, into the README's headline block and
#     docs/comparison.md.
# Campaign seed 1: not the FDD calibration's seeds (services/fdd/calibration.toml). About 25
# minutes on 2 cores at the defaults. Extra arguments go to both `octo campaign` runs (e.g.
# --jobs 1).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
flights="${OCTO_FLIGHTS:-100}"
ideal_flights="${OCTO_IDEAL_FLIGHTS:-20}"
out="${OCTO_OUT:-docs/campaign}"
ideal_out="${OCTO_IDEAL_OUT:-docs/campaign-ideal}"
methods=(pid sta aftc-online aftc-offline hybrid)
cargo build --release --quiet -p octo --bin octo
rm -rf "$out" "$ideal_out"
target/release/octo campaign \
  --scenario launch/campaigns/realistic-fault-free.toml launch/campaigns/realistic-partial-loss.toml \
  launch/campaigns/realistic-total-loss.toml launch/campaigns/realistic-motor-noise.toml \
  launch/campaigns/random-total-loss.toml launch/campaigns/random-partial-loss.toml \
  launch/campaigns/random-fault.toml \
  --method "${methods[@]}" --flights "$flights" --seed 1 --out "$out" --readme docs/campaigns.md "$@"
target/release/octo campaign \
  --scenario launch/campaigns/ideal-fault-free.toml launch/campaigns/ideal-partial-loss.toml \
  launch/campaigns/ideal-total-loss.toml launch/campaigns/ideal-motor-noise.toml \
  launch/campaigns/ideal-random-fault.toml \
  --method "${methods[@]}" --flights "$ideal_flights" --seed 1 --out "$ideal_out" "$@"
# The paper's single flights (ideal world, seed 1) with their figures: docs/results.md.
target/release/octo compare --results docs/results.md --out "${OCTO_PAPER_OUT:-runs/compare-paper}" --quiet
target/release/octo compare --campaign "$out" "$ideal_out" --readme README.md \
  --results docs/comparison.md --out "${OCTO_COMPARE_OUT:-runs/compare-campaigns}"
