#!/usr/bin/env bash
# Real-time benchmark: a real-time run of the total-loss scenario (method hybrid) with
# cyclictest (Debian's rt-tests) measuring the same machine at the same time, at the same
# 1 ms interval and the same scheduling: SCHED_FIFO 80 with locked memory (octo run's real-time
# default; cyclictest -p80 -m), or both at normal priority with --sched-other. Prints the
# plant's wake-up lateness next to cyclictest's (and their ratio), the end-to-end
# state→command latency against the stages' serial wake-up lateness, and the CPU use of
# each service. OCTO_README=docs/runtime.md also
# rewrites its block there ("Jitter against cyclictest").
#
#   launch/bench.sh [SECONDS] [--sched-other] [--wait block|due]   # default 60 s, SCHED_FIFO 80
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
duration=60
sched=fifo
wait_arg=()
wait_name=""
args=("$@")
i=0
while [ $i -lt ${#args[@]} ]; do
  a="${args[$i]}"
  i=$((i + 1))
  case "$a" in
    --sched-other) sched=other ;;
    --wait)
      wait_name="${args[$i]:-}"
      i=$((i + 1))
      case "$wait_name" in
        block|due) wait_arg=(--wait "$wait_name") ;;
        *) echo "launch/bench.sh: --wait takes block or due, got '$wait_name' (see --help)" >&2; exit 2 ;;
      esac
      ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *[!0-9]*|"") echo "launch/bench.sh: SECONDS must be a whole number, got '$a' (see --help)" >&2; exit 2 ;;
    *) duration="$a" ;;
  esac
done
if [ "$sched" = fifo ]; then
  ct_sched=(-p80 -m)
  run_sched=(--sched-fifo 80)
  sched_text="both at SCHED_FIFO 80 with locked memory (cyclictest -p80 -m; octo run's real-time default, the stages 79, 78, 77)"
else
  ct_sched=()
  run_sched=(--sched-other)
  sched_text="both at normal scheduling priority"
fi
if ! command -v cyclictest >/dev/null; then
  echo "cyclictest not found: installing Debian's rt-tests" >&2
  apt-get install -y -q rt-tests >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q rt-tests >/dev/null; }
fi
cargo build --release --quiet --bins
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cyclictest -q -t1 -i1000 "${ct_sched[@]}" -D"${duration}" -h200000 --histfile="$work/cyclictest.hist" > "$work/cyclictest.txt" 2>&1 &
ct=$!
"$root/target/release/octo" run -s "$root/launch/scenarios/total-loss.toml" -m hybrid --mode realtime \
  --duration-s "$duration" "${run_sched[@]}" ${wait_arg[@]+"${wait_arg[@]}"} --json --out "$work/run" > "$work/summary.json" 2>/dev/null &
run=$!
# CPU of each service: cumulative utime+stime ticks, sampled until the run ends.
: > "$work/cpu.txt"
while kill -0 "$run" 2>/dev/null; do
  for svc in octo-plant octo-controller octo-fdd octo-allocator; do
    for pid in $(pgrep -f "$svc --run $work/run" || true); do
      read -r -a st < "/proc/$pid/stat" 2>/dev/null || continue
      echo "$svc ${st[13]} ${st[14]}" >> "$work/cpu.txt"
    done
  done
  sleep 1
done
wait "$run"
wait "$ct" || true
python3 - "$work" "$duration" "$(getconf CLK_TCK)" "$sched_text" "$*" <<'PY' | tee "$work/block.md"
import json, sys
work, duration, hz = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
sched_text, args = sys.argv[4], sys.argv[5]
s = json.load(open(f"{work}/summary.json"))
t = s["timing"]
# cyclictest histogram: "<latency µs> <count>" lines, comments start with #.
hist = []
for line in open(f"{work}/cyclictest.hist"):
    if line.startswith("#") or not line.strip():
        continue
    parts = line.split()
    if len(parts) >= 2 and parts[0].isdigit():
        hist.append((int(parts[0]), int(parts[1])))
total = sum(c for _, c in hist)
def pct(q):
    acc = 0
    for us, c in hist:
        acc += c
        if acc >= q * total:
            return float(us)
    return float(hist[-1][0]) if hist else 0.0
ct_max = max((us for us, c in hist if c > 0), default=0)
overflow = 0
for line in open(f"{work}/cyclictest.hist"):
    if "Histogram Overflows" in line:
        overflow = int(line.split(":")[1].split()[0])
