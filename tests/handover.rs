//! State handover: a controller, FDD or allocator that dies mid-run and is restarted resumes
//! from its checkpoint. In lockstep the run is then bit for bit the run without the death (the
//! same trajectory digest), whichever stage dies and wherever — before, between and after the
//! faults, by an injected exit or by SIGKILL; a cold restart (`warm_restart = false`) is not.
//! In real time an FDD killed after an isolation keeps the motor declared. Behaviour only: no
//! wall-clock bound is asserted (the sleeps only place the kills inside the runs).

use std::path::{Path, PathBuf};
use std::time::Duration;

use octo_flightlog::reader::{BuildCheck, FlightLog};
use octo_tests::{
    assert_namespace_gone, one_run_at_a_time, pids_of, scratch, spawn_run, wait_until_started,
};
use serde_json::Value;

/// 60 s of the hybrid method on the helix with two total losses (motor 1 at 20 s, motor 5 at
/// 40 s); frames 10 000, 30 000 and 50 000 are before, between and after them.
const TWO_FAULTS: &str = r#"
name = "handover"
duration_s = 60.0
method = "hybrid"
seed = 3

[trajectory]
kind = "helix"

[[faults]]
t_s = 20.0
motor = 1
loss = 1.0

[[faults]]
t_s = 40.0
motor = 5
loss = 1.0
"#;

const FRAMES: [u64; 3] = [10_000, 30_000, 50_000];
const STAGES: [&str; 3] = ["controller", "fdd", "allocator"];

/// Writes `toml` into `dir` as `name.toml`.
fn write_scenario(dir: &Path, name: &str, toml: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, toml).unwrap();
    path
}

/// Flies `scenario` in lockstep (no flight log) into `dir/name`; the summary.
fn lockstep(dir: &Path, name: &str, scenario: &Path) -> Value {
    lockstep_with(dir, name, scenario, &[])
}

/// [`lockstep`] with more flags of `octo run`.
fn lockstep_with(dir: &Path, name: &str, scenario: &Path, extra: &[&str]) -> Value {
    let out = dir.join(name);
    let mut args = vec!["--json", "--log", "none"];
    args.extend_from_slice(extra);
    let child = spawn_run(scenario, &args, &out);
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{name}: the run failed");
    assert_namespace_gone(&out);
    serde_json::from_slice(&output.stdout).unwrap()
}

fn incidents(s: &Value) -> Vec<Value> {
    s["incidents"].as_array().cloned().unwrap_or_default()
}

/// Proves, for each of controller, FDD and allocator and at a frame before, between and after
/// the faults, that an injected `exit` fires once (one incident, even though the restarted
/// process reaches the same frame), the restart is warm from the checkpoint of the frame
/// before, and the trajectory digest equals the run without the exit (also when a run folder is
/// flown again, with `--force`); and that a cold restart of the FDD between the faults changes it (so the
/// comparison can fail).
#[test]
fn an_exit_and_a_warm_restart_leave_a_lockstep_run_bit_for_bit_unchanged() {
    let _serial = one_run_at_a_time();
    let dir = scratch("handover-exit");
    let base = lockstep(&dir, "base", &write_scenario(&dir, "base", TWO_FAULTS));
    let digest = base["trajectory_digest"].as_str().unwrap().to_string();
    assert!(incidents(&base).is_empty());
    for stage in STAGES {
        for frame in FRAMES {
            let name = format!("{stage}-{frame}");
            let toml = format!(
                "{TWO_FAULTS}\n[[stage_faults]]\nstage = \"{stage}\"\nframe = {frame}\nkind = \"exit\"\n"
            );
            let s = lockstep(&dir, &name, &write_scenario(&dir, &name, &toml));
            let i = incidents(&s);
            assert_eq!(i.len(), 1, "{name}: the exit fires once: {i:?}");
            assert_eq!(i[0]["service"], format!("octo-{stage}"), "{name}");
            assert_eq!(i[0]["kind"], "exited", "{name}");
            assert_eq!(i[0]["restart"], "warm", "{name}: {}", i[0]);
            assert_eq!(i[0]["checkpoint_frame"], frame - 1, "{name}: {}", i[0]);
            assert_eq!(s["trajectory_digest"], digest.as_str(), "{name}");
        }
    }
    // The same run folder flown again (`--force`): the first run's fired-fault marker does
    // not hold the second run's exit back.
    let again = lockstep_with(&dir, "fdd-30000", &dir.join("fdd-30000.toml"), &["--force"]);
    assert_eq!(
        incidents(&again).len(),
        1,
        "a reused run folder fires again"
    );
    let toml = format!(
        "{TWO_FAULTS}\n[supervision]\nwarm_restart = false\n\n[[stage_faults]]\nstage = \"fdd\"\nframe = 30000\nkind = \"exit\"\n"
    );
    let s = lockstep(&dir, "cold", &write_scenario(&dir, "cold", &toml));
    assert_eq!(incidents(&s)[0]["restart"], "cold");
    assert_eq!(incidents(&s)[0]["checkpoint_frame"], Value::Null);
    assert_ne!(
        s["trajectory_digest"],
        digest.as_str(),
        "a cold FDD restart after the first isolation forgets it"
    );
}

