#!/usr/bin/env bash
# Kill check: three real-time helix flights (total-loss scenario, method sta, the first D
# seconds, default 90): one untouched, one whose controller is SIGKILLed 10 s before the end —
# at 80 s by default, 5 s after motor 1's total loss, while the controller's integrators hold
# the lost rotor's torque — and restarted warm (from its checkpoint, the default), one killed
# the same way and restarted cold (`[supervision] warm_restart = false`). Reports the warm
# run's incident and, for each flight, the largest position error in the 2 s after the kill
# (the outage: commands held) and from 2 s to 8 s after it (what the restarted controller
# does): a warm restart should show nothing beyond the outage's held commands, a cold one its
# integrators starting from zero. OCTO_README=docs/runtime.md also rewrites its block there
# ("Deadlines, failures, incidents").
#
#   launch/kill-check.sh [SECONDS]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
duration="${1:-90}"
case "$duration" in
  *[!0-9]*|"") echo "launch/kill-check.sh: SECONDS must be a whole number, got '$duration'" >&2; exit 2 ;;
esac
if [ "$duration" -lt 20 ]; then
  echo "launch/kill-check.sh: at least 20 s (the kill comes 10 s before the end, after the 5 s take-off)" >&2
  exit 2
fi
cargo build --release --quiet --bins
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp "$root/launch/scenarios/total-loss.toml" "$work/warm.toml"
{ cat "$root/launch/scenarios/total-loss.toml"; printf '\n[supervision]\nwarm_restart = false\n'; } > "$work/cold.toml"

# fly NAME SCENARIO KILL(yes/no)
fly() {
  "$root/target/release/octo" run -s "$2" -m sta --mode realtime --duration-s "$duration" \
    --json --out "$work/$1" > "$work/$1.json" 2>/dev/null &
  local run=$!
  until grep -qs started "$work/$1/logs/octo-plant.jsonl"; do sleep 0.05; done
  if [ "$3" = yes ]; then
    sleep "$((duration - 10))"
    pkill -KILL -f "octo-controller --run $work/$1" || true
  fi
  wait "$run"
}
fly none "$work/warm.toml" no
fly warm "$work/warm.toml" yes
fly cold "$work/cold.toml" yes

python3 - "$work" "$duration" <<'PY' | tee "$work/block.md"
import csv, json, sys
work, duration = sys.argv[1], sys.argv[2]
runs = {n: json.load(open(f"{work}/{n}.json")) for n in ["none", "warm", "cold"]}

def window_max_mm(name, t0, t1):
    with open(f"{work}/{name}/timeseries.csv") as f:
        errs = [float(r["error_m"]) for r in csv.DictReader(f) if t0 <= float(r["t_s"]) <= t1]
    return max(errs) * 1000 if errs else float("nan")

s = runs["warm"]
i = s["incidents"][0]
print(f"Measured with `OCTO_README=docs/runtime.md launch/kill-check.sh {duration}` (three real-time total-loss helix flights of {duration} s, method sta; the controller SIGKILLed 10 s before the end in two of them, restarted warm and cold):")
print()
print(f"- incident (warm flight): {i['service']} {i['kind']} at t = {i['t_s']:.3f} s ({i['detail']}), {i['action']}, outage {i['outage_frames']} frames ({i['outage_frames']} ms)")
if i.get("restart") == "warm":
    print(f"- restart: warm, from the checkpoint of frame {i['checkpoint_frame']} ({i['frame'] - i['checkpoint_frame']} frames before the frame the supervisor noticed the death at)")
else:
    print(f"- restart: {i.get('restart')}")
print()
print("| flight | restart | outage (ms) | largest error, 0–2 s after the kill (mm) | largest error, 2–8 s after the kill (mm) | largest error after the take-off (mm) | crashed |")
print("|---|---|---|---|---|---|---|")
for name, label in [("none", "not killed"), ("warm", "killed"), ("cold", "killed")]:
    r = runs[name]
    inc = r.get("incidents") or [{}]
    t_kill = inc[0].get("t_s", i["t_s"])
    outage = inc[0].get("outage_frames")
    print(f"| {label} | {inc[0].get('restart') or '—'} | {outage if outage is not None else '—'} | {window_max_mm(name, t_kill, t_kill + 2.0):.2f} | {window_max_mm(name, t_kill + 2.0, t_kill + 8.0):.2f} | {r['tracking']['max_error_m'] * 1000:.1f} | {r['crashed']} |")
print()
print(f"(The untouched flight's windows are the warm flight's, from t = {i['t_s']:.3f} s.)")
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
