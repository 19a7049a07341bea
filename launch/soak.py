#!/usr/bin/env python3
"""The soak test behind launch/soak.sh (see its --help). Python 3 standard library only.

Flies one real-time run (`octo run --mode realtime`) for the soak's length, SIGKILLs a random
stage (controller, FDD or allocator) every --kill-every seconds, makes random injections
(`octo inject`), samples every second each process's RSS (/proc/PID/status) and open file
descriptors (/proc/PID/fd), and at the end writes soak.json, samples.csv and soak.txt into the
output folder and prints the report. Exit 0 when every soak criterion holds, 1 when one
fails (named), 2 for bad arguments or a soak that could not be carried out.
"""

import argparse
import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from datetime import datetime, timezone

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The processes sampled: the four stages (by their binaries' names, `octo-<stage>`) and the
# supervisor (the `octo run` process itself).
STAGES = ["plant", "controller", "fdd", "allocator"]
PROCESSES = STAGES + ["supervisor"]
KILLABLE = ["controller", "fdd", "allocator"]
# Soak criteria.
RSS_LIMIT_MB_PER_H = 1.0
DEVIATION_LIMIT_M = 0.5
# The first seconds of a process incarnation are start-up (allocations, first pages of the
# shared memory, the flight log's first chunk), not growth: left out of the fits.
WARMUP_S = 10.0


class SoakError(Exception):
    """The soak could not be carried out (exit 2)."""


def positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def non_negative_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return v


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="launch/soak.sh",
        description=(
            "Soak test: a real-time flight of MINUTES minutes (hover at 5 m, "
            "launch/scenarios/soak.toml, method hybrid) with a random stage (controller, FDD "
            "or allocator) SIGKILLed every --kill-every seconds and random injections "
            "(octo inject); every second each process's RSS and open file descriptors are "
            "sampled. The report (soak.txt, soak.json, samples.csv in --out) gives the RSS "
            "growth per hour per process (a linear fit per process incarnation), the fd "
            "growth, the kills, injections and incidents, what the run left behind, the "
            "run's exit status and the largest deviation from the reference."
        ),
        epilog=(
            "Exit codes: 0 every criterion held; 1 a criterion failed (named in the report): "
            f"RSS growth >= {RSS_LIMIT_MB_PER_H} MB/h for a process, fd growth, leftovers "
            f"(namespace files, /dev/shm segments, processes), a crash (the run's exit status "
            f"or summary), a deviation > {DEVIATION_LIMIT_M} m; 2 bad arguments or the soak "
            "could not be run. The binaries are taken from $OCTO_BIN_DIR, else "
            "$CARGO_TARGET_DIR/release, else target/release (build them with "
            "`cargo build --release`)."
        ),
    )
    p.add_argument("minutes", type=positive_float, nargs="?", metavar="MINUTES",
                   help="length of the soak, minutes (simulated = wall-clock time)")
    # Hidden: the length in seconds instead, for short tests.
    p.add_argument("--seconds", type=positive_float, help=argparse.SUPPRESS)
    p.add_argument("--kill-every", type=non_negative_float, default=60.0, metavar="S",
                   help="SIGKILL a random stage every S seconds (0: never; default 60)")
    p.add_argument("--inject-every", type=non_negative_float, default=90.0, metavar="S",
                   help="start a random injection every S seconds (0: never; default 90)")
    p.add_argument("--inject-hold", type=positive_float, default=20.0, metavar="S",
                   help="clear each injection after S seconds (default 20)")
    p.add_argument("--scenario", default=os.path.join(ROOT, "launch", "scenarios", "soak.toml"),
                   metavar="FILE", help="scenario (default launch/scenarios/soak.toml)")
    p.add_argument("--method", default="hybrid", help="control method (default hybrid)")
    p.add_argument("--log", default="full", choices=["none", "summary", "full"],
                   help="what the run folder gets (octo run --log; default full)")
    p.add_argument("--sched-fifo", type=int, default=None, metavar="PRIO",
                   help="the plant's SCHED_FIFO priority (1-99; the stages one less each), "
                        "with locked memory (octo run --sched-fifo; default: octo run's "
                        "real-time default, 80)")
    p.add_argument("--sched-other", action="store_true",
                   help="run at normal priority, memory not locked (octo run --sched-other)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the kills' and injections' draws (default: from the clock)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder, must not exist or be empty (default runs/soak-<UTC time>)")
    a = p.parse_args(argv)
    if a.minutes is None and a.seconds is None:
        p.error("MINUTES is required (e.g. `launch/soak.sh 60` for one hour)")
    a.duration_s = a.seconds if a.seconds is not None else a.minutes * 60.0
    if a.duration_s > 86400.0:
        p.error(f"at most 1440 minutes (a scenario flies at most 86 400 s), got {a.duration_s / 60:g}")
    if a.duration_s < 1.0:
        p.error("the soak must last at least one second")
    if not os.path.isfile(a.scenario):
        p.error(f"no scenario file {a.scenario}")
    if a.sched_fifo is not None and not 1 <= a.sched_fifo <= 99:
        p.error(f"--sched-fifo must be 1..=99, got {a.sched_fifo}")
    if a.sched_fifo is not None and a.sched_other:
        p.error("--sched-fifo and --sched-other exclude each other")
    if a.seed is None:
        a.seed = int(time.time())
    if a.out is None:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        a.out = os.path.join(ROOT, "runs", f"soak-{stamp}")
    if os.path.exists(a.out) and (not os.path.isdir(a.out) or os.listdir(a.out)):
        p.error(f"--out {a.out} exists and is not an empty folder")
    return a