lat = t["wakeup_lateness_us"]
rows = [("p50", lat["p50_us"], pct(0.5)), ("p99", lat["p99_us"], pct(0.99)), ("p99.9", lat["p999_us"], pct(0.999)), ("max", lat["max_us"], float(ct_max))]
print(f"Measured with `OCTO_README=docs/runtime.md launch/bench.sh {args}` ({duration:.0f} s real-time total-loss run, method hybrid, cyclictest -t1 -i1000 at the same time, {sched_text}, this 2-core VM):")
sc = t.get("scheduling")
if sc:
    print()
    got = ", ".join(f"{k} {v['policy']} {v['priority']}" + (" locked" if v["memory_locked"] else "") for k, v in sc["stages"].items())
    print(f"Scheduling the services got (summary `timing.scheduling`): {got}.")
print()
print("| wake-up lateness | plant (µs) | cyclictest (µs) | ratio |")
print("|---|---|---|---|")
for name, plant, ct in rows:
    ratio = plant / ct if ct > 0 else float("nan")
    print(f"| {name} | {plant:.1f} | {ct:.1f} | {ratio:.2f} |")
print()
e = t["end_to_end_us"]
print(f"Plant wake-ups counted: {lat['count']} (ticks it slept for; {t['overruns']} more ticks ran back to back catching up after stalls, with lateness up to {t['tick_lateness_us']['max_us']:.0f} µs); cyclictest: {total} wake-ups, {overflow} beyond its 200 ms histogram. End-to-end state→motor command: p50 {e['p50_us']:.1f} µs, p99 {e['p99_us']:.1f} µs, p99.9 {e['p999_us']:.1f} µs, max {e['max_us']:.0f} µs. Deadline misses {t['deadline_misses']} (" + ", ".join(f"{k} {v['deadline_misses']}" for k, v in t["stages"].items()) + f"), commands held {t['commands_held']}, overruns {t['overruns']}.")
print()
# The chain's serial wake-ups: the state wakes the controller and the FDD (the allocator waits
# for the later of the two), their outputs wake the allocator; the state→command latency pays
# those, plus the stages' work.
st = t["stages"]
print("| stage | wake-up lateness p50 / p99 (µs) | exec p50 (µs) | latency from the state p50 (µs) |")
print("|---|---|---|---|")
for name in ["controller", "fdd", "allocator"]:
    w, x, l = st[name]["wakeup_us"], st[name]["exec_us"], st[name]["latency_us"]
    print(f"| {name} | {w['p50_us']:.1f} / {w['p99_us']:.1f} | {x['p50_us']:.1f} | {l['p50_us']:.1f} |")
serial = max(st["controller"]["wakeup_us"]["p50_us"], st["fdd"]["wakeup_us"]["p50_us"]) + st["allocator"]["wakeup_us"]["p50_us"]
print()
print(f"Serial wake-ups along the chain at the median (the later of controller and FDD, then the allocator): {serial:.1f} µs; state→command p50 {e['p50_us']:.1f} µs = {e['p50_us'] / serial:.2f} × that sum (target ≤ 2).")
print()
last = {}
for line in open(f"{work}/cpu.txt"):
    svc, ut, stt = line.split()
    last[svc] = (int(ut) + int(stt)) / hz
print("| service | CPU (s) | CPU (% of one core) |")
print("|---|---|---|")
for svc in ["octo-plant", "octo-controller", "octo-fdd", "octo-allocator"]:
    cpu = last.get(svc, 0.0)
    print(f"| {svc} | {cpu:.2f} | {100 * cpu / duration:.1f} |")
PY
if [ -n "${OCTO_README:-}" ]; then
  readme="$root/$OCTO_README"
  # Its own block for each choice: "bench realtime" (SCHED_FIFO, octo run's wait), with
  # " sched-other" (normal priority) and " wait-W" (--wait W) appended.
  marker="bench realtime"
  [ "$sched" = other ] && marker="$marker sched-other"
  [ -n "$wait_name" ] && marker="$marker wait-$wait_name"
  if ! grep -qF "<!-- $marker: begin -->" "$readme"; then
    echo "launch/bench.sh: $readme has no <!-- $marker: begin --> block; nothing rewritten" >&2
    exit 1
  fi
  awk -v blockfile="$work/block.md" -v begin="<!-- $marker: begin -->" -v end="<!-- $marker: end -->" '
    $0 == begin { print; while ((getline line < blockfile) > 0) print line; skip = 1; next }
    $0 == end { skip = 0 }
    !skip { print }
  ' "$readme" > "$work/readme" && cp "$work/readme" "$readme"
  echo "updated $readme" >&2
fi
