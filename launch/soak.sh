#!/usr/bin/env bash
# Soak test: a real-time flight of MINUTES minutes (hover, launch/scenarios/soak.toml) with a
# random stage SIGKILLed every minute and random injections, sampling every process's RSS and
# open file descriptors every second; reports the growth per hour, incidents, leftovers,
# crashes and the largest deviation, and exits 1 when a soak criterion fails.
#
#   launch/soak.sh 60                      # one hour
#   launch/soak.sh --kill-every 30 10      # ten minutes, a kill every 30 s
#   launch/soak.sh --help                  # every option
#
# Uses the release binaries (cargo build --release) of $OCTO_BIN_DIR, else
# $CARGO_TARGET_DIR/release, else target/release. The work is done by launch/soak.py
# (Python 3, standard library only).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if ! command -v python3 > /dev/null; then
  echo "launch/soak.sh: python3 is needed (not found on PATH)" >&2
  exit 2
fi
exec python3 "$root/launch/soak.py" "$@"