def bin_dir():
    d = os.environ.get("OCTO_BIN_DIR")
    if not d:
        target = os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target")
        d = os.path.join(target, "release")
    for name in ["octo"] + [f"octo-{s}" for s in STAGES]:
        if not os.access(os.path.join(d, name), os.X_OK):
            raise SoakError(f"{os.path.join(d, name)} is missing: build with `cargo build --release` "
                            "(or point OCTO_BIN_DIR at the binaries)")
    return d


# ---------------------------------------------------------------------------------------------
# /proc


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return [p.decode(errors="replace") for p in f.read().split(b"\0") if p]
    except OSError:
        return None


def run_processes(run_dir):
    """{stage: pid} of the live stage processes of the run (their command line names the run
    folder: `octo-<stage> --run <run_dir>`)."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        argv = cmdline(int(entry))
        if not argv or run_dir not in argv:
            continue
        base = os.path.basename(argv[0])
        if base.startswith("octo-") and base[5:] in STAGES:
            # A zombie (killed, not yet reaped) has an empty cmdline and is skipped above.
            found[base[5:]] = int(entry)
    return found


STATUS_FIELDS = ["VmRSS", "RssAnon", "RssFile", "RssShmem"]


def sample(pid):
    """(VmRSS, RssAnon, RssFile, RssShmem in kB, open fds) of a process (VmRSS is the sum of
    the other three), or None when it is gone."""
    try:
        kb = {}
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                key = line.split(":", 1)[0]
                if key in STATUS_FIELDS:
                    kb[key] = int(line.split()[1])
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    if "VmRSS" not in kb:
        return None
    return (*(kb.get(k, 0) for k in STATUS_FIELDS), fds)


def git_commit():
    """The checkout's commit (with `-dirty` when it has changes), or None outside git."""
    try:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return (head + ("-dirty" if dirty else "")) or None


def loadavg():
    try:
        with open("/proc/loadavg") as f:
            return [float(x) for x in f.read().split()[:3]]
    except OSError:
        return None


# ---------------------------------------------------------------------------------------------
# octo


def octo(bins, *args, timeout=30):
    return subprocess.run([os.path.join(bins, "octo"), *args], capture_output=True, text=True,
                          timeout=timeout)


def monitor_pid(bins, run_id, stage):
    """The stage's pid as `octo monitor --once --json` reports it, or None."""
    try:
        r = octo(bins, "monitor", "--once", "--json", "--run", run_id, timeout=15)
        snap = json.loads(r.stdout)
    except (subprocess.TimeoutExpired, ValueError):
        return None
    for s in snap.get("stages", []):
        if s.get("name") == stage and s.get("state") == "running" and s.get("pid"):
            return int(s["pid"])
    return None


def clean_dry_run(bins):
    """The dead runs `octo clean --dry-run --json` would remove (ids), or None when it fails."""
    try:
        r = octo(bins, "clean", "--dry-run", "--json")
        report = json.loads(r.stdout)
    except (subprocess.TimeoutExpired, ValueError):
        return None
    out = []
    for d in report.get("dead_runs", report.get("dead", [])):
        out.append(d.get("id") or d.get("run_id") or json.dumps(d, sort_keys=True))
    return out


