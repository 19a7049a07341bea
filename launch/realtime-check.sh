#!/usr/bin/env bash
# Real-time check: fly the total-loss scenario (method hybrid, first D seconds, default 80 so
# that the first rotor loss at 75 s is in it) against the wall clock at 1 kHz, then the same
# in lockstep, and report the real-time run's timing and the largest position difference
# between the two. Run it on an otherwise idle machine. OCTO_README=docs/runtime.md also
# rewrites its block there ("Real time").
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
duration="${1:-80}"
cargo build --release --quiet --bins
octo="$root/target/release/octo"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
scenario="$root/launch/scenarios/total-loss.toml"
"$octo" run -s "$scenario" -m hybrid --mode realtime --duration-s "$duration" --out "$work/rt" 2>/dev/null > "$work/rt.txt"
"$octo" run -s "$scenario" -m hybrid --mode lockstep --duration-s "$duration" --out "$work/ls" 2>/dev/null > /dev/null
diff_line="$("$octo" diff "$work/rt" "$work/ls")"
block="$work/block.md"
{
  echo "Measured with \`OCTO_README=docs/runtime.md launch/realtime-check.sh $duration\` (total-loss, hybrid, ${duration} s at 1 kHz, then the same in lockstep):"
  echo
  echo '```'
  grep -E '^(realtime|plant tick|plant wake|  |fault at)' "$work/rt.txt"
  grep -oE 'false alarms [0-9]+' "$work/rt.txt" | sed 's/^/FDD: /'
  echo "against lockstep: $diff_line"
  echo '```'
} > "$block"
cat "$block"
if [ -n "${OCTO_README:-}" ]; then
  readme="$root/$OCTO_README"
  awk -v blockfile="$block" '
    /<!-- realtime check: begin -->/ { print; while ((getline line < blockfile) > 0) print line; skip = 1; next }
    /<!-- realtime check: end -->/ { skip = 0 }
    !skip { print }
  ' "$readme" > "$work/readme" && cp "$work/readme" "$readme"
  echo "updated $readme" >&2
fi
