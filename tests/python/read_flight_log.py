#!/usr/bin/env python3
"""An independent reader of an octoftc flight log.

    read_flight_log.py RUN_DIR [--scenario FILE]

Reads RUN_DIR/flight.mcap with the Python `mcap` package and its protobuf decoder
(`mcap_protobuf.decoder.DecoderFactory`: the schemas the log carries, nothing of octoftc's),
prints its channels (topic, schema name, message count) and checks the log against the run's
own other outputs, RUN_DIR/summary.json and RUN_DIR/timeseries.csv (and the scenario file, when
given):

- every per-frame channel holds exactly one message per frame (frames = the summary's `steps`),
  in frame order; /timing too in multi-process runs, none in-process; /tf one every 10 frames;
- /telemetry, in multi-process runs, holds reports of each of the four stages' processes (the
  summary's pids, never more frames than the summary counts), none in-process;
- the `octoftc` metadata record names the summary's digest, method, scenario, seed and frames;
- the true state on /plant/truth (and the rotors, the reference, the FDD's failed motors) equals
  timeseries.csv's row of the same frame, to the CSV's printed precision;
- the events on /faults are the scenario's planned faults (frame, motor, loss or noise), each
  also on /events;
- the FDD's failed_mask at the end includes every motor the summary reports isolated, first set
  at the summary's isolation time (and is empty when the summary isolates none and has no false
  alarm).

Meant for in-process and lockstep logs (every frame holds every stage's output). It keeps every
decoded message in memory (a 400 s flight: about 75 s and 4.5 GB). Exit 0 when
every check passes, 1 on any mismatch (each printed on stderr as `MISMATCH: ...`), 2 when the
run folder cannot be read.
"""

from __future__ import annotations

import argparse
import csv
import decimal
import json
import math
import sys
import tomllib
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

FRAME_PERIOD_S = 0.001
FRAME_NS = 1_000_000
TF_EVERY_FRAMES = 10
ROTORS = 8

# One message each frame, in every run.
PER_FRAME = [
    "/plant/truth",
    "/measurement",
    "/reference",
    "/controller/virtual_input",
    "/fdd/fault_estimate",
    "/allocator/motor_command",
    "/plant/rotors",
]
# One message each frame in multi-process runs, none in-process.
TIMING = "/timing"
# Multi-process runs: each stage's own reports (every 100 ms of wall clock, so no fixed count).
TELEMETRY = "/telemetry"
STAGES = ["plant", "controller", "fdd", "allocator"]
TF = "/tf"
FAULTS = "/faults"
EVENTS = "/events"


class Report:
    """Collects the checks' outcomes."""

    def __init__(self) -> None:
        self.passed = 0
        self.failures: list[str] = []

    def check(self, ok: bool, what: str) -> bool:
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
        return ok


def bad_input(message: str) -> "NoReturn":  # noqa: F821
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def frame_at_or_after(t_s: float) -> int:
    """The first frame at or after t_s (as octo_model::frame_at_or_after)."""
    x = t_s / FRAME_PERIOD_S
    nearest = round(x)
    return int(nearest) if abs(x - nearest) < 1e-6 else math.ceil(x)


def same_as_printed(printed: str, value: float) -> bool:
    """Whether `value` prints as `printed`: equal, or within half a unit of its last digit."""
    p = float(printed)
    if p == value or (math.isnan(p) and math.isnan(value)):
        return True
    exponent = decimal.Decimal(printed).as_tuple().exponent
    if not isinstance(exponent, int):
        return False
    return abs(p - value) <= 0.5 * 10.0**exponent * (1 + 1e-9)