def namespace_leftovers(namespace):
    """What is left of the run's namespace: its folder in the namespace root, its /dev/shm
    segments (the same check as octo_runtime::bus::namespace_leftovers)."""
    left = []
    prefix = namespace["prefix"]
    for name in sorted(os.listdir("/dev/shm")):
        if name.startswith(prefix):
            left.append(f"/dev/shm/{name}")
    if os.path.exists(namespace["root_path"]):
        left.append(namespace["root_path"])
    return left


# ---------------------------------------------------------------------------------------------
# The analysis


def fit_slope(ts, ys):
    """Least-squares slope dy/dt."""
    n = len(ts)
    mt = sum(ts) / n
    my = sum(ys) / n
    stt = sum((t - mt) ** 2 for t in ts)
    if stt == 0:
        return 0.0
    return sum((t - mt) * (y - my) for t, y in zip(ts, ys)) / stt


def median(xs):
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2


def analyse_process(rows):
    """rows: (t_s, pid, rss, anon, file, shmem (kB), fds) of one process, in time order. Per incarnation
    (pid): RSS growth by a linear fit after the warm-up, fd counts; the process's growth is the
    duration-weighted mean over incarnations with at least 30 s of fitted samples."""
    by_pid = {}
    for r in rows:
        by_pid.setdefault(r[1], []).append(r)
    incarnations = []
    for pid, rs in by_pid.items():
        t0 = rs[0][0]
        fitted = [r for r in rs if r[0] - t0 >= WARMUP_S]
        inc = {
            "pid": pid,
            "first_s": round(rs[0][0], 1),
            "last_s": round(rs[-1][0], 1),
            "samples": len(rs),
            "rss_first_kb": rs[0][2],
            "rss_last_kb": rs[-1][2],
            "rss_max_kb": max(r[2] for r in rs),
            "fds_first": rs[0][6],
            "fds_last": rs[-1][6],
            "fds_max": max(r[6] for r in rs),
            "fitted_s": 0.0,
            "rss_growth_mb_per_h": None,
            "rss_anon_growth_mb_per_h": None,
            "rss_file_growth_mb_per_h": None,
            "rss_shmem_growth_mb_per_h": None,
            "fd_growth": None,
        }
        if len(fitted) >= 2:
            ts = [r[0] for r in fitted]
            inc["fitted_s"] = round(ts[-1] - ts[0], 1)
            # kB/s → MB/h (1 MB = 1000 kB, the unit of the criterion).
            inc["rss_growth_mb_per_h"] = fit_slope(ts, [r[2] for r in fitted]) * 3.6
            inc["rss_anon_growth_mb_per_h"] = fit_slope(ts, [r[3] for r in fitted]) * 3.6
            inc["rss_file_growth_mb_per_h"] = fit_slope(ts, [r[4] for r in fitted]) * 3.6
            inc["rss_shmem_growth_mb_per_h"] = fit_slope(ts, [r[5] for r in fitted]) * 3.6
            k = min(10, len(fitted))
            inc["fd_growth"] = median([r[6] for r in fitted[-k:]]) - median([r[6] for r in fitted[:k]])
        incarnations.append(inc)
    long_ones = [i for i in incarnations if i["fitted_s"] >= 30.0]
    summary = {"incarnations": incarnations, "samples": len(rows)}
    kinds = ["rss", "rss_anon", "rss_file", "rss_shmem"]
    if long_ones:
        w = sum(i["fitted_s"] for i in long_ones)
        for k in kinds:
            key = f"{k}_growth_mb_per_h"
            summary[key] = sum(i[key] * i["fitted_s"] for i in long_ones) / w
        summary["fd_growth"] = max(i["fd_growth"] for i in long_ones)
        summary["fitted_s"] = round(w, 1)
    else:
        for k in kinds:
            summary[f"{k}_growth_mb_per_h"] = None
        summary["fd_growth"] = None
        summary["fitted_s"] = 0.0
    summary["rss_max_kb"] = max((r[2] for r in rows), default=None)
    summary["fds_max"] = max((r[6] for r in rows), default=None)
    return summary


def timeseries_max_error(run_dir, settle_s):
    """Largest error_m of timeseries.csv (10 ms rows) after settle_s, or None without it."""
    path = os.path.join(run_dir, "timeseries.csv")
    if not os.path.exists(path):
        return None
    best = 0.0
    with open(path, newline="") as f:
        r = csv.reader(f)
        head = next(r, None)
        if not head or "error_m" not in head:
            return None
        it, ie = head.index("t_s"), head.index("error_m")
        for row in r:
            if float(row[it]) >= settle_s:
                best = max(best, float(row[ie]))
    return best


