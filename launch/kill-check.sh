#!/usr/bin/env bash
# Kill check: a real-time helix flight (total-loss scenario, method sta, first D seconds,
# default 20) whose controller is SIGKILLed halfway; reports the incident (outage in frames)
# and the largest position error after the take-off transient. OCTO_README=docs/runtime.md
# also rewrites its block there ("Deadlines, failures, incidents").
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
duration="${1:-20}"
cargo build --release --quiet --bins
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$root/target/release/octo" run -s "$root/launch/scenarios/total-loss.toml" -m sta --mode realtime \
  --duration-s "$duration" --json --out "$work/run" > "$work/summary.json" 2>/dev/null &
run=$!
until grep -qs started "$work/run/logs/octo-plant.jsonl"; do sleep 0.05; done
sleep "$(python3 -c "print($duration / 2)")"
pkill -KILL -f "octo-controller --run $work/run"
wait "$run"
python3 - "$work/summary.json" "$duration" <<'PY' | tee "$work/block.md"
import json, sys
s = json.load(open(sys.argv[1]))
i = s["incidents"][0]
tr = s["tracking"]
print(f"Measured with `OCTO_README=docs/runtime.md launch/kill-check.sh {sys.argv[2]}` (real-time total-loss helix, method sta, controller SIGKILLed at half time):")
print()
print(f"- incident: {i['service']} {i['kind']} at t = {i['t_s']:.3f} s ({i['detail']}), {i['action']}, outage {i['outage_frames']} frames ({i['outage_frames']} ms)")
restart = i.get("restart")
if restart == "warm":
    print(f"- restart: warm, from the checkpoint of frame {i['checkpoint_frame']} ({i['frame'] - i['checkpoint_frame']} frames before the frame the supervisor noticed the death at)")
else:
    print(f"- restart: {restart}")
print(f"- largest position error after the {tr['settle_s']:.0f} s take-off: {tr['max_error_m'] * 1000:.1f} mm (rms {tr['rms_error_m'] * 1000:.2f} mm); crashed: {s['crashed']}")
PY
if [ -n "${OCTO_README:-}" ]; then
  readme="$root/$OCTO_README"
  awk -v blockfile="$work/block.md" '
    /<!-- kill check: begin -->/ { print; while ((getline line < blockfile) > 0) print line; skip = 1; next }
    /<!-- kill check: end -->/ { skip = 0 }
    !skip { print }
  ' "$readme" > "$work/readme" && cp "$work/readme" "$readme"
  echo "updated $readme" >&2
fi
