//! End-to-end tests of `octo sim`: the binary, its run folder, its errors.

use octo_tests::{octo, octo_json, scenario, scratch};

/// Proves that `--json` prints the summary, with the stable field names of the interface, and
/// the run folder's path (`run_folder`), and that the run folder holds the same summary and a
/// time series.
#[test]
fn sim_json_prints_the_summary_and_writes_the_run_folder() {
    let dir = scratch("sim-json");
    let out = dir.join("run");
    let s = octo_json(&[
        "sim",
        "--scenario",
        scenario("total-loss").to_str().unwrap(),
        "--json",
        "--duration-s",
        "80",
        "--out",
        out.to_str().unwrap(),
    ]);
    for key in [
        "scenario",
        "method",
        "duration_s",
        "steps",
        "crashed",
        "tracking",
        "faults",
        "effort",
        "false_alarms",
        "final_state",
        "trajectory_digest",
    ] {
        assert!(s.get(key).is_some(), "summary lacks `{key}`: {s}");
    }
    assert_eq!(s["scenario"], "total-loss");
    assert_eq!(s["method"], "sta");
    assert_eq!(s["steps"], 80_000);
    assert_eq!(
        s["faults"].as_array().unwrap().len(),
        1,
        "faults after --duration-s are dropped"
    );
    for key in [
        "t_s",
        "motor",
        "loss",
        "max_deviation_m",
        "recovery_s",
        "detected_s",
        "isolated_motor",
    ] {
        assert!(
            s["faults"][0].get(key).is_some(),
            "fault report lacks `{key}`"
        );
    }
    for key in ["settle_s", "rms_error_m", "max_error_m"] {
        assert!(s["tracking"].get(key).is_some());
    }
    for key in ["thrust_n_s", "roll_n_m_s", "pitch_n_m_s", "yaw_n_m_s"] {
        assert!(s["effort"][key].as_f64().unwrap() > 0.0);
    }
    // stdout names the run folder; summary.json is the same summary without it.
    let mut s = s;
    assert_eq!(
        s.as_object_mut().unwrap().remove("run_folder"),
        Some(serde_json::Value::String(out.display().to_string()))
    );
    let stored: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(stored, s);
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t_s,x_m,y_m,z_m,"), "{header}");
    assert!(header.contains("w8_cmd_rad_s") && header.contains("eta1"));
    // One row every 10 frames: 8000 rows.
    assert_eq!(lines.count(), 8000);
}