# ---------------------------------------------------------------------------------------------
# The soak


def soak(a):
    bins = bin_dir()
    out = os.path.abspath(a.out)
    os.makedirs(out, exist_ok=True)
    run_dir = os.path.join(out, "run")
    rng = random.Random(a.seed)
    started_utc = datetime.now(timezone.utc).isoformat(timespec="seconds")
    commit = git_commit()
    dead_before = clean_dry_run(bins) or []
    load_start = loadavg()
    cmd = [os.path.join(bins, "octo"), "run", "-s", os.path.abspath(a.scenario), "-m", a.method,
           "--mode", "realtime", "--duration-s", repr(a.duration_s), "--log", a.log, "--json",
           "--out", run_dir]
    if a.sched_fifo is not None:
        cmd += ["--sched-fifo", str(a.sched_fifo)]
    if a.sched_other:
        cmd += ["--sched-other"]
    print(f"soak: {a.duration_s:g} s real time, {' '.join(cmd)}", flush=True)
    with open(os.path.join(out, "summary.json"), "w") as so, \
            open(os.path.join(out, "octo-run.stderr.log"), "w") as se:
        run = subprocess.Popen(cmd, stdout=so, stderr=se)
    # Frame 0: the plant's log says it started.
    plant_log = os.path.join(run_dir, "logs", "octo-plant.jsonl")
    deadline = time.monotonic() + 120
    while True:
        if run.poll() is not None:
            raise SoakError(f"octo run ended (exit {run.returncode}) before the flight started; "
                            f"see {out}/octo-run.stderr.log")
        try:
            with open(plant_log) as f:
                if "started" in f.read():
                    break
        except OSError:
            pass
        if time.monotonic() > deadline:
            run.kill()
            raise SoakError("the flight did not start within 120 s")
        time.sleep(0.05)
    t_start = time.monotonic()
    with open(os.path.join(run_dir, "run.json")) as f:
        spec = json.load(f)
    namespace, run_id = spec["namespace"], spec["run_id"]

    kills, injections = [], []
    next_kill = a.kill_every if a.kill_every > 0 else float("inf")
    next_inject = a.inject_every if a.inject_every > 0 else float("inf")
    active = None  # (motor, clear at t)
    samples_csv = open(os.path.join(out, "samples.csv"), "w", newline="")
    w = csv.writer(samples_csv)
    w.writerow(["t_s", "process", "pid", "rss_kb", "rss_anon_kb", "rss_file_kb", "rss_shmem_kb",
                "fds"])
    rows = {p: [] for p in PROCESSES}
    rounds = 0
    last_progress = 0.0
    # Injections and kills stop a few seconds before the end, so the run ends as it flies.
    quiet_from = a.duration_s - 5.0
    while run.poll() is None:
        t = time.monotonic() - t_start
        live = run_processes(run_dir)
        live["supervisor"] = run.pid
        for name, pid in live.items():
            s = sample(pid)
            if s is None:
                continue
            rows[name].append((t, pid, *s))
            w.writerow([f"{t:.2f}", name, pid, *s])
        rounds += 1
        if t >= next_kill and t < quiet_from:
            next_kill += a.kill_every
            stage = rng.choice(KILLABLE)
            pid = monitor_pid(bins, run_id, stage)
            source = "monitor"
            if pid is None:
                pid, source = run_processes(run_dir).get(stage), "/proc"
            # Never anything but this run's process of that stage.
            argv = cmdline(pid) if pid else None
            if argv and run_dir in argv and os.path.basename(argv[0]) == f"octo-{stage}":
                os.kill(pid, signal.SIGKILL)
                kills.append({"t_s": round(t, 2), "stage": stage, "pid": pid, "pid_from": source})
            else:
                kills.append({"t_s": round(t, 2), "stage": stage, "pid": None,
                              "skipped": "no live process of the stage"})
        if active and t >= active[1]:
            r = octo(bins, "inject", "--run", run_id, "--motor", str(active[0]), "--clear")
            injections.append({"t_s": round(t, 2), "motor": active[0], "kind": "clear",
                               "exit": r.returncode})
            active = None
        if active is None and t >= next_inject and t + a.inject_hold < quiet_from:
            next_inject += a.inject_every
            motor = rng.randint(1, 8)
            if rng.random() < 0.5:
                kind, value = "loss", round(rng.uniform(0.05, 0.3), 3)
            else:
                kind, value = "noise-sigma", round(rng.uniform(10.0, 50.0), 1)
            r = octo(bins, "inject", "--run", run_id, "--motor", str(motor), f"--{kind}", str(value))
            injections.append({"t_s": round(t, 2), "motor": motor, "kind": kind, "value": value,
                               "exit": r.returncode})
            active = (motor, t + a.inject_hold)
        if t - last_progress >= 300:
            last_progress = t
            print(f"soak: t = {t:.0f} s, {len(kills)} kills, {len(injections)} injections", flush=True)
        # Sample once a second, on the second.
        time.sleep(max(0.0, t_start + rounds - time.monotonic()))
    samples_csv.close()
    exit_code = run.returncode
    wall_s = time.monotonic() - t_start
    load_end = loadavg()

    # After the run: what it left behind.
    time.sleep(1.0)
    ns_left = namespace_leftovers(namespace)
    dead_after = clean_dry_run(bins)
    new_dead = [d for d in (dead_after or []) if d not in dead_before]
    procs_left = [f"{n} pid {p}" for n, p in run_processes(run_dir).items()]

    summary = None
    for path in [os.path.join(out, "summary.json"), os.path.join(run_dir, "summary.json")]:
        try:
            with open(path) as f:
                summary = json.load(f)
            break
        except (OSError, ValueError):
            continue
    incidents = (summary or {}).get("incidents", [])
    by_kind = {}
    for i in incidents:
        key = f"{i.get('service')} {i.get('kind')}"
        by_kind[key] = by_kind.get(key, 0) + 1
    tracking = (summary or {}).get("tracking", {})
    max_error = tracking.get("max_error_m")
    ts_max = timeseries_max_error(run_dir, tracking.get("settle_s", 0.0))
    crashed = exit_code != 0 or summary is None or bool(summary.get("crashed"))

    processes = {p: analyse_process(rows[p]) for p in PROCESSES}
    failed = []
    for p in PROCESSES:
        g = processes[p]["rss_growth_mb_per_h"]
        if g is not None and g >= RSS_LIMIT_MB_PER_H:
            failed.append(f"rss growth: {p} {g:.3f} MB/h >= {RSS_LIMIT_MB_PER_H} MB/h")
        fdg = processes[p]["fd_growth"]
        if fdg is not None and fdg > 0:
            failed.append(f"fd growth: {p} +{fdg:g} open files")
    if ns_left or new_dead or procs_left:
        failed.append(f"leftovers: {len(ns_left) + len(new_dead) + len(procs_left)}")
    if crashed:
        failed.append(f"crash: octo run exit {exit_code}, summary crashed = "
                      f"{None if summary is None else summary.get('crashed')}")
    if max_error is None or max_error > DEVIATION_LIMIT_M:
        failed.append(f"deviation: max error {max_error} m > {DEVIATION_LIMIT_M} m")

    report = {
        "started_utc": started_utc,
        "commit": commit,
        "command": ["launch/soak.sh", *sys.argv[1:]],
        "octo_run": cmd,
        "scenario": os.path.abspath(a.scenario),
        "method": a.method,
        "log": a.log,
        "sched_fifo": a.sched_fifo,
        "sched_other": a.sched_other,
        "scheduling": ((summary or {}).get("timing") or {}).get("scheduling"),
        "duration_s": a.duration_s,
        "wall_s": round(wall_s, 1),
        "seed": a.seed,
        "kill_every_s": a.kill_every,
        "inject_every_s": a.inject_every,
        "load_average_start": load_start,
        "load_average_end": load_end,
        "sample_rounds": rounds,
        "samples": sum(len(r) for r in rows.values()),
        "warmup_s": WARMUP_S,
        "processes": processes,
        "kills": kills,
        "injections": injections,
        "incidents": {"count": len(incidents), "by_kind": by_kind, "list": incidents},
        "leftovers": {"count": len(ns_left) + len(new_dead) + len(procs_left),
                      "namespace": ns_left, "dead_runs": new_dead, "processes": procs_left},
        "run_exit_code": exit_code,
        "crashed": crashed,
        "max_error_m": max_error,
        "timeseries_max_error_m": ts_max,
        "steps": (summary or {}).get("steps"),
        "deadline_misses": ((summary or {}).get("timing") or {}).get("deadline_misses"),
        "failed": failed,
        "ok": not failed,
    }
    with open(os.path.join(out, "soak.json"), "w") as f:
        json.dump(report, f, indent=1)
        f.write("\n")
    text = render(report, out)
    with open(os.path.join(out, "soak.txt"), "w") as f:
        f.write(text)
    print(text, end="", flush=True)
    return 0 if not failed else 1