def read_log(path: Path):
    """Every message of the log, decoded, grouped by topic; the channels; the metadata."""
    by_topic: dict[str, list] = {}
    log_times: dict[str, list[int]] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            bad_input(f"{path} has no summary section")
        channels = []
        for cid in sorted(summary.channels):
            ch = summary.channels[cid]
            schema = summary.schemas.get(ch.schema_id)
            channels.append((cid, ch.topic, schema.name if schema else "", ch.message_encoding))
        stats = {}
        if summary.statistics is not None:
            stats = {
                summary.channels[cid].topic: n
                for cid, n in summary.statistics.channel_message_counts.items()
            }
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(decoded)
            log_times.setdefault(channel.topic, []).append(message.log_time)
    return channels, stats, metadata, by_topic, log_times


def expected_faults(scenario: dict, frames: int) -> list[tuple[int, int, str, float]]:
    """The fault events the scenario's faults begin with, within the run's frames."""
    out = []
    for f in scenario.get("faults", []):
        frame = frame_at_or_after(float(f["t_s"]))
        if frame >= frames:
            continue
        if f.get("loss") is not None:
            out.append((frame, int(f["motor"]), "loss", float(f["loss"])))
        if f.get("noise_sigma_rad_s") is not None:
            out.append((frame, int(f["motor"]), "noise", float(f["noise_sigma_rad_s"])))
    return sorted(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path, help="the run folder (flight.mcap, summary.json, timeseries.csv)")
    ap.add_argument("--scenario", type=Path, help="the scenario file flown (TOML), to check the faults against")
    args = ap.parse_args()

    log_path = args.run_dir / "flight.mcap"
    for p in (log_path, args.run_dir / "summary.json", args.run_dir / "timeseries.csv"):
        if not p.is_file():
            bad_input(f"{p} does not exist")
    summary = json.loads((args.run_dir / "summary.json").read_text())
    with (args.run_dir / "timeseries.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    try:
        channels, stats, metadata, by_topic, log_times = read_log(log_path)
    except Exception as e:  # the mcap package's errors: not a readable MCAP file
        bad_input(f"{log_path} does not read: {type(e).__name__}: {e}")

    r = Report()
    frames = int(summary["steps"])
    meta = metadata.get("octoftc", {})
    mode = meta.get("mode", "")
    count = {topic: len(msgs) for topic, msgs in by_topic.items()}

    # The channel list.
    total = sum(count.values())
    print(f"{log_path}: {len(channels)} channels, {total} messages; mode {mode}, method "
          f"{meta.get('method', '?')}, {frames} frames")
    width = max(len(t) for _, t, _, _ in channels)
    swidth = max(len(s) for _, _, s, _ in channels)
    print(f"  {'topic':<{width}}  {'schema':<{swidth}}  messages")
    for _cid, topic, schema, _enc in channels:
        print(f"  {topic:<{width}}  {schema:<{swidth}}  {count.get(topic, 0)}")

    # Channels and counts.
    topics = {t for _, t, _, _ in channels}
    for _cid, topic, schema, enc in channels:
        r.check(enc == "protobuf" and schema != "", f"{topic}: encoding {enc!r}, schema {schema!r}")
    for topic in PER_FRAME:
        if r.check(topic in topics, f"{topic}: no such channel"):
            r.check(count.get(topic, 0) == frames,
                    f"{topic}: {count.get(topic, 0)} messages, the run has {frames} frames")
    multi_process = mode in ("lockstep", "realtime")
    want_timing = frames if multi_process else 0
    r.check(count.get(TIMING, 0) == want_timing,
            f"{TIMING}: {count.get(TIMING, 0)} messages, expected {want_timing} ({mode} run)")
    want_tf = math.ceil(frames / TF_EVERY_FRAMES)
    r.check(count.get(TF, 0) == want_tf, f"{TF}: {count.get(TF, 0)} messages, expected {want_tf}")
    telemetry = by_topic.get(TELEMETRY, [])
    if multi_process:
        stages = (summary.get("timing") or {}).get("stages", {})
        for i, name in enumerate(STAGES):
            reports = [t for t in telemetry if t.stage == i]
            if not r.check(bool(reports), f"{TELEMETRY}: no report of the {name}"):
                continue
            want = stages.get(name, {})
            r.check(all(t.pid == want.get("pid") for t in reports),
                    f"{TELEMETRY}: the {name}'s reports name pids {sorted({t.pid for t in reports})}, "
                    f"the summary {want.get('pid')}")
            most = max(t.frames for t in reports)
            r.check(most <= want.get("frames", -1),
                    f"{TELEMETRY}: the {name} reported {most} frames, the summary counts {want.get('frames')}")
        r.check(all(t.stage < len(STAGES) for t in telemetry), f"{TELEMETRY}: a report of no stage")
    else:
        r.check(not telemetry, f"{TELEMETRY}: {len(telemetry)} reports in a {mode} run")
    for topic, n in stats.items():
        r.check(n == count.get(topic, 0),
                f"{topic}: the summary's statistics say {n} messages, the file holds {count.get(topic, 0)}")

    # Frame order (and, in simulated time, the log time of each frame).
    for topic in PER_FRAME + ([TIMING] if multi_process else []):
        got = [m.header.frame for m in by_topic.get(topic, [])]
        if got != list(range(len(got))):
            bad = next(i for i, k in enumerate(got) if k != i)
            r.check(False, f"{topic}: message {bad} is of frame {got[bad]}")
        else:
            r.passed += 1
    if meta.get("clock") == "sim":
        times = log_times.get("/plant/truth", [])
        r.check(times == [k * FRAME_NS for k in range(len(times))],
                "/plant/truth: log times are not the frames' simulated times")

    # Metadata against the summary.
    r.check(bool(meta), "no `octoftc` metadata record")
    for key, want in [
        ("digest", summary["trajectory_digest"]),
        ("method", summary["method"]),
        ("scenario", summary["scenario"]),
        ("seed", str(summary["seed"])),
        ("frames", str(frames)),
    ]:
        r.check(meta.get(key) == want, f"metadata {key} = {meta.get(key)!r}, the summary says {want!r}")
    want_mode = (summary.get("timing") or {}).get("mode", "in-process")
    r.check(mode == want_mode, f"metadata mode = {mode!r}, the summary says {want_mode!r}")

    # Values against timeseries.csv, row by row.
    truth = by_topic.get("/plant/truth", [])
    rotors = by_topic.get("/plant/rotors", [])
    reference = by_topic.get("/reference", [])
    estimates = by_topic.get("/fdd/fault_estimate", [])
    columns = {
        "t_s": lambda k: truth[k].header.sim_time_s,
        **{f"{a}_m": (lambda i: lambda k: truth[k].position_m[i])(i) for i, a in enumerate("xyz")},
        **{f"v{a}_m_s": (lambda i: lambda k: truth[k].velocity_m_s[i])(i) for i, a in enumerate("xyz")},
        **{f"{a}_rad": (lambda i: lambda k: truth[k].attitude_rad[i])(i)
           for i, a in enumerate(["roll", "pitch", "yaw"])},
        **{f"{a}_rad_s": (lambda i: lambda k: truth[k].body_rate_rad_s[i])(i) for i, a in enumerate("pqr")},
        **{f"{a}_ref_m": (lambda i: lambda k: reference[k].position_ref_m[i])(i) for i, a in enumerate("xyz")},
        **{f"{a}_ref_rad": (lambda i: lambda k: reference[k].attitude_ref_rad[i])(i)
           for i, a in enumerate(["roll", "pitch", "yaw"])},
        **{f"w{i + 1}_rad_s": (lambda i: lambda k: max(rotors[k].speed_rad_s[i] + rotors[k].speed_noise_rad_s[i], 0.0))(i)
           for i in range(ROTORS)},
        **{f"eta{i + 1}": (lambda i: lambda k: rotors[k].effectiveness[i])(i) for i in range(ROTORS)},
        "failed_mask": lambda k: float(estimates[k].failed_mask),
    }
    compared = 0
    mismatches = []
    if r.check(bool(rows) and "frame" in rows[0], "timeseries.csv has no rows or no frame column"):
        for row in rows:
            k = int(float(row["frame"]))
            if k >= min(len(truth), len(rotors), len(reference), len(estimates)):
                mismatches.append(f"timeseries.csv row of frame {k}: the log has no such frame")
                continue
            for col, value in columns.items():
                if col not in row:
                    mismatches.append(f"timeseries.csv has no column {col}")
                    continue
                compared += 1
                if not same_as_printed(row[col], value(k)):
                    mismatches.append(f"frame {k} {col}: timeseries.csv {row[col]}, the log {value(k)!r}")
        for m in mismatches[:10]:
            r.check(False, m)
        if len(mismatches) > 10:
            r.check(False, f"... and {len(mismatches) - 10} more differences with timeseries.csv")
        if not mismatches:
            r.passed += 1
    print(f"timeseries.csv: {len(rows)} rows, {compared} values compared with the log")

    # The planned faults.
    if args.scenario is not None:
        scenario = tomllib.loads(args.scenario.read_text())
        r.check(scenario.get("name") == meta.get("scenario"),
                f"scenario file names {scenario.get('name')!r}, the log {meta.get('scenario')!r}")
    else:
        scenario = json.loads(meta.get("flight", "{}")).get("scenario", {})
    want = expected_faults(scenario, frames)
    got = sorted((int(e.frame), int(e.motor), e.what, float(e.value)) for e in by_topic.get(FAULTS, []))
    r.check(got == want, f"{FAULTS}: {got}, the scenario's faults give {want}")
    r.check(all(e.kind == "fault" for e in by_topic.get(FAULTS, [])), f"{FAULTS}: an event not of kind fault")
    on_events = sorted((int(e.frame), int(e.motor), e.what, float(e.value))
                       for e in by_topic.get(EVENTS, []) if e.kind == "fault")
    r.check(on_events == got, f"{EVENTS}: its faults {on_events} differ from {FAULTS}'s {got}")
    print(f"{FAULTS}: {len(got)} faults: " + ", ".join(f"frame {f} motor {m} {w} {v}" for f, m, w, v in got))

    # The FDD's failed motors against the summary's isolations.
    if r.check(bool(estimates), "/fdd/fault_estimate is empty"):
        final_mask = estimates[-1].failed_mask
        failed = [i + 1 for i in range(ROTORS) if final_mask & (1 << i)]
        print(f"/fdd/fault_estimate: failed motors at the end {failed}")
        isolated = [f for f in summary.get("faults", []) if f.get("isolated_motor") is not None]
        if not isolated and summary.get("false_alarms", 0) == 0:
            r.check(final_mask == 0,
                    f"the summary isolates no motor and has no false alarm, the last failed_mask is {final_mask:#04x}")
        for f in isolated:
            m = int(f["isolated_motor"])
            r.check(bool(final_mask & (1 << (m - 1))),
                    f"the summary says motor {m} was isolated, the last failed_mask {final_mask:#04x} lacks it")
            start = frame_at_or_after(float(f["t_s"]))
            first = next((k for k in range(start, len(estimates))
                          if estimates[k].failed_mask & (1 << (m - 1))), None)
            want_frame = frame_at_or_after(float(f["isolated_s"]))
            r.check(first == want_frame,
                    f"motor {m}: in failed_mask from frame {first} after the fault at {f['t_s']} s, "
                    f"the summary says isolated at {f['isolated_s']} s (frame {want_frame})")

    for f in r.failures:
        print(f"MISMATCH: {f}", file=sys.stderr)
    print(f"checks: {r.passed} passed, {len(r.failures)} failed")
    return 1 if r.failures else 0


if __name__ == "__main__":
    sys.exit(main())