/// Proves that the same scenario gives the same trajectory digest, and that a different
/// method gives a different one (the digest really covers the trajectory).
#[test]
fn same_scenario_twice_gives_the_same_digest() {
    let dir = scratch("digest");
    let run = |method: &str, name: &str| {
        let out = dir.join(name);
        octo_json(&[
            "sim",
            "-s",
            scenario("motor-noise").to_str().unwrap(),
            "--json",
            "--duration-s",
            "210",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ])["trajectory_digest"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let a = run("sta", "a");
    assert_eq!(a.len(), 64);
    assert_eq!(a, run("sta", "b"));
    assert_ne!(a, run("pid", "c"));
}

/// Proves that a malformed scenario is refused with exit code 2, an error naming the field
/// and the problem, and that nothing is started (no run folder appears).
#[test]
fn a_malformed_scenario_names_the_field_and_starts_nothing() {
    let dir = scratch("malformed");
    let cases = [
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 1.0\nmotor = 9\nloss = 1.0\n",
            "faults[0].motor",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 1.0\nmotor = 2\nloss = 2.0\n",
            "faults[0].loss",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\nmass_kg = 3.0\n[trajectory]\nkind = \"helix\"\n",
            "unknown field `mass_kg`",
        ),
        (
            "name = \"x\"\nduration_s = \"long\"\n[trajectory]\nkind = \"helix\"\n",
            "duration_s",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[world]\nprofile = \"realistic\"\n[world.sensors]\nposition_sigma_m = 1e308\n",
            "world.sensors.position_sigma_m",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[world.wind]\nspeed = 3.0\n",
            "unknown field `speed`",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = [5.0, 1.0]\nmotor = 1\nloss = 1.0\n",
            "faults[0].t_s",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 1.0\nmotor = \"all\"\nloss = 1.0\n",
            "\"all\"",
        ),
        (
            "name = \"x\"\nduration_s = 10.0\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 1.0\nmotor = 1\nmode = \"prop-loss\"\nloss = 0.5\n",
            "faults[0].loss",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out_dir = dir.join(format!("run{i}"));
        let out = octo(&[
            "sim",
            "-s",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {stderr}");
        assert!(
            stderr.contains(expected),
            "case {i}: `{expected}` not in: {stderr}"
        );
        assert!(!out_dir.exists(), "case {i}: a run folder was created");
    }
    let missing = octo(&["sim", "-s", dir.join("nope.toml").to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("nope.toml"));
    let bad_method = octo(&[
        "sim",
        "-s",
        scenario("fault-free").to_str().unwrap(),
        "--method",
        "lqr",
    ]);
    assert_eq!(bad_method.status.code(), Some(2));
}

/// Runs `octo args` with stdin, stdout and stderr on a pseudo-terminal (Python's `pty`, from
/// the standard library); everything the terminal showed.
fn octo_on_a_terminal(args: &[&str]) -> String {
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg("import pty, sys; sys.exit(pty.spawn(sys.argv[1:]) >> 8)")
        .arg(octo_tests::bin("octo"))
        .args(args)
        .output()
        .expect("python3 can be started");
    assert!(out.status.success(), "octo {args:?} on a terminal failed");
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// Proves the live progress line: drawn on a terminal (time flown against the duration, the
/// rate, the error, the motors declared), never when stderr is a pipe (scripts, CI, these
/// tests) and not with `--quiet` — and the summary on stdout is the same either way.
#[test]
fn the_progress_line_is_drawn_on_a_terminal_only() {
    let dir = scratch("progress");
    let f = scenario("fault-free");
    let f = f.to_str().unwrap();
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let (pipe, tty, quiet) = (out("pipe"), out("tty"), out("quiet"));
    let common = [
        "sim",
        "-s",
        f,
        "--duration-s",
        "20",
        "--log",
        "none",
        "--out",
    ];
    let piped = octo(&[&common[..], &[pipe.as_str()]].concat());
    assert!(piped.status.success());
    let stderr = String::from_utf8_lossy(&piped.stderr);
    assert!(
        !stderr.contains("/ 20.0 s"),
        "a progress line on a pipe: {stderr}"
    );
    let shown = octo_on_a_terminal(&[&common[..], &[tty.as_str()]].concat());
    assert!(
        shown.contains("t 0.0 / 20.0 s · ") && shown.contains("declared none"),
        "no progress line on the terminal: {shown}"
    );
    assert!(shown.contains("trajectory digest"), "{shown}");
    let hushed = octo_on_a_terminal(&[&common[..], &[quiet.as_str(), "--quiet"]].concat());
    assert!(
        !hushed.contains("/ 20.0 s"),
        "--quiet drew a line: {hushed}"
    );
    let digest = |dir: &str| {
        let s = std::fs::read_to_string(format!("{dir}/summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        v["trajectory_digest"].as_str().unwrap().to_string()
    };
    assert_eq!(digest(&pipe), digest(&tty), "the line changed the flight");
    assert_eq!(digest(&pipe), digest(&quiet));
}

/// Proves that an `--out` folder holding files is refused (exit 2, nothing flown, the files
/// untouched), and that `--force` replaces the earlier run's files and keeps the user's own.
#[test]
fn an_out_folder_with_files_is_refused_unless_forced() {
    let dir = scratch("out-exists");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "earlier").unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let scenario = scenario("fault-free");
    let (scenario, out_arg) = (scenario.to_str().unwrap(), out.to_str().unwrap());
    let args = |force: bool| {
        let mut a = vec![
            "sim",
            "-s",
            scenario,
            "--duration-s",
            "2",
            "--log",
            "none",
            "--out",
            out_arg,
        ];
        if force {
            a.push("--force");
        }
        a
    };
    let refused = octo(&args(false));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--out")
            && stderr.contains("already exists")
            && stderr.contains("notes.txt, summary.json"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "earlier"
    );
    let forced = octo(&args(true));
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["steps"], 2000);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

/// Proves that a negative number given to a flag reaches the check that names the field
/// (exit 2, nothing written) instead of a parse error about an unexpected argument.
#[test]
fn negative_numbers_are_refused_naming_the_field() {
    let dir = scratch("negative");
    let fault_free = scenario("fault-free");
    let fault_free = fault_free.to_str().unwrap();
    let out = dir.join("run");
    let out = out.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["sim", "-s", fault_free, "--duration-s", "-5", "--out", out],
            "duration_s",
        ),
        (
            vec!["run", "-s", fault_free, "--duration-s", "-5", "--out", out],
            "duration_s",
        ),
        (
            vec!["compare", "--duration-s", "-5", "--out", out],
            "duration_s",
        ),
        (
            vec![
                "campaign",
                "--scenario",
                fault_free,
                "--method",
                "sta",
                "--flights",
                "1",
                "--duration-s",
                "-5",
                "--out",
                out,
            ],
            "duration_s",
        ),
        (vec!["inject", "--motor", "2", "--loss", "-1"], "0..=1"),
        (
            vec!["inject", "--motor", "2", "--loss", "1", "--at-s", "-2"],
            "--at-s must be >= 0",
        ),
        (
            vec!["calibrate-fdd", "--factor", "-1", "--out", out],
            "--factor",
        ),
    ] {
        let o = octo(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected) && !stderr.contains("unexpected argument"),
            "{args:?}: `{expected}` not in: {stderr}"
        );
        assert!(!dir.join("run").exists(), "{args:?} wrote {out}");
    }
}

/// Proves the shipped files are found from a working directory outside the repository: the
/// stored allocation table is checked and the paper's scenarios load (`octo compare` then
/// refuses only the bad duration).
#[test]
fn shipped_files_are_found_from_another_working_directory() {
    let elsewhere = scratch("elsewhere");
    let run = |args: &[&str]| {
        std::process::Command::new(octo_tests::bin("octo"))
            .args(args)
            .current_dir(&elsewhere)
            .output()
            .expect("octo can be started")
    };
    let check = run(&["alloc-table", "--check"]);
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(String::from_utf8_lossy(&check.stdout).contains("is current"));
    let compare = run(&["compare", "--duration-s", "0"]);
    let stderr = String::from_utf8_lossy(&compare.stderr);
    assert_eq!(compare.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("duration_s") && !stderr.contains("cannot read"),
        "{stderr}"
    );
    assert!(!elsewhere.join("runs").exists(), "nothing was written");
}

/// Proves `octo calibrate-fdd` leaves the shipped files alone unless told: with no output
/// flag it writes the thresholds and the report into a fresh folder under runs/ of the working
/// directory (here outside the repository, whose scenarios it still finds); an `--out` that
/// holds files is refused before anything is flown; `--out` with `--write-shipped` conflict.
/// One calibration world and one held-out world, `hybrid` only, one ROC factor.
#[test]
fn calibration_writes_its_own_folder_unless_asked_to_replace_the_shipped_files() {
    let root = octo_tests::workspace_root();
    let shipped = [
        root.join("services/fdd/calibration.toml"),
        root.join("docs/fdd-calibration.md"),
    ];
    let before: Vec<Vec<u8>> = shipped.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let elsewhere = scratch("calibrate-elsewhere");
    let run = |args: &[&str]| {
        std::process::Command::new(octo_tests::bin("octo"))
            .arg("calibrate-fdd")
            .args(args)
            .current_dir(&elsewhere)
            .output()
            .expect("octo can be started")
    };
    let small = [
        "--flights",
        "1",
        "--holdout-flights",
        "1",
        "--method",
        "hybrid",
        "--roc",
        "1.5",
    ];
    let out = run(&small);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let folders: Vec<_> = std::fs::read_dir(elsewhere.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(folders.len(), 1, "{folders:?}");
    let toml = std::fs::read_to_string(folders[0].join("calibration.toml")).unwrap();
    assert!(toml.contains("threshold_rad"), "{toml}");
    assert!(folders[0].join("fdd-calibration.md").is_file());
    let after: Vec<Vec<u8>> = shipped.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert_eq!(before, after, "the shipped files were not touched");
    // The same folder again: refused, nothing flown.
    let again = run(&[&small[..], &["--out", folders[0].to_str().unwrap()]].concat());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("not empty"), "{stderr}");
    let both = run(&["--out", "x", "--write-shipped"]);
    assert_eq!(both.status.code(), Some(2));
    assert!(!elsewhere.join("x").exists());
}

/// Proves every `octo sim` leaves a picture: figure.svg in the run folder, named on the
/// summary's last line; `octo plot` draws the same bytes again from the folder's files;
/// `--figure none` and `--log none` draw none, and `octo plot` on a folder without a time
/// series is bad input naming the file.
#[test]
fn a_run_leaves_its_figure_and_octo_plot_draws_it_again() {
    let dir = scratch("figure");
    let total_loss = scenario("total-loss");
    let sim = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let mut args = vec![
            "sim",
            "-s",
            total_loss.to_str().unwrap(),
            "-m",
            "hybrid",
            "--duration-s",
            "60",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = octo(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (out, String::from_utf8_lossy(&o.stdout).into_owned())
    };
    let (a, text) = sim("a", &["--log", "summary"]);
    let figure = a.join("figure.svg");
    assert_eq!(
        text.lines().last().unwrap(),
        format!("run folder {} · figure {}", a.display(), figure.display())
    );
    let drawn = std::fs::read(&figure).unwrap();
    assert!(drawn.starts_with(b"<svg"));
    let svg = String::from_utf8_lossy(&drawn);
    assert!(
        svg.contains("total-loss — hybrid") && svg.contains("residual"),
        "the FDD panel is there"
    );
    std::fs::remove_file(&figure).unwrap();
    let plot = octo(&["plot", a.to_str().unwrap()]);
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert_eq!(
        std::fs::read(&figure).unwrap(),
        drawn,
        "the same figure from the files"
    );
    let (b, text) = sim("b", &["--figure", "none"]);
    assert!(!b.join("figure.svg").exists());
    assert_eq!(
        text.lines().last().unwrap(),
        format!("run folder {}", b.display())
    );
    let (c, _) = sim("c", &["--log", "none"]);
    assert!(!c.join("figure.svg").exists());
    let plot = octo(&["plot", c.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&plot.stderr);
    assert_eq!(plot.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("timeseries.csv"), "{stderr}");
}

/// Proves a scenario's `[controller]` and `[fdd]` keys are flown and recorded: with a lower
/// position gain and doubled FDD thresholds the trajectory differs from the shipped settings,
/// the summary's `settings` holds the keys as given, `--print-config` shows them among the
/// shipped values (and writes nothing); a key the stage does not have, a value of the wrong
/// type or a non-finite number is refused (exit 2) naming the section and the key.
#[test]
fn stage_settings_of_the_scenario_are_flown_recorded_and_checked() {
    let dir = scratch("stage-settings");
    let base = "name = \"settings\"\nduration_s = 30.0\nmethod = \"hybrid\"\n[trajectory]\nkind = \"helix\"\n[[faults]]\nt_s = 15.0\nmotor = 3\nloss = 1.0\n";
    let set = "[controller.position]\nkp = 4.0\n[fdd]\nthreshold_rad = [0.04, 0.04, 0.013]\n";
    let shipped = dir.join("shipped.toml");
    let tuned = dir.join("tuned.toml");
    std::fs::write(&shipped, base).unwrap();
    std::fs::write(&tuned, format!("{base}{set}")).unwrap();
    let fly = |file: &std::path::Path, name: &str| {
        octo_json(&[
            "sim",
            "-s",
            file.to_str().unwrap(),
            "--json",
            "--log",
            "none",
            "--out",
            dir.join(name).to_str().unwrap(),
        ])
    };
    let a = fly(&shipped, "a");
    let b = fly(&tuned, "b");
    assert!(
        a.get("settings").is_none(),
        "shipped settings: none recorded"
    );
    assert_ne!(a["trajectory_digest"], b["trajectory_digest"]);
    assert_eq!(b["settings"]["controller"]["position"]["kp"], 4.0);
    assert_eq!(b["settings"]["fdd"]["threshold_rad"][0], 0.04);
    let detected = |s: &serde_json::Value| s["faults"][0]["detected_s"].as_f64().unwrap();
    assert!(
        detected(&b) >= detected(&a),
        "higher thresholds detect no earlier: {} against {}",
        detected(&b),
        detected(&a)
    );
    let printed_dir = dir.join("printed");
    let printed = octo(&[
        "sim",
        "-s",
        tuned.to_str().unwrap(),
        "--print-config",
        "--out",
        printed_dir.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&printed.stdout);
    assert!(
        printed.status.success(),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    let resolved: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(
        resolved["controller"]["position"]["kp"].as_float(),
        Some(4.0)
    );
    assert_eq!(
        resolved["controller"]["position"]["kd"].as_float(),
        Some(4.5),
        "shipped kd"
    );
    assert_eq!(resolved["fdd"]["threshold_rad"][1].as_float(), Some(0.04));
    assert!(
        !printed_dir.exists(),
        "--print-config flies and writes nothing"
    );
    for (text, needles) in [
        (
            "[controller.position]\nkpp = 4.0\n",
            ["[controller]", "kpp"],
        ),
        (
            "[fdd]\npersistence_frames = \"ten\"\n",
            ["[fdd]", "persistence_frames"],
        ),
        (
            "[controller.position]\nkp = nan\n",
            ["[controller]", "position.kp"],
        ),
    ] {
        let file = dir.join("bad.toml");
        std::fs::write(&file, format!("{base}{text}")).unwrap();
        let out_dir = dir.join("bad-run");
        let o = octo(&[
            "sim",
            "-s",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {stderr}");
        assert!(
            needles.iter().all(|n| stderr.contains(n)),
            "{text}: {stderr}"
        );
        assert!(!out_dir.exists(), "{text}: nothing is written");
    }
}
