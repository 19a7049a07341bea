//! End-to-end tests of the flight log: `flight.mcap` written by `octo sim` and
//! `octo run`, re-simulated stage by stage by `octo replay` (bit for bit, with other
//! parameters, and refusing bad input), read by an independent Python reader, and served live
//! by `octo monitor --foxglove` to a Python Foxglove WebSocket client.
//!
//! The flight: 8 s of the helix in the realistic world (sensor noise, wind, a dispersed
//! vehicle), `hybrid` (it has an FDD), motor 3 lost entirely at 3 s and motor 6 half at 5.5 s.
//! Only behaviour is asserted (exit codes, counts, fields, messages), never wall time.

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use octo_tests::{bin, octo, one_run_at_a_time, scratch, wait_until_started, workspace_root};

/// The scenario every logged flight here flies.
const SCENARIO: &str = r#"name = "log-test"
duration_s = 8.0
method = "hybrid"
seed = 3

[trajectory]
kind = "helix"

[[faults]]
t_s = 3.0
motor = 3
loss = 1.0

[[faults]]
t_s = 5.5
motor = 6
loss = 0.5

[world]
profile = "realistic"
"#;

/// Frames of the flight (8 s at 1 kHz).
const FRAMES: u64 = 8000;

const STAGES: [&str; 4] = ["controller", "fdd", "allocator", "plant"];

/// FDD thresholds well above the calibrated ones (services/fdd/calibration.toml: roll/pitch
/// 1.52e-2 rad, speed 8.5 rad/s), about doubled: the airframe's and the speed tracking's.
const DOUBLED_THRESHOLDS: &str = "threshold_rad = [0.0288074126716851, 0.0288074126716851, 0.0063933004238229586]\nspeed_threshold_rad_s = 17.0\n";

/// The two logged runs of [`SCENARIO`], flown once per test process.
struct Runs {
    scenario: PathBuf,
    in_process: PathBuf,
    lockstep: PathBuf,
    in_process_summary: serde_json::Value,
    lockstep_summary: serde_json::Value,
}

fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let dir = scratch("flightlog-runs");
        let scenario = dir.join("log-test.toml");
        std::fs::write(&scenario, SCENARIO).unwrap();
        let s = scenario.to_str().unwrap();
        let in_process = dir.join("in-process");
        let lockstep = dir.join("lockstep");
        let in_process_summary = json_of(&octo(&[
            "sim",
            "-s",
            s,
            "--json",
            "--log",
            "full",
            "--out",
            in_process.to_str().unwrap(),
        ]));
        let lockstep_summary = {
            let _serial = one_run_at_a_time();
            json_of(&octo(&[
                "run",
                "-s",
                s,
                "--mode",
                "lockstep",
                "--json",
                "--log",
                "full",
                "--out",
                lockstep.to_str().unwrap(),
            ]))
        };
        Runs {
            scenario,
            in_process,
            lockstep,
            in_process_summary,
            lockstep_summary,
        }
    })
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// `octo replay LOG --stage STAGE EXTRA…`.
fn replay(log: &Path, stage: &str, extra: &[&str]) -> Output {
    let mut args = vec!["replay", log.to_str().unwrap(), "--stage", stage];
    args.extend_from_slice(extra);
    octo(&args)
}

