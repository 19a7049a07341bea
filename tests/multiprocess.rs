//! End-to-end tests of the multi-process runtime: the real binaries, the real shared memory.
//! They assert behaviour (digests, counts, exit codes, files left behind), never wall time.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use iceoryx2::prelude::ZeroCopySend;
use octo_runtime::spec::RunSpec;
use octo_tests::{
    assert_namespace_gone, bin, octo, octo_json, one_run_at_a_time, scenario, scratch,
};

fn write_scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn digest_of(v: &serde_json::Value) -> String {
    v["trajectory_digest"].as_str().unwrap().to_string()
}

/// Proves lockstep multi-process runs equal the in-process simulator bit for bit, for two
/// scenarios and methods (one with FDD and reallocation; one in the realistic world, with
/// motor noise and a drawn fault: the stages never see the world, only the plant does).
#[test]
fn lockstep_equals_in_process_bit_for_bit() {
    let _serial = one_run_at_a_time();
    let dir = scratch("lockstep-digest");
    let noisy = write_scenario(
        &dir,
        "noisy",
        "name = \"noisy\"\nduration_s = 12.0\nseed = 7\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 4.0\nmotor = 3\nnoise_sigma_rad_s = 60.0\n\
         [[faults]]\nt_s = [6.0, 9.0]\nmotor = \"any\"\nmode = \"any\"\nloss = [0.5, 1.0]\n\
         [world]\nprofile = \"realistic\"\n",
    );
    let cases = [
        (scenario("total-loss"), "hybrid", "80"),
        (noisy, "sta", "12"),
    ];
    for (file, method, duration) in &cases {
        let f = file.to_str().unwrap();
        let sim = octo_json(&[
            "sim",
            "-s",
            f,
            "-m",
            method,
            "--duration-s",
            duration,
            "--json",
            "--out",
            dir.join(format!("sim-{method}")).to_str().unwrap(),
        ]);
        let run_dir = dir.join(format!("run-{method}"));
        let run = octo_json(&[
            "run",
            "-s",
            f,
            "-m",
            method,
            "--duration-s",
            duration,
            "--json",
            "--out",
            run_dir.to_str().unwrap(),
        ]);
        assert_eq!(digest_of(&sim), digest_of(&run), "{method} on {f}");
        assert_eq!(run["timing"]["mode"], "lockstep");
        // Lockstep: every stage handled every frame of the scenario, and the plant received
        // every frame's command.
        let frames = 1000 * duration.parse::<u64>().unwrap();
        assert_eq!(run["steps"], frames, "{method}");
        assert_eq!(sim["steps"], frames, "{method}");
        let stages = &run["timing"]["stages"];
        for stage in ["plant", "controller", "fdd", "allocator"] {
            assert!(stages[stage]["pid"].as_u64().unwrap() > 0, "{stage}");
        }
        for stage in ["controller", "fdd", "allocator"] {
            assert_eq!(stages[stage]["frames"], frames, "{method} {stage}");
            assert_eq!(
                stages[stage]["exec_us"]["count"], frames,
                "{method} {stage}"
            );
            assert_wakeups_within_latency(&stages[stage], stage);
        }
        assert_eq!(stages["plant"]["exec_us"]["count"], frames, "{method}");
        // Lockstep: the plant does not sleep for ticks; it has no wake-up lateness.
        assert_eq!(stages["plant"]["wakeup_us"]["count"], 0, "{method}");
        assert_eq!(run["timing"]["end_to_end_us"]["count"], frames, "{method}");
        assert!(run_dir.join("summary.json").exists() && run_dir.join("timeseries.csv").exists());
        assert!(run_dir.join("logs").join("octo-plant.jsonl").exists());
        assert_namespace_gone(&run_dir);
    }
}

/// A stage's wake-up lateness is timed once per frame it handled, and each is part of that
/// frame's latency (both count from the state's publication; the wake-up ends where the work
/// begins, the latency after the output went out), so no quantile of it can exceed the
/// latency's.
fn assert_wakeups_within_latency(stage: &serde_json::Value, name: &str) {
    let w = &stage["wakeup_us"];
    let l = &stage["latency_us"];
    assert_eq!(w["count"], stage["frames"], "{name}: {stage}");
    for q in ["p50_us", "p99_us", "max_us"] {
        let (w, l) = (w[q].as_f64().unwrap(), l[q].as_f64().unwrap());
        assert!(
            w > 0.0 && w <= l,
            "{name} {q}: wake-up {w} µs, latency {l} µs"
        );
    }
}

