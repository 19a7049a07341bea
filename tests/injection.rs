//! `octo inject`: faults injected into a live run are applied by the plant at a frame
//! boundary, recorded, and handled by the FDD like the scenario's own; bad requests change
//! nothing. (The real-time injection, watched with `octo monitor`, is in `monitor.rs`.)

use octo_tests::{
    assert_namespace_gone, hover_scenario, octo, octo_json, one_run_at_a_time, scratch, spawn_run,
    wait_until_started,
};

/// One lockstep `hybrid` hover of 600 s with a total loss of motor 5 injected by `octo inject
/// --at-s 500` right after the start; its summary, or `None` when the injection reached the
/// plant only after frame 500 000 (the machine stalled for seconds: a precondition, not a
/// result).
fn lockstep_run_with_injection(dir: &std::path::Path) -> Option<serde_json::Value> {
    let f = hover_scenario(dir, "hover", 600.0, "");
    let out = dir.join("run");
    let _ = std::fs::remove_dir_all(&out);
    let child = spawn_run(&f, &["-m", "hybrid", "--json"], &out);
    wait_until_started(&out, "octo-plant");
    let spec = octo_runtime::spec::RunSpec::load(&out).unwrap();
    let inject = octo(&[
        "inject",
        "--motor",
        "5",
        "--loss",
        "1",
        "--at-s",
        "500",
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
    assert_namespace_gone(&out);
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    (s["injections"][0]["applied_frame"] == 500_000).then_some(s)
}

/// Proves an injection in lockstep is applied exactly at the frame boundary asked for and is
/// indistinguishable from the same fault written in the scenario: the trajectory digest equals
/// the in-process simulator's with `[[faults]] t_s = 500, motor = 5, loss = 1`. It is recorded
/// in `injections`, reported as a fault and isolated as motor 5.
#[test]
fn an_injection_in_lockstep_equals_the_scenario_fault() {
    let _serial = one_run_at_a_time();
    let dir = scratch("inject-lockstep");
    let s = (0..3)
        .find_map(|_| lockstep_run_with_injection(&dir))
        .expect("three runs in a row reached frame 500 000 before the injection arrived");
    let i = &s["injections"][0];
    assert_eq!(i["motor"], 5);
    assert_eq!(i["kind"], "loss");
    assert_eq!(i["requested_t_s"], 500.0);
    let fault = &s["faults"][0];
    assert_eq!(fault["t_s"], 500.0);
    assert_eq!(fault["isolated_motor"], 5, "{s}");
    assert_eq!(s["false_alarms"], 0);

    let planned = hover_scenario(
        &dir,
        "hover-fault",
        600.0,
        "[[faults]]\nt_s = 500.0\nmotor = 5\nloss = 1.0\n",
    );
    let sim = octo_json(&[
        "sim",
        "-s",
        planned.to_str().unwrap(),
        "-m",
        "hybrid",
        "--json",
        "--out",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert_eq!(s["trajectory_digest"], sim["trajectory_digest"]);
    assert_eq!(s["faults"][0]["detected_s"], sim["faults"][0]["detected_s"]);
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
