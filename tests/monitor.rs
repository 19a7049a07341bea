//! `octo monitor`: attaching to a live run, reading it, detaching — without touching it.

use std::process::{Command, Stdio};
use std::time::Duration;

use octo_tests::{
    assert_namespace_gone, bin, hover_scenario, octo, octo_json, one_run_at_a_time, scenario,
    scratch, spawn_run, wait_until_started,
};

fn snapshot(run_id: &str) -> serde_json::Value {
    let out = octo(&["monitor", "--once", "--json", "--run", run_id]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Proves the end-to-end story on a real-time `hybrid` run: two `--once --json`
/// snapshots show all four stages running with their frame counts increasing; a total loss of
/// motor 3 injected with `octo inject` shows up in the monitor (the injection event, then the
/// FDD's isolation and motor 3 among the failed motors); the summary records the injection and
/// motor 3 isolated, with no false alarm.
#[test]
fn watch_inject_and_see_motor_3_isolated() {
    let _serial = one_run_at_a_time();
    let dir = scratch("monitor");
    let f = hover_scenario(&dir, "hover", 6.0, "");
    let out = dir.join("run");
    let child = spawn_run(&f, &["-m", "hybrid", "--mode", "realtime", "--json"], &out);
    wait_until_started(&out, "octo-plant");
    std::thread::sleep(Duration::from_millis(300));
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let a = snapshot(&id);
    std::thread::sleep(Duration::from_millis(700));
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
        (b["vehicle"]["position_m"][2].as_f64().unwrap() - 5.0).abs() < 0.1,
        "hovering at 5 m: {b}"
    );
    assert_eq!(b["vehicle"]["failed_motors"], serde_json::json!([]));

    let inject = octo(&["inject", "--motor", "3", "--loss", "1", "--run", &id]);
    assert!(
        inject.status.success(),
        "{}",
        String::from_utf8_lossy(&inject.stderr)
    );
    // Snapshots until the monitor shows the injection and the isolation (or the run is over:
    // then it failed). A monitor attaching later gets the events from the topic's history,
    // which the plant hands out every 100 frames: a snapshot may come before that.
    let mut seen = None;
    while octo_supervisor::live_runs().iter().any(|r| r.run_id == id) {
        let out = octo(&["monitor", "--once", "--json", "--run", &id]);
        if !out.status.success() {
            break; // the run ended between the check and the attach
        }
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let has = |kind: &str| {
            s["events"]
                .as_array()
                .is_some_and(|e| e.iter().any(|e| e["kind"] == kind))
        };
        if s["vehicle"]["failed_motors"] == serde_json::json!([3])
            && has("injection")
            && has("isolation")
        {
            seen = Some(s);
            break;
        }
    }
    let s = seen.expect("the monitor never showed the injection and motor 3 failed");
    let events = s["events"].as_array().unwrap();
    let injection = events
        .iter()
        .find(|e| e["kind"] == "injection")
        .unwrap_or_else(|| panic!("no injection event: {s}"));
    assert_eq!(injection["motor"], 3);
    assert_eq!(injection["text"], "motor 3 loss 1.00 (injected)");
    assert!(
        events
            .iter()
            .any(|e| e["kind"] == "isolation" && e["motor"] == 3),
        "{s}"
    );

    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let i = &summary["injections"][0];
    assert_eq!(i["motor"], 3);
    assert_eq!(i["kind"], "loss");
    assert_eq!(i["value"], 1.0);
    assert_eq!(
        i["applied_frame"], injection["frame"],
        "the monitor saw the frame the plant applied it at"
    );
    let fault = &summary["faults"][0];
    assert_eq!(fault["motor"], 3);
    assert_eq!(fault["isolated_motor"], 3, "{summary}");
    assert_eq!(summary["false_alarms"], 0);
    assert_eq!(summary["crashed"], false);
    assert_namespace_gone(&out);
}

/// Proves attaching and detaching monitors does not change a lockstep run: a 1000 s total-loss
/// `hybrid` run with a monitor following it and detached by Ctrl-C (exit 0), a `--once`
/// snapshot, and a monitor whose reader closes the pipe (exit 0) keeps the in-process
/// simulator's digest.
#[test]
fn monitors_attaching_and_detaching_do_not_change_the_run() {
    use std::io::BufRead as _;
    let _serial = one_run_at_a_time();
    let dir = scratch("monitor-digest");
    let out = dir.join("run");
    let f = scenario("total-loss");
    // 1000 s (about 10 s of wall time in lockstep): long enough for the three monitors.
    let run = spawn_run(
        &f,
        &["-m", "hybrid", "--duration-s", "1000", "--json"],
        &out,
    );
    wait_until_started(&out, "octo-plant");
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let follow = || {
        Command::new(bin("octo"))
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
            .unwrap()
    };
    // First monitor: one snapshot of the running run, then detached by SIGINT.
    let mut first = follow();
    let mut lines = std::io::BufReader::new(first.stdout.take().unwrap()).lines();
    let line = lines
        .next()
        .expect("the first monitor printed nothing")
        .unwrap();
    let snap: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(snap["run_id"], id.as_str());
    octo_runtime::sys::send_signal(first.id(), libc::SIGINT).unwrap();
    assert!(first.wait().unwrap().success(), "Ctrl-C detaches cleanly");
    drop(lines);
    let once = octo(&["monitor", "--once", "--json", "--run", &id]);
    assert!(
        once.status.success(),
        "{}",
        String::from_utf8_lossy(&once.stderr)
    );
    let snap: serde_json::Value = serde_json::from_slice(&once.stdout).unwrap();
    assert_eq!(snap["mode"], "lockstep");
    // Second: its reader goes away after one line (`| head -1`); it detaches, exit code 0.
    let mut second = follow();
    let line = std::io::BufReader::new(second.stdout.take().unwrap())
        .lines()
        .next();
    assert!(line.is_some(), "the second monitor printed nothing");
    assert!(
        second.wait().unwrap().success(),
        "a closed pipe detaches cleanly"
    );
    let run_out = run.wait_with_output().unwrap();
    assert!(run_out.status.success());
    let with_monitors: serde_json::Value = serde_json::from_slice(&run_out.stdout).unwrap();
    let sim = octo_json(&[
        "sim",
        "-s",
        f.to_str().unwrap(),
        "-m",
        "hybrid",
        "--duration-s",
        "1000",
        "--json",
        "--out",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert_eq!(with_monitors["trajectory_digest"], sim["trajectory_digest"]);
    assert_namespace_gone(&out);
}

/// Proves the monitor says so and exits non-zero when there is nothing to attach to.
#[test]
fn with_no_run_the_monitor_says_so() {
    let out = octo(&["monitor", "--once", "--run", "no-such-run"]);
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no live run"));
}

/// Proves the full-screen TUI works on a real terminal (a pseudo-terminal from `script`):
/// it attaches, draws every stage and the keys line, pauses on `p`, quits on `q` with exit
/// code 0 and restores the terminal (leaves the alternate screen).
#[test]
fn the_tui_draws_pauses_and_quits_on_q() {
    use std::io::{Read as _, Write as _};
    use std::sync::{Arc, Mutex};
    let _serial = one_run_at_a_time();
    let dir = scratch("monitor-tui");
    let out = dir.join("run");
    let run = spawn_run(
        &scenario("total-loss"),
        &["-m", "hybrid", "--mode", "realtime", "--duration-s", "8"],
        &out,
    );
    wait_until_started(&out, "octo-plant");
    let id = octo_runtime::spec::RunSpec::load(&out).unwrap().run_id;
    let command = format!(
        "stty cols 120 rows 40; exec {} monitor --run {id}",
        bin("octo").display()
    );
    let mut tui = Command::new("script")
        .args(["-qfec", &command, "/dev/null"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("`script` (util-linux / bsdutils) is needed for this test");
    let screen = Arc::new(Mutex::new(Vec::new()));
    let mut stdout = tui.stdout.take().unwrap();
    let sink = Arc::clone(&screen);
    let reader = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = stdout.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink.lock().unwrap().extend_from_slice(&buf[..n]);
        }
    });
    let shown = |needle: &str| String::from_utf8_lossy(&screen.lock().unwrap()).contains(needle);
    // Hang guard only (never a performance bound): the run itself lasts 8 s.
    let wait_for = |needle: &str| {
        for _ in 0..600 {
            if shown(needle) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!(
            "the TUI never showed {needle:?}:\n{}",
            String::from_utf8_lossy(&screen.lock().unwrap())
        );
    };
    wait_for("allocator");
    let mut keys = tui.stdin.take().unwrap();
    keys.write_all(b"p").unwrap();
    keys.flush().unwrap();
    wait_for("PAUSED");
    keys.write_all(b"q").unwrap();
    keys.flush().unwrap();
    // Hang guard: a TUI that ignores `q` stays up after the run; kill it and fail.
    let mut status = None;
    for _ in 0..600 {
        status = tui.try_wait().unwrap();
        if status.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let Some(status) = status else {
        let _ = tui.kill();
        panic!("the TUI did not quit on q");
    };
    reader.join().unwrap();
    assert!(status.success(), "{status}");
    for needle in [
        // ratatui moves the cursor over blank cells: look for single words.
        "\x1b[?1049h",
        "quit",
        "pause/resume",
        "plant",
        "controller",
        "fdd",
        "rotor",
        "residual",
        "\x1b[?1049l",
    ] {
        assert!(shown(needle), "{needle:?} missing");
    }
    let _ = run.wait_with_output().unwrap();
}