/// `octo replay … --json` that exits 0, its report.
fn replay_json(log: &Path, stage: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = extra.to_vec();
    args.push("--json");
    let out = replay(log, stage, &args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("the report is JSON")
}

/// Asserts `out` exited 2 (bad input) with `needle` in its error.
fn assert_bad_input(out: &Output, needle: &str) {
    assert_eq!(
        out.status.code(),
        Some(2),
        "expected exit 2; stdout {} stderr {}",
        stdout(out),
        stderr(out)
    );
    assert!(
        stderr(out).contains(needle),
        "the error does not say `{needle}`: {}",
        stderr(out)
    );
}

// ---------------------------------------------------------------------------------------------
// Replay bit for bit.

fn assert_every_stage_replays_exactly(run_dir: &Path, summary: &serde_json::Value) {
    assert_eq!(summary["steps"], FRAMES);
    assert_eq!(summary["crashed"], false, "{summary}");
    let log = run_dir.join("flight.mcap");
    for stage in STAGES {
        let out = replay(&log, stage, &[]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{stage}: {}{}",
            stdout(&out),
            stderr(&out)
        );
        assert_eq!(
            stdout(&out).trim(),
            format!("{stage}: {FRAMES} frames, 0 differences"),
            "{stage}"
        );
    }
}

/// Proves `octo replay` re-simulates each of the four stages from an in-process log of a
/// noisy flight with a total and a partial loss and reproduces every logged output bit for
/// bit: exit 0 and "8000 frames, 0 differences" — every frame of the run compared.
#[test]
fn every_stage_of_an_in_process_log_replays_with_no_difference() {
    let r = runs();
    assert_every_stage_replays_exactly(&r.in_process, &r.in_process_summary);
}

/// Proves the same on a lockstep multi-process log of the same flight (what each stage
/// received through shared memory, recorded by the plant process), which flew the same
/// trajectory as the in-process run.
#[test]
fn every_stage_of_a_lockstep_log_replays_with_no_difference() {
    let r = runs();
    assert_eq!(
        r.lockstep_summary["trajectory_digest"], r.in_process_summary["trajectory_digest"],
        "lockstep and in-process flew the same flight"
    );
    assert_every_stage_replays_exactly(&r.lockstep, &r.lockstep_summary);
}

/// Proves what replay says of a real-time log (the first 4 s of the flight, normal
/// scheduling): the plant is exact (report `exact: true`, no difference, exit 0); the
/// allocator, the controller and the FDD report `exact: false`, exit 0 whatever they found (a
/// note on stderr when they differ), and with `--strict` exit 1 exactly when they differ.
#[test]
fn a_real_time_log_says_which_stages_replay_exactly() {
    let dir = scratch("flightlog-realtime");
    let run_dir = dir.join("rt");
    let r = runs();
    let summary = {
        let _serial = one_run_at_a_time();
        json_of(&octo(&[
            "run",
            "-s",
            r.scenario.to_str().unwrap(),
            "--mode",
            "realtime",
            "--sched-other",
            "--duration-s",
            "4",
            "--log",
            "full",
            "--json",
            "--out",
            run_dir.to_str().unwrap(),
        ]))
    };
    assert_eq!(summary["steps"], 4000);
    let log = run_dir.join("flight.mcap");
    let report = replay_json(&log, "plant", &[]);
    assert_eq!(report["exact"], true, "{report}");
    assert_eq!(report["differing_frames"], 0, "{report}");
    for stage in ["allocator", "controller", "fdd"] {
        let report = replay_json(&log, stage, &[]);
        assert_eq!(report["exact"], false, "{stage}: {report}");
        let differs = report["differing_frames"].as_u64().unwrap() > 0;
        let plain = replay(&log, stage, &[]);
        assert_eq!(plain.status.code(), Some(0), "{stage}: {}", stderr(&plain));
        assert_eq!(
            stderr(&plain).contains("note:") && stderr(&plain).contains("--strict"),
            differs,
            "{stage}: {}",
            stderr(&plain)
        );
        let strict = replay(&log, stage, &["--strict"]);
        assert_eq!(
            strict.status.code(),
            Some(if differs { 1 } else { 0 }),
            "{stage}: {}",
            stderr(&strict)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Replay with other parameters.

/// Proves `--stage fdd --with-params` with the thresholds doubled reports what changes: every
/// frame differs (first at frame 0, in `threshold_rad`), the logged decisions are the run's
/// (detection and isolation times of the summary) and the replayed ones differ, the first
/// detection coming later. A parameter file that repeats the run's own setting changes
/// nothing (0 differences): the differences come from the new thresholds.
#[test]
fn fdd_replay_with_doubled_thresholds_reports_the_changed_decisions() {
    let r = runs();
    let dir = scratch("flightlog-fdd-params");
    let log = r.in_process.join("flight.mcap");
    let doubled = dir.join("doubled.toml");
    std::fs::write(&doubled, DOUBLED_THRESHOLDS).unwrap();
    let report = replay_json(&log, "fdd", &["--with-params", doubled.to_str().unwrap()]);
    assert_eq!(report["frames"], FRAMES);
    assert!(report["differing_frames"].as_u64().unwrap() > 0, "{report}");
    assert_eq!(report["first_difference"]["field"], "threshold_rad[0]");
    let decisions = report["decisions"].as_array().unwrap();
    let (logged, replayed) = (
        decisions[0].as_array().unwrap(),
        decisions[1].as_array().unwrap(),
    );
    assert_ne!(logged, replayed, "the decisions changed");
    // The logged decisions are the run's: the first at the detection, motor 3 at the isolation.
    let fault = &r.in_process_summary["faults"][0];
    assert_eq!(logged[0]["t_s"], fault["detected_s"], "{logged:?}");
    let first_failed = logged
        .iter()
        .find(|d| !d["failed"].as_array().unwrap().is_empty())
        .unwrap();
    assert_eq!(first_failed["t_s"], fault["isolated_s"]);
    assert_eq!(first_failed["failed"], serde_json::json!([3]));
    assert!(
        replayed[0]["frame"].as_u64().unwrap() > logged[0]["frame"].as_u64().unwrap(),
        "higher thresholds detect later: {replayed:?} against {logged:?}"
    );
    // The readable report lists both.
    let text = replay(&log, "fdd", &["--with-params", doubled.to_str().unwrap()]);
    assert_eq!(text.status.code(), Some(0), "{}", stderr(&text));
    for needle in [
        "fdd: 8000 frames, 8000 differences",
        "first difference: frame 0 field threshold_rad[0]",
        "decisions in the log:",
        "decisions replayed:",
    ] {
        assert!(stdout(&text).contains(needle), "{}", stdout(&text));
    }
    // The run's own persistence: nothing changes.
    let same = dir.join("same.toml");
    std::fs::write(&same, "persistence_frames = 10\n").unwrap();
    let report = replay_json(&log, "fdd", &["--with-params", same.to_str().unwrap()]);
    assert_eq!(report["differing_frames"], 0, "{report}");
    assert_eq!(report["decisions"][0], report["decisions"][1]);
}

/// Proves a change of the controller's gains (the position loop's kp) is found as a
/// difference: the replayed virtual inputs differ from the logged ones, first when the
/// position terms come in after lift-off (the helix starts on its gear, where the take-off
/// phase holds the horizontal loop off: frame 295 in this flight), not before.
#[test]
fn controller_replay_with_other_gains_finds_the_difference() {
    let r = runs();
    let dir = scratch("flightlog-gains");
    let gains = dir.join("gains.toml");
    std::fs::write(&gains, "[position]\nkp = 9.0\n").unwrap();
    let report = replay_json(
        &r.lockstep.join("flight.mcap"),
        "controller",
        &["--with-params", gains.to_str().unwrap()],
    );
    assert_eq!(report["frames"], FRAMES);
    assert!(report["differing_frames"].as_u64().unwrap() > 0, "{report}");
    let d = &report["first_difference"];
    let first = d["frame"].as_u64().unwrap();
    assert!(
        first > 0 && first < 1000,
        "within the first second, after lift-off: {report}"
    );
    assert_ne!(d["logged"], d["replayed"]);
}

/// Proves a parameters file with a key the stage does not have is bad input (exit 2) whose
/// error names the key, for the FDD and the controller, and that parameters for a stage
/// without any (the allocator) are refused too.
#[test]
fn an_unknown_parameter_is_refused_naming_it() {
    let r = runs();
    let dir = scratch("flightlog-bad-params");
    let log = r.in_process.join("flight.mcap");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "threshold_rads = [0.1, 0.1, 0.1]\n").unwrap();
    for stage in ["fdd", "controller"] {
        let out = replay(&log, stage, &["--with-params", bad.to_str().unwrap()]);
        assert_bad_input(&out, "threshold_rads");
    }
    let ok = dir.join("ok.toml");
    std::fs::write(&ok, "persistence_frames = 10\n").unwrap();
    let out = replay(&log, "allocator", &["--with-params", ok.to_str().unwrap()]);
    assert_bad_input(&out, "--with-params");
}

// ---------------------------------------------------------------------------------------------
// Bad input.

/// What [`rewrite`] changes.
#[derive(Default)]
struct Changes<'a> {
    /// Metadata keys of the `octoftc` record set to new values.
    metadata: &'a [(&'a str, &'a str)],
    /// A topic whose schema is replaced by this one (data).
    schema: Option<(&'a str, Vec<u8>)>,
}

/// Rewrites the MCAP file `src` into `dst` with the `mcap` crate: every schema, channel (ids
/// kept), message and metadata record read back and written again, with `changes` applied.
fn rewrite(src: &Path, dst: &Path, changes: &Changes) {
    let data = std::fs::read(src).unwrap();
    let summary = mcap::Summary::read(&data).unwrap().expect("a summary");
    let file = std::io::BufWriter::new(std::fs::File::create(dst).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .create(file)
        .unwrap();
    let mut schema_ids: Vec<u16> = summary.schemas.keys().copied().collect();
    schema_ids.sort_unstable();
    for id in &schema_ids {
        let s = &summary.schemas[id];
        w.add_schema_with_id(*id, &s.name, &s.encoding, &s.data)
            .unwrap();
    }
    let mut channel_ids: Vec<u16> = summary.channels.keys().copied().collect();
    channel_ids.sort_unstable();
    for id in channel_ids {
        let c = &summary.channels[&id];
        let mut schema_id = c.schema.as_ref().map_or(0, |s| s.id);
        if let Some((topic, new)) = &changes.schema
            && c.topic == *topic
        {
            let s = c.schema.as_ref().unwrap();
            schema_id = 1000;
            w.add_schema_with_id(schema_id, &s.name, &s.encoding, new)
                .unwrap();
        }
        w.add_channel_with_id(id, schema_id, &c.topic, &c.message_encoding, &c.metadata)
            .unwrap();
    }
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: m.channel.id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &m.data,
        )
        .unwrap();
    }
    for index in &summary.metadata_indexes {
        let mut record = mcap::read::metadata(&data, index).unwrap();
        if record.name == "octoftc" {
            for (k, v) in changes.metadata {
                assert!(record.metadata.contains_key(*k), "no metadata key {k}");
                record.metadata.insert(k.to_string(), v.to_string());
            }
        }
        w.write_metadata(&record).unwrap();
    }
    w.finish().unwrap();
}

/// The schema `data` (a protobuf FileDescriptorSet) with a field `extra` (a double, number 99)
/// added to the message `message`: the next version of that message.
fn with_extra_field(data: &[u8], message: &str) -> Vec<u8> {
    use prost_reflect::prost::Message as _;
    use prost_reflect::prost_types::{
        FieldDescriptorProto, FileDescriptorSet, field_descriptor_proto,
    };
    let pool = prost_reflect::DescriptorPool::decode(data).unwrap();
    let mut set = FileDescriptorSet {
        file: pool.file_descriptor_protos().cloned().collect(),
    };
    let m = set
        .file
        .iter_mut()
        .flat_map(|f| f.message_type.iter_mut())
        .find(|m| m.name() == message)
        .unwrap_or_else(|| panic!("no message {message} in the schema"));
    m.field.push(FieldDescriptorProto {
        name: Some("extra".to_string()),
        number: Some(99),
        label: Some(field_descriptor_proto::Label::Optional as i32),
        r#type: Some(field_descriptor_proto::Type::Double as i32),
        json_name: Some("extra".to_string()),
        ..FieldDescriptorProto::default()
    });
    set.encode_to_vec()
}

/// Proves a log rewritten by the `mcap` crate with nothing changed still replays with no
/// difference: what the following tests change is what makes their logs refused, not the
/// rewriting.
#[test]
fn a_log_rewritten_unchanged_still_replays() {
    let r = runs();
    let dir = scratch("flightlog-rewrite");
    let copy = dir.join("flight.mcap");
    rewrite(
        &r.in_process.join("flight.mcap"),
        &copy,
        &Changes::default(),
    );
    let out = replay(&copy, "fdd", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(
        stdout(&out).trim(),
        format!("fdd: {FRAMES} frames, 0 differences")
    );
}

/// Proves a log cut short (the run killed while writing it: half the file, no closing magic)
/// is refused as bad input (exit 2) saying it is truncated; and so is a missing file.
#[test]
fn a_truncated_log_is_refused() {
    let r = runs();
    let dir = scratch("flightlog-truncated");
    let data = std::fs::read(r.in_process.join("flight.mcap")).unwrap();
    let cut = dir.join("flight.mcap");
    std::fs::write(&cut, &data[..data.len() / 2]).unwrap();
    assert_bad_input(&replay(&cut, "fdd", &[]), "truncated");
    // The file without its last byte.
    std::fs::write(&cut, &data[..data.len() - 1]).unwrap();
    assert_bad_input(&replay(&cut, "plant", &[]), "truncated");
    assert_bad_input(
        &replay(&dir.join("no-such.mcap"), "fdd", &[]),
        "cannot read",
    );
}

/// Proves a file that is not MCAP at all (the run's summary.json renamed) is refused as bad
/// input (exit 2) saying so.
#[test]
fn a_file_that_is_not_mcap_is_refused() {
    let r = runs();
    let dir = scratch("flightlog-not-mcap");
    let fake = dir.join("flight.mcap");
    std::fs::copy(r.in_process.join("summary.json"), &fake).unwrap();
    assert_bad_input(&replay(&fake, "controller", &[]), "not an MCAP file");
}

/// Proves a valid MCAP file that is not an octoftc flight log (written here with the `mcap`
/// crate: a JSON channel and a metadata record of its own) is refused as bad input (exit 2),
/// "not an octoftc flight log".
#[test]
fn a_foreign_mcap_file_is_refused() {
    let dir = scratch("flightlog-foreign");
    let path = dir.join("foreign.mcap");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new().create(file).unwrap();
        let schema = w
            .add_schema("Chatter", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let channel = w
            .add_channel(schema, "/chatter", "json", &BTreeMap::new())
            .unwrap();
        for i in 0..10u32 {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i,
                    log_time: u64::from(i) * 1_000_000,
                    publish_time: u64::from(i) * 1_000_000,
                },
                format!(r#"{{"n":{i}}}"#).as_bytes(),
            )
            .unwrap();
        }
        w.write_metadata(&mcap::records::Metadata {
            name: "robot".to_string(),
            metadata: BTreeMap::from([("name".to_string(), "not an octorotor".to_string())]),
        })
        .unwrap();
        w.finish().unwrap();
    }
    assert!(mcap::Summary::read(&std::fs::read(&path).unwrap()).is_ok());
    assert_bad_input(&replay(&path, "fdd", &[]), "not an octoftc flight log");
}

/// Proves a log whose metadata names another build is refused as bad input (exit 2) saying
/// which build wrote it, and that `--any-build` replays it anyway (here with no difference:
/// only the label changed); and that a log of another log format version is refused too.
#[test]
fn a_log_of_another_build_or_format_is_refused() {
    let r = runs();
    let dir = scratch("flightlog-build");
    let src = r.lockstep.join("flight.mcap");
    let other = dir.join("other-build.mcap");
    rewrite(
        &src,
        &other,
        &Changes {
            metadata: &[("build", "0.0.1+0123456789ab")],
            ..Changes::default()
        },
    );
    let out = replay(&other, "allocator", &[]);
    assert_bad_input(&out, "written by build 0.0.1+0123456789ab");
    assert!(stderr(&out).contains("--any-build"), "{}", stderr(&out));
    let out = replay(&other, "allocator", &["--any-build"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(
        stdout(&out).trim(),
        format!("allocator: {FRAMES} frames, 0 differences")
    );
    let format = dir.join("other-format.mcap");
    rewrite(
        &src,
        &format,
        &Changes {
            metadata: &[("format_version", "2")],
            ..Changes::default()
        },
    );
    assert_bad_input(&replay(&format, "fdd", &[]), "log format version `2`");
}

/// Proves a log whose /fdd/fault_estimate channel was recorded with another version of its
/// message (its schema with one more field) is refused as bad input (exit 2) naming the
/// channel — even with `--any-build` — while the same log with its original schema replays.
#[test]
fn a_log_with_another_message_version_is_refused_naming_the_channel() {
    let r = runs();
    let dir = scratch("flightlog-schema");
    let src = r.in_process.join("flight.mcap");
    let data = std::fs::read(&src).unwrap();
    let summary = mcap::Summary::read(&data).unwrap().unwrap();
    let schema = summary
        .channels
        .values()
        .find(|c| c.topic == "/fdd/fault_estimate")
        .and_then(|c| c.schema.clone())
        .expect("the estimate channel has a schema");
    assert_eq!(schema.name, "faultestimate.FaultEstimate");
    let changed = with_extra_field(&schema.data, "FaultEstimate");
    assert_ne!(changed, schema.data.as_ref());
    let path = dir.join("flight.mcap");
    rewrite(
        &src,
        &path,
        &Changes {
            schema: Some(("/fdd/fault_estimate", changed)),
            ..Changes::default()
        },
    );
    for extra in [&[][..], &["--any-build"][..]] {
        let out = replay(&path, "fdd", extra);
        assert_bad_input(&out, "channel /fdd/fault_estimate");
        assert!(
            stderr(&out).contains("another version of faultestimate.FaultEstimate"),
            "{}",
            stderr(&out)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// --log.

fn files_of(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    names
}

/// Proves `--log none` writes neither flight.mcap nor timeseries.csv (the summary only),
/// `--log summary` — the default — writes timeseries.csv but no flight.mcap, for `octo sim`
/// and `octo run`, while `--log full` (the fixture's runs) writes both.
#[test]
fn log_levels_choose_the_files_written() {
    let r = runs();
    for d in [&r.in_process, &r.lockstep] {
        let files = files_of(d);
        assert!(
            files.contains(&"flight.mcap".to_string())
                && files.contains(&"timeseries.csv".to_string()),
            "--log full: {files:?}"
        );
    }
    let dir = scratch("flightlog-levels");
    let s = r.scenario.to_str().unwrap();
    // "default": no --log (the default is `summary`).
    for (level, csv) in [("none", false), ("summary", true), ("default", true)] {
        let log_args: &[&str] = if level == "default" {
            &[]
        } else {
            &["--log", level]
        };
        let sim = dir.join(format!("sim-{level}"));
        let out = octo(&[&["sim", "-s", s, "--out", sim.to_str().unwrap()], log_args].concat());
        assert!(out.status.success(), "{}", stderr(&out));
        let run = dir.join(format!("run-{level}"));
        let out = {
            let _serial = one_run_at_a_time();
            octo(
                &[
                    &[
                        "run",
                        "-s",
                        s,
                        "--mode",
                        "lockstep",
                        "--out",
                        run.to_str().unwrap(),
                    ],
                    log_args,
                ]
                .concat(),
            )
        };
        assert!(out.status.success(), "{}", stderr(&out));
        for d in [&sim, &run] {
            let files = files_of(d);
            assert!(files.contains(&"summary.json".to_string()), "{files:?}");
            assert!(
                !files.contains(&"flight.mcap".to_string()),
                "--log {level}: {files:?}"
            );
            assert_eq!(
                files.contains(&"timeseries.csv".to_string()),
                csv,
                "--log {level}: {files:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The Python side.

/// A Python interpreter with the packages of tests/python/requirements.txt: `OCTO_PYTHON`, else
/// the workspace's `target/pyenv` (made by launch/test.sh). Panics, telling how to install
/// them, when neither has them: the tests fail, they do not skip.
fn python() -> PathBuf {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let found = PYTHON.get_or_init(|| {
        let mut tried = Vec::new();
        let candidates = std::env::var_os("OCTO_PYTHON")
            .map(PathBuf::from)
            .into_iter()
            .chain([workspace_root().join("target/pyenv/bin/python")]);
        for p in candidates {
            let ok = Command::new(&p)
                .args([
                    "-c",
                    "import mcap.reader, mcap_protobuf.decoder, websockets, google.protobuf",
                ])
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return Ok(p);
            }
            tried.push(p.display().to_string());
        }
        Err(format!(
            "no Python with the flight-log test packages (tried {tried:?}: OCTO_PYTHON, then the \
             workspace's target/pyenv). \
             Run launch/test.sh (it makes target/pyenv), or: python3 -m venv target/pyenv && \
             target/pyenv/bin/pip install -r tests/python/requirements.txt (or point \
             OCTO_PYTHON at a Python that has them)"
        ))
    });
    match found {
        Ok(p) => p.clone(),
        Err(e) => panic!("{e}"),
    }
}

fn script(name: &str) -> PathBuf {
    workspace_root().join("tests").join("python").join(name)
}

/// Runs read_flight_log.py on `run_dir` with the scenario file.
fn read_flight_log(run_dir: &Path, scenario: &Path) -> Output {
    Command::new(python())
        .arg(script("read_flight_log.py"))
        .arg(run_dir)
        .arg("--scenario")
        .arg(scenario)
        .output()
        .expect("python can be started")
}

/// The channel lines of the reader's output: (topic, schema, messages).
fn channel_list(out: &str) -> BTreeMap<String, (String, u64)> {
    out.lines()
        .filter(|l| l.starts_with("  /"))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[0].to_string(), (f[1].to_string(), f[2].parse().unwrap()))
        })
        .collect()
}

fn assert_python_reader_agrees(run_dir: &Path, scenario: &Path, multi_process: bool) {
    let out = read_flight_log(run_dir, scenario);
    println!("{}", stdout(&out));
    assert!(
        out.status.success(),
        "read_flight_log.py: {}{}",
        stdout(&out),
        stderr(&out)
    );
    assert!(stdout(&out).contains(", 0 failed"), "{}", stdout(&out));
    // The channel list it printed, read back here: every channel of the log, with its count.
    let list = channel_list(&stdout(&out));
    for topic in [
        "/plant/truth",
        "/measurement",
        "/reference",
        "/controller/virtual_input",
        "/fdd/fault_estimate",
        "/allocator/motor_command",
        "/plant/rotors",
    ] {
        assert_eq!(list[topic].1, FRAMES, "{topic}");
    }
    assert_eq!(list["/timing"].1, if multi_process { FRAMES } else { 0 });
    assert_eq!(list["/telemetry"].1 > 0, multi_process, "{list:?}");
    assert_eq!(list["/tf"].1, FRAMES / 10);
    assert_eq!(list["/faults"].1, 2);
    assert_eq!(list["/fdd/fault_estimate"].0, "faultestimate.FaultEstimate");
    assert_eq!(list.len(), 15, "{list:?}");
    // Both shipped layouts read only channels the log holds.
    for layout in ["foxglove-layout.json", "foxglove-log-layout.json"] {
        let missing: Vec<String> = layout_topics(layout)
            .into_iter()
            .filter(|t| !list.contains_key(t))
            .collect();
        assert!(
            missing.is_empty(),
            "{layout} reads {missing:?}, not in the log"
        );
    }
}

/// The topics a shipped Foxglove layout (docs/LAYOUT) reads: its plots' message paths (the
/// part before the first `.`), its 3-D panel's topics and its raw-message panels' topic.
fn layout_topics(layout: &str) -> std::collections::BTreeSet<String> {
    let path = workspace_root().join("docs").join(layout);
    let text = std::fs::read_to_string(&path).unwrap();
    let l: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut topics = std::collections::BTreeSet::new();
    for (id, panel) in l["configById"].as_object().unwrap() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            topics.insert(value.split('.').next().unwrap().to_string());
        }
        if let Some(t) = panel["topics"].as_object() {
            topics.extend(t.keys().cloned());
        }
        if let Some(t) = panel["topicPath"].as_str() {
            topics.insert(t.to_string());
        }
        assert!(
            id.starts_with("3D!") || id.starts_with("Plot!") || id.starts_with("RawMessages!"),
            "{layout}: a panel {id} the test does not read"
        );
    }
    assert!(topics.len() >= 5, "{layout}: {topics:?}");
    topics
}

/// Proves the independent Python reader (the `mcap` package and its protobuf decoder, nothing
/// of octoftc's) reads the in-process log and finds it consistent with the run's summary,
/// time series and scenario: one message per frame on each per-frame channel, a transform
/// every 10 frames, the summary's digest/method/scenario in the metadata, the true state equal
/// to timeseries.csv's rows, the scenario's two faults on /faults, motors 3 and 6 failed at the
/// end as the summary isolated them.
#[test]
fn the_python_reader_checks_an_in_process_log() {
    let r = runs();
    assert_python_reader_agrees(&r.in_process, &r.scenario, false);
}

/// Proves the same for the lockstep log, whose /timing channel holds every frame too and
/// /telemetry reports of the four stages' processes (the summary's pids).
#[test]
fn the_python_reader_checks_a_lockstep_log() {
    let r = runs();
    assert_python_reader_agrees(&r.lockstep, &r.scenario, true);
}

/// Proves the Python reader can fail: on a copy of the in-process run folder whose summary
/// claims another digest and one frame more, and whose time series has one position changed
/// in its last printed digit, it exits 1 naming each mismatch.
#[test]
fn the_python_reader_reports_mismatches() {
    let r = runs();
    let dir = scratch("flightlog-python-mismatch");
    for f in ["flight.mcap", "summary.json", "timeseries.csv"] {
        std::fs::copy(r.in_process.join(f), dir.join(f)).unwrap();
    }
    let mut summary = r.in_process_summary.clone();
    summary["trajectory_digest"] = serde_json::json!("0123");
    summary["steps"] = serde_json::json!(FRAMES + 1);
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    // Row 300: frame 3000, the total loss. Its x_m with the last digit changed.
    let mut fields: Vec<String> = lines[301].split(',').map(str::to_string).collect();
    assert_eq!(fields[25], "3000.0", "the frame column");
    let x = &mut fields[1];
    let last = x.pop().unwrap();
    x.push(if last == '1' { '2' } else { '1' });
    lines[301] = fields.join(",");
    std::fs::write(dir.join("timeseries.csv"), lines.join("\n") + "\n").unwrap();

    let out = read_flight_log(&dir, &r.scenario);
    assert_eq!(out.status.code(), Some(1), "{}", stdout(&out));
    let err = stderr(&out);
    for needle in [
        "MISMATCH: /plant/truth: 8000 messages, the run has 8001 frames",
        "MISMATCH: metadata digest",
        "MISMATCH: frame 3000 x_m",
    ] {
        assert!(err.contains(needle), "no `{needle}` in {err}");
    }
}

// ---------------------------------------------------------------------------------------------
// The live view.

/// A free port on 127.0.0.1 (bound and released; the monitor binds it next).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// A real-time run of the scenario lasting 60 s (ended by the test with SIGINT), started:
/// the child, its run folder and its run id.
fn start_live_run(dir: &Path) -> (Child, PathBuf, String) {
    let scenario = dir.join("live.toml");
    std::fs::write(
        &scenario,
        SCENARIO.replace("duration_s = 8.0", "duration_s = 60.0"),
    )
    .unwrap();
    let out = dir.join("run");
    let child = Command::new(bin("octo"))
        .arg("run")
        .arg("-s")
        .arg(&scenario)
        .args(["--mode", "realtime", "--log", "full", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("octo run started");
    wait_until_started(&out, "octo-plant");
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    (child, out, id)
}

/// `octo monitor --foxglove --port PORT --run ID`, its stderr into `stderr_file`, and the
/// line it printed once listening (None when it exited first).
fn start_monitor(port: u16, id: &str, stderr_file: &Path) -> (Child, Option<String>) {
    let mut child = Command::new(bin("octo"))
        .args([
            "monitor",
            "--foxglove",
            "--port",
            &port.to_string(),
            "--run",
            id,
        ])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(stderr_file).unwrap())
        .spawn()
        .expect("octo monitor started");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(stdout).lines();
        let first = lines.next().and_then(Result::ok);
        let _ = tx.send(first);
        // Keep reading: nothing more is expected, and the pipe must not fill.
        for l in lines.map_while(Result::ok) {
            eprintln!("octo monitor printed more: {l}");
        }
    });
    // A bound on the wait (liveness, not timing): a monitor that never listens fails the test.
    let line = rx.recv_timeout(Duration::from_secs(60)).ok().flatten();
    (child, line)
}

/// Waits for `child` to exit, at most `secs` seconds (then kills it and panics).
fn wait_bounded(child: &mut Child, secs: u64, what: &str) -> ExitStatus {
    for _ in 0..secs * 50 {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    panic!("{what} did not exit within {secs} s");
}

/// Sends SIGINT to a process the test started.
fn interrupt(child: &Child) {
    octo_runtime::sys::send_signal(child.id(), libc::SIGINT).unwrap();
}

/// Ends a live run with SIGINT and waits for it (exit 130, interrupted, as asked).
fn end_live_run(mut run: Child) {
    interrupt(&run);
    let status = wait_bounded(&mut run, 60, "octo run");
    assert_eq!(status.code(), Some(130), "octo run interrupted: {status}");
}

/// Proves the live view end to end: `octo monitor --foxglove` attached to a flying real-time
/// run prints exactly `foxglove ws://127.0.0.1:PORT run ID`; the Python Foxglove client
/// (`websockets`, subprotocol foxglove.sdk.v1) receives serverInfo and the advertisements of
/// /measurement, /controller/virtual_input, /fdd/fault_estimate, /allocator/motor_command,
/// /tf and /scene, subscribes, receives message frames on each subscription, decodes them
/// with the advertised protobuf schemas and sees /measurement's frame increase; when the run
/// ends the monitor exits 0 on its own.
#[test]
fn the_live_view_serves_the_channels_to_a_foxglove_client() {
    let _serial = one_run_at_a_time();
    let python = python();
    let dir = scratch("flightlog-live");
    let (run, _out, id) = start_live_run(&dir);
    let port = free_port();
    let err = dir.join("monitor.stderr");
    let (mut monitor, line) = start_monitor(port, &id, &err);
    let Some(line) = line else {
        let _ = monitor.kill();
        end_live_run(run);
        panic!(
            "octo monitor --foxglove printed nothing: {}",
            std::fs::read_to_string(&err).unwrap_or_default()
        );
    };
    assert_eq!(line, format!("foxglove ws://127.0.0.1:{port} run {id}"));
    let client = Command::new(&python)
        .arg(script("live_view.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(["--messages", "20", "--timeout-s", "60"])
        .output()
        .expect("python can be started");
    println!("{}", stdout(&client));
    let still_flying = octo_supervisor::live_runs().iter().any(|r| r.run_id == id);
    end_live_run(run);
    let status = wait_bounded(&mut monitor, 60, "octo monitor --foxglove");
    assert!(
        client.status.success(),
        "live_view.py: {}{}",
        stdout(&client),
        stderr(&client)
    );
    assert!(
        still_flying,
        "the run was still flying when the client was done"
    );
    for needle in [" /scene ", " /tf ", "/measurement frames "] {
        assert!(stdout(&client).contains(needle), "{}", stdout(&client));
    }
    // The live layout reads only channels served live: the advertised ones, as listed by
    // the client (`  ID /topic schema`).
    let advertised: std::collections::BTreeSet<String> = stdout(&client)
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let id = f.next()?;
            let topic = f.next()?;
            (id.parse::<u64>().is_ok() && topic.starts_with('/')).then(|| topic.to_string())
        })
        .collect();
    let missing: Vec<String> = layout_topics("foxglove-layout.json")
        .into_iter()
        .filter(|t| !advertised.contains(t))
        .collect();
    assert!(
        missing.is_empty(),
        "the live layout reads {missing:?}, not served (served: {advertised:?})"
    );
    assert_eq!(
        status.code(),
        Some(0),
        "the monitor ends with the run: {}",
        std::fs::read_to_string(&err).unwrap_or_default()
    );
}

/// Proves a port in use is bad input: a second `octo monitor --foxglove` on the port the
/// first one serves exits 2 naming the port, and so does one on a port the test holds; the
/// first monitor, interrupted (SIGINT), exits 0 and leaves the run flying.
#[test]
fn a_port_in_use_is_refused() {
    let _serial = one_run_at_a_time();
    let dir = scratch("flightlog-port");
    let (run, _out, id) = start_live_run(&dir);
    let port = free_port();
    let (mut first, line) = start_monitor(port, &id, &dir.join("first.stderr"));
    let line_ok = line.as_deref() == Some(&format!("foxglove ws://127.0.0.1:{port} run {id}"));
    let second_err = dir.join("second.stderr");
    let (mut second, second_line) = start_monitor(port, &id, &second_err);
    let second_status = wait_bounded(&mut second, 60, "the second monitor");
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let held_port = held.local_addr().unwrap().port();
    let third_err = dir.join("third.stderr");
    let (mut third, third_line) = start_monitor(held_port, &id, &third_err);
    let third_status = wait_bounded(&mut third, 60, "the third monitor");
    drop(held);
    interrupt(&first);
    let first_status = wait_bounded(&mut first, 60, "the first monitor");
    let still_flying = octo_supervisor::live_runs().iter().any(|r| r.run_id == id);
    end_live_run(run);

    assert!(
        line_ok,
        "first monitor printed {line:?}: {}",
        std::fs::read_to_string(dir.join("first.stderr")).unwrap_or_default()
    );
    for (status, printed, err, p) in [
        (second_status, second_line, second_err, port),
        (third_status, third_line, third_err, held_port),
    ] {
        let err = std::fs::read_to_string(err).unwrap_or_default();
        assert_eq!(status.code(), Some(2), "port {p} in use: {err}");
        assert_eq!(printed, None, "nothing printed on stdout");
        assert!(
            err.contains(&p.to_string()),
            "the error names the port: {err}"
        );
    }
    assert_eq!(
        first_status.code(),
        Some(0),
        "SIGINT ends the monitor with 0"
    );
    assert!(still_flying, "detaching the monitor left the run flying");
}
