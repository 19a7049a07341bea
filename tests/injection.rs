//! `octo inject`: faults injected into a live run are applied by the plant at a frame
//! boundary, recorded, and handled by the FDD like the scenario's own; bad requests change
//! nothing.

use std::process::{Command, Stdio};
use std::time::Duration;

use octo_tests::{
    assert_namespace_gone, bin, octo, one_run_at_a_time, scratch, wait_until_started,
};

/// Proves a total loss of motor 3 injected into a real-time `hybrid` run is applied, recorded
/// in `injections`, reported as a fault, and isolated as motor 3 by the FDD with no false
/// alarm.
#[test]
fn an_injected_total_loss_is_applied_recorded_and_isolated() {
    let _serial = one_run_at_a_time();
    let dir = scratch("inject");
    let f = dir.join("hover.toml");
    std::fs::write(&f, "name = \"hover\"\nduration_s = 5.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n").unwrap();
    let out = dir.join("run");
    let child = Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            f.to_str().unwrap(),
            "-m",
            "hybrid",
            "--mode",
            "realtime",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until_started(&out, "octo-plant");
    std::thread::sleep(Duration::from_millis(1000));
    let spec = octo_runtime::spec::RunSpec::load(&out).unwrap();
    let inject = octo(&[
        "inject",
        "--motor",
        "3",
        "--loss",
        "1",
        "--run",
        &spec.run_id,
    ]);
    assert!(
        inject.status.success(),
        "{}",
        String::from_utf8_lossy(&inject.stderr)
    );
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let i = &s["injections"][0];
    assert_eq!(i["motor"], 3);
    assert_eq!(i["kind"], "loss");
    assert!(i["applied_frame"].as_u64().unwrap() > 0);
    let fault = &s["faults"][0];
    assert_eq!(fault["motor"], 3);
    assert_eq!(fault["isolated_motor"], 3, "{s}");
    assert_eq!(s["false_alarms"], 0);
    assert_eq!(s["crashed"], false);
    assert_namespace_gone(&out);
}

/// Proves bad requests are refused with exit code 2 and a clear message, before anything is
/// sent.
#[test]
fn bad_injections_are_refused() {
    for (args, expected) in [
        (
            vec!["inject", "--motor", "9", "--loss", "1"],
            "--motor must be 1..=8",
        ),
        (
            vec!["inject", "--motor", "2", "--loss", "2"],
            "--loss must be within 0..=1",
        ),
        (
            vec!["inject", "--motor", "2", "--noise-sigma=-3"],
            "--noise-sigma must be >= 0",
        ),
        (
            vec![
                "inject",
                "--motor",
                "2",
                "--loss",
                "1",
                "--run",
                "no-such-run",
            ],
            "no live run",
        ),
    ] {
        let out = octo(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected) && stderr.contains("nothing was injected"),
            "{args:?}: {stderr}"
        );
    }
    // Exactly one of --loss, --noise-sigma, --clear.
    let out = octo(&["inject", "--motor", "2"]);
    assert_eq!(out.status.code(), Some(2));
}