/// Proves a real-time run completes with a timing section that adds up, and leaves nothing
/// behind. How many deadlines are missed depends on the machine and is not asserted; what is
/// asserted holds whatever the load: every tick of the 3000 frames is timed (slept for or
/// overrun); every frame ended with its own command, a held one or a refused one; every
/// deadline miss is attributed to a stage and listed in `deadline-misses.csv`, the stages'
/// counts summing to the total; every frame flown with a held command is among the frames
/// charged; no stage handled more frames than there were.
#[test]
fn a_realtime_run_completes_with_timing() {
    let _serial = one_run_at_a_time();
    let dir = scratch("realtime");
    let out = dir.join("run");
    let s = octo_json(&[
        "run",
        "-s",
        scenario("total-loss").to_str().unwrap(),
        "-m",
        "sta",
        "--mode",
        "realtime",
        "--duration-s",
        "3",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let steps = 3000;
    assert_eq!(s["steps"], steps);
    assert_eq!(s["crashed"], false);
    let t = &s["timing"];
    let count = |v: &serde_json::Value| v.as_u64().unwrap_or_else(|| panic!("{v} in {t}"));
    assert_eq!(t["mode"], "realtime");
    // Every tick timed: slept until (wakeup lateness) or reached late (an overrun).
    assert_eq!(count(&t["tick_lateness_us"]["count"]), steps, "{t}");
    assert_eq!(
        count(&t["wakeup_lateness_us"]["count"]) + count(&t["overruns"]),
        steps,
        "{t}"
    );
    // Every frame ended with its command (its latency recorded), a held one or a refused one.
    let stages = &t["stages"];
    assert_eq!(count(&stages["plant"]["exec_us"]["count"]), steps, "{t}");
    assert_eq!(
        count(&t["end_to_end_us"]["count"])
            + count(&t["commands_held"])
            + count(&stages["plant"]["rejected_samples"]),
        steps,
        "{t}"
    );
    assert!(t["end_to_end_us"]["p50_us"].as_f64().unwrap() > 0.0);
    // Misses: the stages' attributed counts sum to the total, and the ledger lists each.
    let ledger = std::fs::read_to_string(out.join("deadline-misses.csv")).unwrap();
    let mut lines = ledger.lines();
    assert_eq!(lines.next(), Some("frame,stage"));
    let charged: Vec<(u64, String)> = lines
        .map(|l| {
            let (frame, stage) = l.split_once(',').unwrap();
            (frame.parse().unwrap(), stage.to_string())
        })
        .collect();
    let mut total = 0;
    for stage in ["plant", "controller", "fdd", "allocator"] {
        let misses = count(&stages[stage]["deadline_misses"]);
        let listed = charged.iter().filter(|(_, s)| s == stage).count() as u64;
        assert_eq!(misses, listed, "{stage}: {t}");
        total += misses;
        if stage != "plant" {
            // A stage that fell behind skips frames (it takes the newest sample); it never
            // handles one twice, and publishes an output for each it handles.
            let frames = count(&stages[stage]["frames"]);
            assert!(frames > 0 && frames <= steps, "{stage}: {frames} frames");
            assert_eq!(count(&stages[stage]["exec_us"]["count"]), frames, "{stage}");
            assert_wakeups_within_latency(&stages[stage], stage);
        }
    }
    assert_eq!(count(&t["deadline_misses"]), total, "{t}");
    assert_eq!(charged.len() as u64, total, "every miss listed once");
    assert!(charged.iter().all(|(f, _)| *f < steps), "{charged:?}");
    // A frame flown on a held command was charged to some stage.
    let mut frames_charged: Vec<u64> = charged.iter().map(|(f, _)| *f).collect();
    frames_charged.sort_unstable();
    frames_charged.dedup();
    assert!(
        count(&t["commands_held"]) <= frames_charged.len() as u64,
        "{} held, {} frames charged",
        t["commands_held"],
        frames_charged.len()
    );
    assert_namespace_gone(&out);
}

/// Proves `--wait due` (sleep until shortly before the next state is due, then poll) keeps
/// the chain whole: in lockstep nothing is due, so it flies the in-process digest; in real
/// time every frame ends with a command (its own, a held or a refused one), the stages handle
/// frames and time their wake-ups, and nothing is left behind. Whether it lowers the latency
/// is a benchmark's question (`launch/bench.sh --wait due`), not asserted here.
#[test]
fn waiting_for_the_due_state_keeps_the_chain_whole() {
    let _serial = one_run_at_a_time();
    let dir = scratch("wait-due");
    let f = scenario("total-loss");
    let f = f.to_str().unwrap();
    let sim = octo_json(&[
        "sim",
        "-s",
        f,
        "-m",
        "hybrid",
        "--duration-s",
        "20",
        "--json",
        "--out",
        dir.join("sim").to_str().unwrap(),
    ]);
    let lockstep = octo_json(&[
        "run",
        "-s",
        f,
        "-m",
        "hybrid",
        "--duration-s",
        "20",
        "--wait",
        "due",
        "--json",
        "--out",
        dir.join("lockstep").to_str().unwrap(),
    ]);
    assert_eq!(digest_of(&sim), digest_of(&lockstep));
    let out = dir.join("realtime");
    let s = octo_json(&[
        "run",
        "-s",
        f,
        "-m",
        "hybrid",
        "--mode",
        "realtime",
        "--duration-s",
        "3",
        "--wait",
        "due",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = &s["timing"];
    let count = |v: &serde_json::Value| v.as_u64().unwrap_or_else(|| panic!("{v} in {t}"));
    assert_eq!(s["steps"], 3000);
    assert_eq!(
        count(&t["end_to_end_us"]["count"])
            + count(&t["commands_held"])
            + count(&t["stages"]["plant"]["rejected_samples"]),
        3000,
        "{t}"
    );
    for stage in ["controller", "fdd", "allocator"] {
        // A stage that slept past its inputs would handle a few frames only; one tenth is far
        // below what even a stalling machine gives (a late stage takes the newest state).
        let frames = count(&t["stages"][stage]["frames"]);
        assert!(frames >= 300, "{stage} handled {frames} frames: {t}");
        assert_wakeups_within_latency(&t["stages"][stage], stage);
    }
    assert_namespace_gone(&out);
    assert_namespace_gone(&dir.join("lockstep"));
}

/// Proves two runs at the same time keep to their own namespaces: both give their in-process
/// digests.
#[test]
fn two_runs_at_once_do_not_interfere() {
    let _serial = one_run_at_a_time();
    let dir = scratch("parallel");
    let f = scenario("total-loss");
    let start = |method: &str| {
        Command::new(bin("octo"))
            .args([
                "run",
                "-s",
                f.to_str().unwrap(),
                "-m",
                method,
                "--duration-s",
                "80",
                "--json",
                "--out",
            ])
            .arg(dir.join(method))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let a = start("sta");
    let b = start("aftc-online");
    for (child, method) in [(a, "sta"), (b, "aftc-online")] {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{method}");
        let run: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let sim = octo_json(&[
            "sim",
            "-s",
            f.to_str().unwrap(),
            "-m",
            method,
            "--duration-s",
            "80",
            "--json",
            "--out",
            dir.join(format!("sim-{method}")).to_str().unwrap(),
        ]);
        assert_eq!(digest_of(&run), digest_of(&sim), "{method}");
        assert_namespace_gone(&dir.join(method));
    }
}

/// Proves Ctrl-C (SIGINT) stops a real-time run cleanly: exit code 130, every service gone,
/// nothing of the namespace left in /dev/shm or on disk.
#[test]
fn ctrl_c_stops_a_run_and_leaves_nothing_behind() {
    let _serial = one_run_at_a_time();
    let dir = scratch("sigint");
    let out = dir.join("run");
    let mut child = Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            scenario("total-loss").to_str().unwrap(),
            "--mode",
            "realtime",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait (without a time bound on success) until the services are up: the plant's log says
    // "started".
    let plant_log = out.join("logs").join("octo-plant.jsonl");
    for _ in 0..3000 {
        if std::fs::read_to_string(&plant_log).is_ok_and(|t| t.contains("started")) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    octo_runtime::sys::send_signal(child.id(), libc::SIGINT).unwrap();
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert_namespace_gone(&out);
}

/// Proves a service started by hand exits with exit code 2 and a message naming the service
/// and the cause.
#[test]
fn a_service_without_a_supervisor_says_so() {
    let _serial = one_run_at_a_time();
    for name in [
        "octo-plant",
        "octo-controller",
        "octo-fdd",
        "octo-allocator",
    ] {
        let out = Command::new(bin(name)).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("no run to join"),
            "{name}: {stderr}"
        );
    }
}

/// A message of another layout published under the state topic's name, as an older build
/// would.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("octoftc::StateSample/v0")]
#[repr(C)]
struct OldStateSample {
    frame: u64,
    position_m: [f64; 3],
}

/// Proves a service meeting a message type of another version exits with exit code 2 and a
/// message naming the service, the topic and the cause.
#[test]
fn a_service_meeting_another_message_version_says_so() {
    let _serial = one_run_at_a_time();
    use iceoryx2::prelude::*;
    let dir = scratch("version");
    let (run_id, namespace) = octo_supervisor_free_namespace();
    let cfg = octo_runtime::bus::config(&namespace).unwrap();
    let node = NodeBuilder::new()
        .config(&cfg)
        .create::<ipc::Service>()
        .unwrap();
    let _old = node
        .service_builder(&ServiceName::new("octoftc/state").unwrap())
        .publish_subscribe::<OldStateSample>()
        .open_or_create()
        .unwrap();
    let spec = RunSpec {
        run_id,
        run_dir: dir.clone(),
        namespace: namespace.clone(),
        brief: octo_runtime::spec::StageBrief::of(
            &shared_types::scenario::Scenario::load(&scenario("fault-free")).unwrap(),
        ),
        mode: octo_runtime::spec::Mode::Lockstep,
        wait: octo_runtime::spec::WaitStrategy::Block,
        sched_fifo_priority: None,
        supervisor_pid: std::process::id(),
        log: shared_types::run_folder::LogLevel::None,
    };
    spec.store().unwrap();
    let out = Command::new(bin("octo-controller"))
        .arg("--run")
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("octo-controller")
            && stderr.contains("octoftc/state")
            && stderr.contains("another message type"),
        "{stderr}"
    );
    drop(_old);
    drop(node);
    octo_runtime::bus::remove_namespace(&namespace).unwrap();
}

fn octo_supervisor_free_namespace() -> (String, octo_runtime::spec::Namespace) {
    let root = octo_runtime::runs_root::prepare().unwrap();
    octo_runtime::spec::Namespace::fresh(&root)
}

/// Proves a NaN injected into the controller's output is refused by the allocator, counted in
/// the summary, and never reaches the plant (the plant refuses nothing and the vehicle flies
/// on).
#[test]
fn a_nan_sample_is_refused_counted_and_stopped() {
    let _serial = one_run_at_a_time();
    let dir = scratch("nan");
    let f = write_scenario(
        &dir,
        "nan",
        "name = \"nan\"\nduration_s = 6.0\n[trajectory]\nkind = \"helix\"\n[[stage_faults]]\nstage = \"controller\"\nframe = 2000\nkind = \"nan\"\n[[stage_faults]]\nstage = \"controller\"\nframe = 4000\nkind = \"nan\"\n",
    );
    let s = octo_json(&[
        "run",
        "-s",
        f.to_str().unwrap(),
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    let stages = &s["timing"]["stages"];
    assert_eq!(stages["allocator"]["rejected_samples"], 2, "{stages}");
    assert_eq!(stages["plant"]["rejected_samples"], 0);
    assert_eq!(s["timing"]["rejected_samples"], 2);
    assert_eq!(s["crashed"], false);
    assert!(
        s["final_state"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v.as_f64().is_some_and(f64::is_finite))
    );
}

/// Proves real time asks for SCHED_FIFO by default and the summary's `timing.scheduling`
/// says what each stage got, as the kernel reports it: where the system allows it (root or
/// CAP_SYS_NICE, as in CI), the plant at 80 and the controller, FDD and allocator at 79, 78
/// and 77, all with locked memory; where it refuses, normal scheduling and a warning on
/// stderr naming the refusal. `--sched-other` asks for nothing and gets normal scheduling;
/// lockstep asks for nothing by default.
#[test]
fn real_time_asks_for_priority_by_default_and_the_summary_says_what_it_got() {
    let _serial = one_run_at_a_time();
    let dir = scratch("scheduling");
    let fault_free = scenario("fault-free");
    let fault_free = fault_free.to_str().unwrap();
    let fly = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let mut args = vec![
            "run",
            "-s",
            fault_free,
            "--duration-s",
            "1",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let run = octo(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        (
            summary["timing"]["scheduling"].clone(),
            String::from_utf8_lossy(&run.stderr).to_string(),
        )
    };
    let stages = ["plant", "controller", "fdd", "allocator"];
    let (s, stderr) = fly("default", &["--mode", "realtime"]);
    assert_eq!(s["requested_fifo_priority"], 80, "{s}");
    if s["stages"]["plant"]["policy"] == "SCHED_FIFO" {
        for (stage, priority) in stages.iter().zip([80, 79, 78, 77]) {
            let got = &s["stages"][stage];
            assert_eq!(got["policy"], "SCHED_FIFO", "{stage}: {s}");
            assert_eq!(got["priority"], priority, "{stage}: {s}");
            assert_eq!(got["memory_locked"], true, "{stage}: {s}");
        }
    } else {
        assert!(
            stderr.contains("SCHED_FIFO and locked memory were asked but not granted"),
            "{stderr}"
        );
    }
    let (s, _) = fly("other", &["--mode", "realtime", "--sched-other"]);
    assert_eq!(s["requested_fifo_priority"], serde_json::Value::Null, "{s}");
    for stage in stages {
        assert_eq!(s["stages"][stage]["policy"], "SCHED_OTHER", "{stage}: {s}");
        assert_eq!(s["stages"][stage]["memory_locked"], false, "{stage}: {s}");
    }
    let (s, _) = fly("lockstep", &[]);
    assert_eq!(s["requested_fifo_priority"], serde_json::Value::Null, "{s}");
    assert_eq!(s["stages"]["plant"]["policy"], "SCHED_OTHER", "{s}");
    let out = octo(&[
        "run",
        "-s",
        fault_free,
        "--sched-other",
        "--sched-fifo",
        "50",
    ]);
    assert_eq!(out.status.code(), Some(2), "the two options conflict");
}

/// Proves `octo run` refuses bad input before starting anything.
#[test]
fn octo_run_refuses_bad_input() {
    let _serial = one_run_at_a_time();
    let out = octo(&[
        "run",
        "-s",
        scenario("fault-free").to_str().unwrap(),
        "--sched-fifo",
        "200",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = octo(&["run", "-s", "/nonexistent.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let dir = scratch("run-bad-input");
    // A --bin-dir without the services: refused naming the binary, no run folder made.
    let run_dir = dir.join("run");
    let empty = dir.join("no-services");
    std::fs::create_dir_all(&empty).unwrap();
    let out = octo(&[
        "run",
        "-s",
        scenario("fault-free").to_str().unwrap(),
        "--bin-dir",
        empty.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("not found") && stderr.contains("--bin-dir"),
        "{stderr}"
    );
    assert!(!run_dir.exists(), "a run folder was made: {stderr}");
    // An --out that holds another run's files: refused, the files untouched.
    std::fs::create_dir_all(&run_dir).unwrap();
    std::fs::write(run_dir.join("summary.json"), "earlier").unwrap();
    let out = octo(&[
        "run",
        "-s",
        scenario("fault-free").to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("already exists") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(run_dir.join("summary.json")).unwrap(),
        "earlier"
    );
}

/// Proves that log lines off a terminal carry no colour codes, the services' as well as
/// `octo`'s own: a 1 s lockstep hover with `RUST_LOG=info` and stderr on a pipe.
#[test]
fn logs_off_a_terminal_have_no_colour_codes() {
    let _serial = one_run_at_a_time();
    let dir = scratch("no-colour");
    let f = octo_tests::hover_scenario(&dir, "hover", 1.0, "");
    let out = Command::new(bin("octo"))
        .args(["run", "-s", f.to_str().unwrap(), "--log", "none", "--out"])
        .arg(dir.join("run"))
        .env("RUST_LOG", "info")
        .env_remove("NO_COLOR")
        .output()
        .expect("octo run can be started");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("running multi-process") && stderr.contains("service=\"octo-plant\""),
        "octo's and the plant's lines are there: {stderr}"
    );
    assert!(
        !stderr.contains('\u{1b}'),
        "colour codes on a pipe: {stderr}"
    );
}

/// Runs `launch/run.sh` with `args` (after the binaries are built) and parses its JSON.
fn launch_script(args: &[&str]) -> serde_json::Value {
    let _built = bin("octo");
    let out = Command::new(octo_tests::workspace_root().join("launch/run.sh"))
        .args(args)
        .output()
        .expect("launch/run.sh can be started");
    assert!(
        out.status.success(),
        "launch/run.sh {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is the summary JSON")
}

/// Proves the README's `launch/run.sh --method sta` works: a `--method`, `--scenario` or
/// `--mode` of the user's replaces the script's default instead of being refused as repeated,
/// and the other defaults stay; and that the run folder it names holds the run's figure.
#[test]
fn the_launch_script_takes_the_users_method_scenario_and_mode() {
    let _serial = one_run_at_a_time();
    let dir = scratch("launch-script");
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    let s = launch_script(&[
        "--method",
        "sta",
        "--duration-s",
        "2",
        "--json",
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(
        (&s["method"], &s["scenario"], &s["timing"]["mode"]),
        (&"sta".into(), &"total-loss".into(), &"lockstep".into())
    );
    // The run leaves a picture: the figure drawn from the plant's time series.
    let folder = PathBuf::from(s["run_folder"].as_str().unwrap());
    let svg = std::fs::read_to_string(folder.join("figure.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("total-loss — sta"));
    let fault_free = scenario("fault-free");
    let s = launch_script(&[
        "-s",
        fault_free.to_str().unwrap(),
        "--duration-s",
        "1",
        "--json",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(
        (&s["method"], &s["scenario"]),
        (&"hybrid".into(), &"fault-free".into())
    );
    let s = launch_script(&[
        "--mode=realtime",
        "-m",
        "pid",
        "--duration-s",
        "0.5",
        "--json",
        "--out",
        c.to_str().unwrap(),
    ]);
    assert_eq!(
        (&s["method"], &s["timing"]["mode"]),
        (&"pid".into(), &"realtime".into())
    );
}

/// Proves a scenario's stage settings reach the stage processes: with a lower position gain and
/// doubled FDD thresholds a lockstep run equals the in-process run bit for bit (and differs
/// from the shipped settings' run), its summary records the keys, and its flight log holds
/// the settings the processes flew (what `octo replay` rebuilds them from).
#[test]
fn stage_settings_of_the_scenario_fly_the_same_in_lockstep() {
    let _serial = one_run_at_a_time();
    let dir = scratch("stage-settings-lockstep");
    let base = "name = \"settings\"\nduration_s = 20.0\nmethod = \"hybrid\"\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 10.0\nmotor = 3\nloss = 1.0\n";
    let tuned = write_scenario(
        &dir,
        "tuned",
        &format!(
            "{base}[controller.position]\nkp = 4.0\n[fdd]\nthreshold_rad = [0.04, 0.04, 0.013]\n"
        ),
    );
    let shipped = write_scenario(&dir, "shipped", base);
    let flown = |cmd: &str, file: &Path, name: &str| {
        octo_json(&[
            cmd,
            "-s",
            file.to_str().unwrap(),
            "--json",
            "--log",
            "full",
            "--out",
            dir.join(name).to_str().unwrap(),
        ])
    };
    let sim = flown("sim", &tuned, "sim");
    let run = flown("run", &tuned, "run");
    let plain = flown("sim", &shipped, "plain");
    assert_eq!(run["trajectory_digest"], sim["trajectory_digest"]);
    assert_ne!(sim["trajectory_digest"], plain["trajectory_digest"]);
    assert_eq!(run["settings"], sim["settings"]);
    assert_eq!(run["settings"]["controller"]["position"]["kp"], 4.0);
    let replay = octo(&[
        "replay",
        dir.join("run/flight.mcap").to_str().unwrap(),
        "--stage",
        "fdd",
    ]);
    assert!(
        replay.status.success(),
        "the FDD replays with the settings it flew: {}{}",
        String::from_utf8_lossy(&replay.stdout),
        String::from_utf8_lossy(&replay.stderr)
    );
}
