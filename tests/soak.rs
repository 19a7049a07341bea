//! `launch/soak.sh` end to end, briefly: a 15 s real-time hover with a SIGKILL and an
//! injection (the hidden `--seconds`). Checks what the report says and that it is complete —
//! never its timing or memory figures, which are measurements (docs/robustness.md, "Soak").

use std::path::Path;
use std::process::{Command, Output};

use octo_tests::{bin_dir, one_run_at_a_time, runtime_dir, scratch, workspace_root};

/// Runs `launch/soak.sh ARGS…` on the release binaries, with its own namespace root.
fn soak(args: &[&str], xdg: &Path) -> Output {
    Command::new(workspace_root().join("launch").join("soak.sh"))
        .args(args)
        .env("OCTO_BIN_DIR", bin_dir())
        .env("XDG_RUNTIME_DIR", xdg)
        .output()
        .expect("launch/soak.sh can be started")
}

/// Proves a short soak writes a report that samples all four stages and the supervisor, kills
/// and injects as asked, lists the run's incidents, finds nothing left behind, and exits with
/// the verdict the report gives.
#[test]
fn a_short_soak_reports_every_process_and_leaves_nothing_behind() {
    let _one = one_run_at_a_time();
    let dir = scratch("soak");
    let xdg = runtime_dir("soak");
    let out = dir.join("out");
    let output = soak(
        &[
            "--seconds",
            "15",
            "--kill-every",
            "5",
            "--inject-every",
            "4",
            "--inject-hold",
            "2",
            "--seed",
            "1",
            "--out",
            out.to_str().expect("UTF-8 path"),
        ],
        &xdg,
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let code = output.status.code();
    assert!(
        matches!(code, Some(0 | 1)),
        "exit {code:?} (2: the soak could not be run)\n{stdout}\n{stderr}"
    );
    let text = std::fs::read_to_string(out.join("soak.json")).expect("soak.json written");
    let report: serde_json::Value = serde_json::from_str(&text).expect("soak.json is JSON");

    for p in ["plant", "controller", "fdd", "allocator", "supervisor"] {
        let process = &report["processes"][p];
        assert!(
            process["samples"].as_u64().is_some_and(|n| n > 0),
            "{p} was sampled: {process}"
        );
        let incarnations = process["incarnations"].as_array().expect("incarnations");
        assert!(!incarnations.is_empty(), "{p} has an incarnation");
        for i in incarnations {
            assert!(i["pid"].as_u64().is_some_and(|pid| pid > 0), "{i}");
            assert!(i["rss_max_kb"].as_u64().is_some_and(|kb| kb > 0), "{i}");
            assert!(i["fds_max"].as_u64().is_some_and(|n| n > 0), "{i}");
        }
    }
    assert!(report["samples"].as_u64().is_some_and(|n| n > 0));
    assert!(report["sample_rounds"].as_u64().is_some_and(|n| n > 0));

    // One kill at 5 s (kills stop 5 s before the end); the supervisor restarted the stage, so
    // the run lists it as an incident and the stage has a second incarnation.
    let kills = report["kills"].as_array().expect("kills");
    assert_eq!(kills.len(), 1, "{kills:?}");
    let stage = kills[0]["stage"].as_str().expect("stage");
    assert!(kills[0]["pid"].as_u64().is_some(), "{kills:?}");
    assert_eq!(
        report["processes"][stage]["incarnations"]
            .as_array()
            .map(Vec::len),
        Some(2),
        "the killed {stage} was restarted"
    );
    let incidents = report["incidents"]["list"].as_array().expect("incidents");
    assert!(
        incidents
            .iter()
            .any(|i| i["service"].as_str() == Some(&format!("octo-{stage}"))),
        "the kill of {stage} is an incident: {incidents:?}"
    );
    // An injection at 4 s, cleared at 6 s, both taken.
    let injections = report["injections"].as_array().expect("injections");
    assert_eq!(injections.len(), 2, "{injections:?}");
    assert!(injections.iter().all(|i| i["exit"] == 0), "{injections:?}");
    assert_eq!(injections[1]["kind"], "clear");

    assert_eq!(report["leftovers"]["count"], 0, "{}", report["leftovers"]);
    assert_eq!(report["run_exit_code"], 0);
    assert_eq!(report["crashed"], false);
    assert!(report["max_error_m"].as_f64().is_some());
    // The exit code is the report's verdict.
    let failed = report["failed"].as_array().expect("failed");
    assert_eq!(report["ok"], failed.is_empty());
    assert_eq!(code == Some(0), failed.is_empty(), "{failed:?}");
    assert!(out.join("samples.csv").exists() && out.join("soak.txt").exists());
}

/// Proves bad arguments are refused with exit 2 and a message naming the problem, before
/// anything flies.
#[test]
fn bad_arguments_are_refused() {
    let xdg = runtime_dir("sa");
    for (args, says) in [
        (&[][..], "MINUTES is required"),
        (&["abc"][..], "not a number"),
        (&["--", "-3"][..], "positive"),
        (&["2000"][..], "at most 1440 minutes"),
        (&["--kill-every", "x", "1"][..], "--kill-every"),
    ] {
        let out = soak(args, &xdg);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    let help = soak(&["--help"], &xdg);
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).contains("--kill-every"));
}