/// Proves a SIGKILL of each of controller, FDD and allocator at an arbitrary moment of a
/// lockstep run (wherever in its frame the process was) is followed by a warm restart and the
/// digest of the run without the kill.
#[test]
fn a_sigkill_and_a_warm_restart_leave_a_lockstep_run_bit_for_bit_unchanged() {
    let _serial = one_run_at_a_time();
    let dir = scratch("handover-kill");
    let scenario = write_scenario(&dir, "base", TWO_FAULTS);
    let base = lockstep(&dir, "base", &scenario);
    for (n, stage) in STAGES.into_iter().enumerate() {
        let out = dir.join(stage);
        let child = spawn_run(&scenario, &["--json", "--log", "none"], &out);
        wait_until_started(&out, "octo-plant");
        // Different moments for the three, inside the run.
        std::thread::sleep(Duration::from_millis(150 + 200 * n as u64));
        let run_arg = out.canonicalize().unwrap().display().to_string();
        let pids = pids_of(&format!("octo-{stage}"), &run_arg);
        assert_eq!(pids.len(), 1, "{stage}: {pids:?}");
        let _ = octo_runtime::sys::send_signal(pids[0] as u32, libc::SIGKILL);
        let output = child.wait_with_output().unwrap();
        assert!(output.status.success(), "{stage}: the run failed");
        let s: Value = serde_json::from_slice(&output.stdout).unwrap();
        let i = incidents(&s);
        assert_eq!(i.len(), 1, "{stage}: the kill landed inside the run: {i:?}");
        assert_eq!(i[0]["kind"], "killed", "{stage}");
        assert_eq!(i[0]["restart"], "warm", "{stage}: {}", i[0]);
        assert_eq!(
            s["trajectory_digest"], base["trajectory_digest"],
            "{stage}: killed at frame {}",
            i[0]["frame"]
        );
        assert_namespace_gone(&out);
    }
}

/// Proves, in real time, that an FDD SIGKILLed after it isolated a failed motor comes back
/// warm and never stops declaring it: in the flight log, once motor 1 is declared failed,
/// every later fault estimate declares it (no reset, no re-detection).
#[test]
fn a_realtime_fdd_killed_after_an_isolation_keeps_the_motor_declared() {
    let _serial = one_run_at_a_time();
    let dir = scratch("handover-rt");
    let toml = r#"
name = "handover-rt"
duration_s = 8.0
method = "hybrid"
seed = 4

[trajectory]
kind = "helix"

[[faults]]
t_s = 1.5
motor = 1
loss = 1.0
"#;
    let scenario = write_scenario(&dir, "rt", toml);
    let out = dir.join("run");
    let child = spawn_run(
        &scenario,
        &["--json", "--mode", "realtime", "--log", "full"],
        &out,
    );
    wait_until_started(&out, "octo-plant");
    // Isolation comes about 0.1 s after the fault at 1.5 s; the kill at about 4.5 s.
    std::thread::sleep(Duration::from_millis(4500));
    let run_arg = out.canonicalize().unwrap().display().to_string();
    let pids = pids_of("octo-fdd", &run_arg);
    assert_eq!(pids.len(), 1, "{pids:?}");
    let _ = octo_runtime::sys::send_signal(pids[0] as u32, libc::SIGKILL);
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "the run failed");
    let s: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(s["crashed"], false);
    let i = incidents(&s);
    assert_eq!(i.len(), 1, "{i:?}");
    assert_eq!(i[0]["service"], "octo-fdd");
    assert_eq!(i[0]["restart"], "warm", "{}", i[0]);
    let killed_at = i[0]["frame"].as_u64().unwrap();
    let log = FlightLog::open(&out.join("flight.mcap"), BuildCheck::Strict).unwrap();
    let masks: Vec<(u64, u8)> = log
        .frames
        .iter()
        .enumerate()
        .filter_map(|(k, f)| f.estimate.map(|e| (k as u64, e.failed_mask)))
        .collect();
    let declared = masks
        .iter()
        .find(|(_, m)| m & 1 != 0)
        .map(|(k, _)| *k)
        .expect("motor 1 was isolated");
    assert!(
        declared < killed_at,
        "isolated at frame {declared}, before the kill at {killed_at}"
    );
    let dropped: Vec<u64> = masks
        .iter()
        .filter(|(k, m)| *k > declared && m & 1 == 0)
        .map(|(k, _)| *k)
        .collect();
    assert!(
        dropped.is_empty(),
        "motor 1 no longer declared at frames {:?}…",
        &dropped[..dropped.len().min(5)]
    );
    assert_namespace_gone(&out);
}