def fmt(x, spec):
    return "n/a" if x is None else format(x, spec)


def describe_scheduling(r):
    """What the services got (the summary's timing.scheduling), else what was asked."""
    sc = r.get("scheduling")
    if sc:
        return ", ".join(f"{k} {v['policy']} {v['priority']}" + (" locked" if v["memory_locked"] else "")
                         for k, v in sc["stages"].items())
    if r.get("sched_other"):
        return "normal (asked)"
    return f"SCHED_FIFO {r['sched_fifo'] or 80} (asked; not reported)"


def render(r, out):
    lines = [
        f"soak {r['started_utc']}: {r['duration_s']:g} s real time ({r['wall_s']:g} s wall), "
        f"method {r['method']}, log {r['log']}, seed {r['seed']}, commit {r['commit']}, "
        f"scheduling {describe_scheduling(r)}",
        f"load average {r['load_average_start']} at the start, {r['load_average_end']} at the end",
        f"{r['sample_rounds']} sampling rounds, {r['samples']} samples; fits leave out each "
        f"incarnation's first {r['warmup_s']:g} s",
        "",
        "growth per hour (MB/h) of VmRSS = anonymous + file + shared memory:",
        f"{'process':<11} {'incarn.':>7} {'RSS':>8} {'anon':>8} {'file':>8} {'shmem':>8} "
        f"{'RSS max kB':>10} {'fd growth':>9} {'fds max':>7}",
    ]
    for p, s in r["processes"].items():
        lines.append(
            f"{p:<11} {len(s['incarnations']):>7} {fmt(s['rss_growth_mb_per_h'], '.3f'):>8} "
            f"{fmt(s['rss_anon_growth_mb_per_h'], '.3f'):>8} "
            f"{fmt(s['rss_file_growth_mb_per_h'], '.3f'):>8} "
            f"{fmt(s['rss_shmem_growth_mb_per_h'], '.3f'):>8} {fmt(s['rss_max_kb'], 'd'):>10} "
            f"{fmt(s['fd_growth'], 'g'):>9} {fmt(s['fds_max'], 'd'):>7}")
    by_stage = {}
    for k in r["kills"]:
        if k.get("pid"):
            by_stage[k["stage"]] = by_stage.get(k["stage"], 0) + 1
    lines += [
        "",
        f"kills: {sum(by_stage.values())} ({', '.join(f'{s} {n}' for s, n in sorted(by_stage.items())) or 'none'})",
        f"injections: {sum(1 for i in r['injections'] if i['kind'] != 'clear')} "
        f"(+ {sum(1 for i in r['injections'] if i['kind'] == 'clear')} clears, "
        f"{sum(1 for i in r['injections'] if i['exit'] != 0)} refused)",
        f"incidents: {r['incidents']['count']} "
        f"({', '.join(f'{k} {n}' for k, n in sorted(r['incidents']['by_kind'].items())) or 'none'})",
        f"leftovers: {r['leftovers']['count']}"
        + "".join(f"\n  {x}" for x in r["leftovers"]["namespace"] + r["leftovers"]["dead_runs"]
                  + r["leftovers"]["processes"]),
        f"octo run exit status {r['run_exit_code']}; crashed: {r['crashed']}; "
        f"{r['steps']} frames; deadline misses {r['deadline_misses']}",
        f"max deviation after take-off: {fmt(r['max_error_m'], '.4f')} m "
        f"(10 ms time series: {fmt(r['timeseries_max_error_m'], '.4f')} m; limit {DEVIATION_LIMIT_M} m)",
        "",
    ]
    if r["failed"]:
        lines.append("SOAK FAILED:")
        lines += [f"  {x}" for x in r["failed"]]
    else:
        lines.append("soak passed: every criterion held")
    lines.append(f"report: {out}/soak.json, samples: {out}/samples.csv")
    return "\n".join(lines) + "\n"


def main():
    a = parse_args(sys.argv[1:])
    try:
        return soak(a)
    except SoakError as e:
        print(f"launch/soak.sh: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
