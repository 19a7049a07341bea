//! `octo inject`: faults injected into a live run are applied by the plant at a frame
//! boundary — the one asked for, or in real time the first after a late request's arrival —
//! recorded as applied, and handled by the FDD like the scenario's own; bad requests change
//! nothing. (The real-time injection watched with `octo monitor` is in `monitor.rs`.)

use octo_tests::{
    assert_namespace_gone, hover_scenario, octo, octo_json, one_run_at_a_time, scratch, spawn_run,
    wait_until_started,
};

/// The plant's frame as a `--once` snapshot of the monitor shows it: the newest state it had
/// published when the snapshot was taken.
fn plant_frame(run_id: &str) -> u64 {
    let out = octo(&["monitor", "--once", "--json", "--run", run_id]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let snap: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    snap["vehicle"]["frame"].as_u64().unwrap()
}

/// Sends `octo inject --motor MOTOR --loss LOSS [--at-s AT_S]` to the run and returns the
/// plant's frame before it was sent and after `octo inject` returned.
fn inject_between_snapshots(run_id: &str, motor: u8, loss: f64, at_s: Option<f64>) -> (u64, u64) {
    let before = plant_frame(run_id);
    let (motor, loss) = (motor.to_string(), loss.to_string());
    let mut args = vec![
        "inject", "--motor", &motor, "--loss", &loss, "--run", run_id,
    ];
    let at_s = at_s.map(|t| t.to_string());
    if let Some(t) = &at_s {
        args.extend(["--at-s", t]);
    }
    let inject = octo(&args);
    assert!(
        inject.status.success(),
        "{}",
        String::from_utf8_lossy(&inject.stderr)
    );
    (before, plant_frame(run_id))
}

/// The record of the injection on `motor` in a summary.
fn injection_of(summary: &serde_json::Value, motor: u8) -> &serde_json::Value {
    summary["injections"]
        .as_array()
        .and_then(|all| all.iter().find(|i| i["motor"] == motor))
        .unwrap_or_else(|| panic!("no injection on motor {motor}: {summary}"))
}

/// Asserts the property of an injection asked for frame `at_frame`: the plant applies it at
/// that frame when the request reached it in time, otherwise at the first frame after it
/// arrived — and reports the frame it was applied at. The request arrived after the plant had
/// published frame `before` and before `after + 1` (the snapshot taken once `octo inject`
/// returned showed frame `after`; the request may have come between the plant taking its
/// injections for that frame and publishing the next), so the applied frame lies in
/// [max(at_frame, before), max(at_frame, after + 1)]: exactly `at_frame` when asked ahead.
fn assert_applied_as_asked(
    summary: &serde_json::Value,
    motor: u8,
    at_frame: u64,
    (before, after): (u64, u64),
) {
    let i = injection_of(summary, motor);
    let applied = i["applied_frame"].as_u64().unwrap();
    let (lo, hi) = (at_frame.max(before), at_frame.max(after + 1));
    assert!(
        (lo..=hi).contains(&applied),
        "motor {motor}: asked for frame {at_frame}, sent while the plant was between frames \
         {before} and {after}, applied at {applied}"
    );
    if at_frame > after + 1 {
        assert_eq!(applied, at_frame, "motor {motor}: asked ahead");
    }
    // Times are frames × 1 ms; compared to within rounding.
    let near = |v: &serde_json::Value, frame: u64| {
        v.as_f64()
            .is_some_and(|t| (t - frame as f64 * 1e-3).abs() < 1e-9)
    };
    assert!(near(&i["requested_t_s"], at_frame), "motor {motor}: {i}");
    let fault = summary["faults"]
        .as_array()
        .and_then(|all| all.iter().find(|f| f["motor"] == motor))
        .unwrap_or_else(|| panic!("no fault on motor {motor}: {summary}"));
    assert!(near(&fault["t_s"], applied), "motor {motor}: {fault}");
}

/// Proves an injection in lockstep is applied exactly at the frame boundary asked for and is
/// indistinguishable from the same fault written in the scenario: the trajectory digest equals
/// the in-process simulator's with `[[faults]] t_s = 500, motor = 5, loss = 1`. It is recorded
/// in `injections`, reported as a fault and isolated as motor 5. One run, no retry: the
/// request is sent right after the start, about 13 s of wall time before the lockstep run
/// reaches frame 500 000.
#[test]
fn an_injection_in_lockstep_equals_the_scenario_fault() {
    let _serial = one_run_at_a_time();
    let dir = scratch("inject-lockstep");
    let f = hover_scenario(&dir, "hover", 600.0, "");
    let out = dir.join("run");
    let child = spawn_run(&f, &["-m", "hybrid", "--json"], &out);
    wait_until_started(&out, "octo-plant");
    let spec = octo_runtime::spec::RunSpec::load(&out).unwrap();
    let sent = inject_between_snapshots(&spec.run_id, 5, 1.0, Some(500.0));
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    assert_namespace_gone(&out);
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let i = injection_of(&s, 5);
    assert_eq!(
        i["applied_frame"], 500_000,
        "the request was sent while the plant was between frames {} and {}",
        sent.0, sent.1
    );
    assert_applied_as_asked(&s, 5, 500_000, sent);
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

/// Proves, in real time, where the requested frame can be missed, that an injection asked
/// ahead is applied at the frame asked for, one asked for a time already past is refused with
/// the run's time (exit 2, nothing sent), and one sent without `--at-s` is applied at the
/// first frame after the request arrives, reported as such: an 8 s `hybrid` hover is asked
/// for a 10 % loss of motor 2 at 0.2 s (past when sent: refused), then sent it with no time,
/// and a total loss of motor 5 at 6 s (ahead); each sent one is checked against the plant
/// frames seen before and after its request (see `assert_applied_as_asked`).
#[test]
fn in_real_time_an_injection_is_applied_at_the_frame_asked_or_the_first_after_it_arrives() {
    let _serial = one_run_at_a_time();
    let dir = scratch("inject-realtime");
    let f = hover_scenario(&dir, "hover", 8.0, "");
    let out = dir.join("run");
    let child = spawn_run(&f, &["-m", "hybrid", "--mode", "realtime", "--json"], &out);
    wait_until_started(&out, "octo-plant");
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    while plant_frame(&id) <= 200 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let refused = octo(&[
        "inject", "--motor", "2", "--loss", "0.1", "--at-s", "0.2", "--run", &id,
    ]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("0.2 is past")
            && stderr.contains("the run is at t = ")
            && stderr.contains("nothing was injected"),
        "{stderr}"
    );
    let now = inject_between_snapshots(&id, 2, 0.1, None);
    let ahead = inject_between_snapshots(&id, 5, 1.0, Some(6.0));
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    assert_namespace_gone(&out);
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(
        s["injections"].as_array().map(Vec::len),
        Some(2),
        "the refused one was never sent: {s}"
    );
    let applied = injection_of(&s, 2)["applied_frame"].as_u64().unwrap();
    assert!(
        (now.0..=now.1 + 1).contains(&applied),
        "sent with no time while the plant was between frames {now:?}, applied at {applied}"
    );
    assert_applied_as_asked(&s, 5, 6000, ahead);
    assert_eq!(injection_of(&s, 2)["value"], 0.1);
    assert_eq!(injection_of(&s, 5)["value"], 1.0);
    assert_eq!(s["crashed"], false);
}

/// Proves bad requests are refused with exit code 2 and a clear message, before anything is
/// sent.
#[test]
fn bad_injections_are_refused() {
    // Each message names the bad value and the allowed range (or the missing run).
    for (args, expected) in [
        (
            vec!["inject", "--motor", "9", "--loss", "1"],
            ["9", "1..=8"],
        ),
        (
            vec!["inject", "--motor", "2", "--loss", "2"],
            ["2", "0..=1"],
        ),
        (
            vec!["inject", "--motor", "2", "--noise-sigma=-3"],
            ["noise", "-3"],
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
            ["no live run", "no-such-run"],
        ),
    ] {
        let out = octo(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            expected.iter().all(|e| stderr.contains(e)) && stderr.contains("nothing was injected"),
            "{args:?}: {stderr}"
        );
    }
    // Exactly one of --loss, --noise-sigma, --clear.
    let out = octo(&["inject", "--motor", "2"]);
    assert_eq!(out.status.code(), Some(2));
}
