//! `octo monitor`: attaching to a live run, reading it, detaching — without touching it.

use std::process::{Command, Stdio};
use std::time::Duration;

use octo_tests::{bin, octo, octo_json, one_run_at_a_time, scenario, scratch, wait_until_started};

fn snapshot(run_id: &str) -> serde_json::Value {
    let out = octo(&["monitor", "--once", "--json", "--run", run_id]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Proves two `--once --json` snapshots of a real-time run show all four stages running with
/// their frame counts increasing, and the vehicle's state.
#[test]
fn snapshots_show_four_running_stages_advancing() {
    let _serial = one_run_at_a_time();
    let dir = scratch("monitor");
    let out = dir.join("run");
    let child = Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            scenario("total-loss").to_str().unwrap(),
            "-m",
            "hybrid",
            "--mode",
            "realtime",
            "--duration-s",
            "6",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until_started(&out, "octo-plant");
    std::thread::sleep(Duration::from_millis(500));
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let a = snapshot(&id);
    std::thread::sleep(Duration::from_millis(1000));
    let b = snapshot(&id);
    for (name, i) in [
        ("plant", 0),
        ("controller", 1),
        ("fdd", 2),
        ("allocator", 3),
    ] {
        assert_eq!(a["stages"][i]["name"], name);
        assert_eq!(b["stages"][i]["state"], "running", "{b}");
        let (fa, fb) = (
            a["stages"][i]["frame"].as_u64().unwrap(),
            b["stages"][i]["frame"].as_u64().unwrap(),
        );
        assert!(fb > fa, "{name}: {fa} then {fb}");
    }
    assert!(b["vehicle"]["frame"].as_u64().unwrap() > a["vehicle"]["frame"].as_u64().unwrap());
    assert!(
        b["vehicle"]["position_m"][0].as_f64().unwrap() > 1.0,
        "on the helix: {b}"
    );
    let _ = child.wait_with_output().unwrap();
}

/// Proves attaching and detaching a monitor does not change a lockstep run: same digest as
/// the in-process simulator with a monitor following it throughout.
#[test]
fn a_monitor_does_not_change_the_run() {
    let _serial = one_run_at_a_time();
    let dir = scratch("monitor-digest");
    let out = dir.join("run");
    let f = scenario("total-loss");
    let run = Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            f.to_str().unwrap(),
            "-m",
            "hybrid",
            "--wait",
            "block",
            "--duration-s",
            "80",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until_started(&out, "octo-plant");
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let monitor = Command::new(bin("octo"))
        .args([
            "monitor",
            "--follow",
            "--json",
            "--interval-ms",
            "100",
            "--run",
            &id,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let run_out = run.wait_with_output().unwrap();
    let monitor_out = monitor.wait_with_output().unwrap();
    assert!(run_out.status.success());
    let lines = String::from_utf8_lossy(&monitor_out.stdout).lines().count();
    assert!(lines >= 1, "the monitor followed the run");
    let with_monitor: serde_json::Value = serde_json::from_slice(&run_out.stdout).unwrap();
    let sim = octo_json(&[
        "sim",
        "-s",
        f.to_str().unwrap(),
        "-m",
        "hybrid",
        "--duration-s",
        "80",
        "--json",
        "--out",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert_eq!(with_monitor["trajectory_digest"], sim["trajectory_digest"]);
}

/// Proves the monitor says so and exits non-zero when there is nothing to attach to.
#[test]
fn with_no_run_the_monitor_says_so() {
    let out = octo(&["monitor", "--once", "--run", "no-such-run"]);
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no live run"));
}
