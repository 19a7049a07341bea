//! The supervisor's fault handling: services killed or hung mid-run are detected and
//! restarted, the plant is fail-stop, every incident is recorded, nothing is left behind.
//! Behaviour only: no wall-clock bound is asserted (the delays below only place the kills
//! inside the run).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use octo_tests::{
    assert_namespace_gone, bin, octo, one_run_at_a_time, pids_of, run_realtime_scenario, scenario,
    scratch, wait_until_started,
};

fn sigkill(pid: i32) {
    // The process may have exited already: that is what some tests wait for.
    let _ = octo_runtime::sys::send_signal(pid as u32, libc::SIGKILL);
}

fn start_run(out: &Path, extra: &[&str]) -> std::process::Child {
    Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            scenario("total-loss").to_str().unwrap(),
            "--json",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Proves SIGKILL of the controller, then the FDD, then the allocator in a real-time run is
/// detected each time, the service is restarted, the run completes, the vehicle does not crash,
/// and each incident is in the summary with its outage; a monitor shows the incidents and
/// restarts in order and one restart per stage.
#[test]
fn killed_stages_are_restarted_and_recorded_in_real_time() {
    let _serial = one_run_at_a_time();
    let dir = scratch("kill-rt");
    let out = dir.join("run");
    let child = start_run(
        &out,
        &["-m", "sta", "--mode", "realtime", "--duration-s", "6"],
    );
    wait_until_started(&out, "octo-plant");
    let run_arg = out.canonicalize().unwrap().display().to_string();
    for name in ["octo-controller", "octo-fdd", "octo-allocator"] {
        std::thread::sleep(Duration::from_millis(1000));
        let pids = pids_of(name, &run_arg);
        assert_eq!(pids.len(), 1, "{name}: {pids:?}");
        sigkill(pids[0]);
    }
    // A monitor attached now sees the three incidents and restarts (from the events topic's
    // history) and counts one restart per stage; polled until it does or the run is over.
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let mut seen = None;
    while octo_supervisor::live_runs().iter().any(|r| r.run_id == id) {
        let m = octo(&["monitor", "--once", "--json", "--run", &id]);
        let Ok(snap) = serde_json::from_slice::<serde_json::Value>(&m.stdout) else {
            break;
        };
        let restarts: Vec<u64> = (1..4)
            .map(|i| snap["stages"][i]["restarts"].as_u64().unwrap_or(0))
            .collect();
        if restarts == [1, 1, 1] {
            seen = Some(snap);
            break;
        }
    }
    let snap = seen.expect("the monitor never showed one restart for each stage");
    let events: Vec<(String, String)> = snap["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "incident" || e["kind"] == "restart")
        .map(|e| {
            (
                e["kind"].as_str().unwrap().to_string(),
                e["stage"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let expected: Vec<(String, String)> = ["controller", "fdd", "allocator"]
        .iter()
        .flat_map(|s| {
            [
                ("incident".to_string(), s.to_string()),
                ("restart".to_string(), s.to_string()),
            ]
        })
        .collect();
    assert_eq!(events, expected, "{snap}");
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(s["crashed"], false);
    assert_eq!(s["steps"], 6000, "the run completed");
    let incidents = s["incidents"].as_array().unwrap();
    let services: Vec<&str> = incidents
        .iter()
        .map(|i| i["service"].as_str().unwrap())
        .collect();
    assert_eq!(
        services,
        ["octo-controller", "octo-fdd", "octo-allocator"],
        "{incidents:?}"
    );
    for i in incidents {
        assert_eq!(i["kind"], "killed", "{i}");
        assert_eq!(i["action"], "restarted", "{i}");
        assert!(
            i["outage_frames"].as_u64().is_some(),
            "the service came back: {i}"
        );
    }
    assert_namespace_gone(&out);
}

/// Proves a killed controller in lockstep is restarted and the chain resumes (the plant
/// republishes the pending frame for the new process).
#[test]
fn a_killed_controller_is_restarted_in_lockstep() {
    let _serial = one_run_at_a_time();
    let dir = scratch("kill-ls");
    let out = dir.join("run");
    let child = start_run(
        &out,
        &["-m", "hybrid", "--wait", "block", "--duration-s", "100"],
    );
    wait_until_started(&out, "octo-plant");
    std::thread::sleep(Duration::from_millis(500));
    let run_arg = out.canonicalize().unwrap().display().to_string();
    let pids = pids_of("octo-controller", &run_arg);
    assert_eq!(pids.len(), 1);
    sigkill(pids[0]);
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(s["steps"], 100_000);
    assert_eq!(s["crashed"], false);
    assert_eq!(s["incidents"][0]["service"], "octo-controller");
    assert_eq!(s["incidents"][0]["action"], "restarted");
    assert_namespace_gone(&out);
}

/// Proves killing the plant ends the run with a fail-stop report (exit code 1, the reason on
/// stderr and in failure.json) and leaves nothing behind.
#[test]
fn killing_the_plant_is_fail_stop() {
    let _serial = one_run_at_a_time();
    let dir = scratch("kill-plant");
    let out = dir.join("run");
    let child = start_run(&out, &["--mode", "realtime", "--duration-s", "30"]);
    wait_until_started(&out, "octo-plant");
    std::thread::sleep(Duration::from_millis(500));
    let run_arg = out.canonicalize().unwrap().display().to_string();
    let pids = pids_of("octo-plant", &run_arg);
    assert_eq!(pids.len(), 1);
    sigkill(pids[0]);
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("octo-plant") && stderr.contains("fail-stop"),
        "{stderr}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("failure.json")).unwrap()).unwrap();
    assert_eq!(report["incidents"][0]["service"], "octo-plant");
    assert_eq!(report["incidents"][0]["action"], "fail-stop");
    assert!(
        pids_of("octo-controller", &run_arg).is_empty() && pids_of("octo-fdd", &run_arg).is_empty()
    );
    assert_namespace_gone(&out);
}

/// Proves a stage that stops producing output (an injected 5 s stall of the FDD) is taken as
/// hung, killed and restarted, and the incident says so.
#[test]
fn a_hung_stage_is_killed_and_restarted() {
    let _serial = one_run_at_a_time();
    let dir = scratch("hang");
    let (s, out) = run_realtime_scenario(
        &dir,
        "name = \"hang\"\nduration_s = 4.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n[supervision]\nhang_frames = 200\n[[stage_faults]]\nstage = \"fdd\"\nframe = 1000\nkind = \"stall\"\nduration_ms = 5000.0\n",
    );
    let incidents = s["incidents"].as_array().unwrap();
    let i = incidents
        .iter()
        .find(|i| i["service"] == "octo-fdd")
        .unwrap_or_else(|| panic!("no FDD incident: {incidents:?}"));
    assert_eq!(i["kind"], "hung");
    assert_eq!(i["action"], "restarted");
    assert!(i["frame"].as_u64().unwrap() > 1000, "{i}");
    assert_namespace_gone(&out);
}

/// Proves the plant's tick-lateness histogram reflects a known delay: a 30 ms stall injected
/// into the plant at frame 1000 makes the ticks after it late by up to 30 ms — the histogram's
/// maximum is at least that, and at least 25 ticks run more than a period late while the
/// plant catches up on its absolute schedule. (Lower bounds only: the machine can only add
/// lateness.)
#[test]
fn tick_lateness_reflects_an_injected_plant_delay() {
    let _serial = one_run_at_a_time();
    let dir = scratch("lateness");
    let (s, out) = run_realtime_scenario(
        &dir,
        "name = \"late\"\nduration_s = 2.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n[[stage_faults]]\nstage = \"plant\"\nframe = 1000\nkind = \"stall\"\nduration_ms = 30.0\n",
    );
    let t = &s["timing"];
    assert!(
        t["tick_lateness_us"]["max_us"].as_f64().unwrap() >= 29_000.0,
        "{t}"
    );
    assert!(t["overruns"].as_u64().unwrap() >= 25, "{t}");
    assert!(
        t["stages"]["plant"]["deadline_misses"].as_u64().unwrap() >= 1,
        "the plant charges its own late frames: {t}"
    );
    assert_namespace_gone(&out);
}

/// Proves deadline misses are counted and attributed exactly: a 20 ms stall injected into the
/// controller at frame 1000 of a real-time run charges each of the frames 1000..1020 to the
/// controller, and none of them to the allocator (whose input was missing).
///
/// The exact count needs the plant itself on schedule around the stall: when the plant charges
/// itself for a frame near the window (the whole machine stalled), the measurement says so and
/// the run is repeated, up to eight times — the precondition is read from the data, never
/// assumed. Misses elsewhere in the run are the machine's and are not asserted.
#[test]
fn a_controller_stall_is_charged_to_the_controller_frame_by_frame() {
    let _serial = one_run_at_a_time();
    const STALL_FRAMES: u64 = 20;
    const TOML: &str = "name = \"stall\"\nduration_s = 1.5\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n[[stage_faults]]\nstage = \"controller\"\nframe = 1000\nkind = \"stall\"\nduration_ms = 20.0\n";
    let window = 1000..1000 + STALL_FRAMES;
    let mut disturbed = Vec::new();
    for attempt in 0..8 {
        let dir = scratch(&format!("stall-{attempt}"));
        let (s, out) = run_realtime_scenario(&dir, TOML);
        assert_namespace_gone(&out);
        let ledger = std::fs::read_to_string(out.join("deadline-misses.csv")).unwrap();
        let mut charged: std::collections::BTreeMap<u64, Vec<String>> = Default::default();
        for line in ledger.lines().skip(1) {
            let (frame, stage) = line.split_once(',').unwrap();
            charged
                .entry(frame.parse().unwrap())
                .or_default()
                .push(stage.to_string());
        }
        let is = |f: &u64, who: &str| charged.get(f).is_some_and(|s| s.iter().any(|x| x == who));
        let plant_late = (window.start - 5..window.end + 5)
            .filter(|f| is(f, "plant"))
            .count();
        if plant_late > 0 {
            disturbed.push(plant_late);
            continue;
        }
        let controller: Vec<u64> = window.clone().filter(|f| is(f, "controller")).collect();
        assert_eq!(
            controller.len() as u64,
            STALL_FRAMES,
            "frames of the stall not charged to the controller: {charged:?}"
        );
        assert!(
            window.clone().all(|f| !is(&f, "allocator")),
            "the allocator was charged for its missing input: {charged:?}"
        );
        assert!(
            s["timing"]["stages"]["controller"]["deadline_misses"]
                .as_u64()
                .unwrap()
                >= STALL_FRAMES
        );
        return;
    }
    panic!(
        "the plant itself ran late around the stall in every attempt (late frames per attempt: {disturbed:?})"
    );
}
