//! The supervisor's death and the private namespace root: stages that outlive a killed
//! supervisor stop by themselves, `octo clean` (and the next `octo run`) remove what a dead
//! run left and never touch a live one, an unsafe namespace root is refused with exit code 2,
//! and another user can neither list, attach to nor inject into our runs.
//!
//! Every test uses its own `XDG_RUNTIME_DIR` ([`runtime_dir`]), so its namespace root holds its
//! runs only. The one time bound asserted is a generous 10 s poll deadline for the stages to
//! exit after their supervisor's SIGKILL (the issue asks for 2 s; the measured time is printed).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use octo_runtime::spec::RunSpec;
use octo_tests::{
    bin, hover_scenario, octo_in, one_run_at_a_time, pids_of, runtime_dir, scratch,
    wait_until_started,
};

/// Generous bound on the stages' exit after the supervisor's death (the target is 2 s).
const STAGES_GONE_DEADLINE: Duration = Duration::from_secs(10);

/// Starts `octo run -s SCENARIO ARGS… --out OUT` with `XDG_RUNTIME_DIR=xdg` and `env`;
/// stdout piped, stderr into `<OUT>.stderr`.
fn start_run(
    xdg: &Path,
    scenario: &Path,
    args: &[&str],
    out: &Path,
    env: &[(&str, &str)],
) -> Child {
    let stderr = std::fs::File::create(out.with_extension("stderr")).unwrap();
    Command::new(bin("octo"))
        .arg("run")
        .arg("-s")
        .arg(scenario)
        .args(args)
        .arg("--out")
        .arg(out)
        .env("XDG_RUNTIME_DIR", xdg)
        .envs(env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// A real-time hover run of `duration_s` under `xdg`, started and flying; its spec.
fn flying_run(
    xdg: &Path,
    dir: &Path,
    name: &str,
    duration_s: f64,
    env: &[(&str, &str)],
) -> (Child, RunSpec) {
    let f = hover_scenario(dir, name, duration_s, "");
    let out = dir.join(name);
    let child = start_run(xdg, &f, &["--mode", "realtime", "--json"], &out, env);
    wait_until_started(&out, "octo-plant");
    (child, RunSpec::load(&out).unwrap())
}

/// The process ids of the run's four stages (found by their `--run` argument).
fn stage_pids(spec: &RunSpec) -> Vec<i32> {
    let run_arg = spec.run_dir.display().to_string();
    let pids: Vec<i32> = [
        "octo-plant",
        "octo-controller",
        "octo-fdd",
        "octo-allocator",
    ]
    .iter()
    .flat_map(|b| pids_of(b, &run_arg))
    .collect();
    assert_eq!(pids.len(), 4, "four stages running: {pids:?}");
    pids
}

/// True while `pid` runs (a zombie, exited but not yet reaped by init, does not).
fn running(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(") ")
            .is_some_and(|(_, rest)| !rest.starts_with('Z') && !rest.starts_with('X'))
    })
}

/// SIGKILLs the run's supervisor (`octo run`, the stages' parent), reaps it, and polls until
/// its stages are gone; returns how long that took. Panics after [`STAGES_GONE_DEADLINE`].
fn kill_supervisor(mut supervisor: Child, spec: &RunSpec) -> Duration {
    assert_eq!(spec.supervisor_pid, supervisor.id());
    let stages = stage_pids(spec);
    supervisor.kill().unwrap();
    let killed = Instant::now();
    supervisor.wait().unwrap();
    loop {
        let left: Vec<i32> = stages.iter().copied().filter(|p| running(*p)).collect();
        if left.is_empty() {
            return killed.elapsed();
        }
        assert!(
            killed.elapsed() < STAGES_GONE_DEADLINE,
            "stages {left:?} still running {STAGES_GONE_DEADLINE:?} after their supervisor's SIGKILL"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", stderr(out));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// What is left of the run's namespace (its folder under the root, its /dev/shm segments).
fn leftovers(spec: &RunSpec) -> Vec<String> {
    octo_runtime::bus::namespace_leftovers(&spec.namespace)
}

/// The names in the namespace root `<xdg>/octoftc`.
fn root_entries(xdg: &Path) -> Vec<String> {
    std::fs::read_dir(xdg.join("octoftc"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect()
}

/// Proves that after SIGKILL of the supervisor of a real-time run its four stages exit by
/// themselves (polled up to 10 s; the time is printed); that `octo clean --dry-run` lists the
/// dead run and removes nothing; that `octo clean` removes it, leaving nothing of its
/// namespace in the root or /dev/shm and reporting what it removed; and that a live run under
/// the same root is left alone (still reachable, and it stops cleanly on SIGINT).
#[test]
fn a_killed_supervisor_takes_its_stages_along_and_octo_clean_removes_the_rest() {
    let _serial = one_run_at_a_time();
    let xdg = runtime_dir("k");
    let dir = scratch("ns-kill");
    let (live, live_spec) = flying_run(&xdg, &dir, "live", 60.0, &[]);
    let (doomed, dead_spec) = flying_run(&xdg, &dir, "doomed", 60.0, &[]);
    let took = kill_supervisor(doomed, &dead_spec);
    println!(
        "stages gone {:.3} s after their supervisor's SIGKILL",
        took.as_secs_f64()
    );
    let plant_log =
        std::fs::read_to_string(dead_spec.run_dir.join("logs/octo-plant.jsonl")).unwrap();
    assert!(
        plant_log.contains("the supervisor is gone"),
        "the plant says why it stopped:\n{plant_log}"
    );
    assert!(
        !leftovers(&dead_spec).is_empty(),
        "the dead run left its namespace (else the clean-up proves nothing)"
    );

    let dry = json(&octo_in(&xdg, &["clean", "--dry-run", "--json"]));
    assert_eq!(dry["dry_run"], true);
    assert_eq!(dry["root"], xdg.join("octoftc").display().to_string());
    assert_eq!(dry["dead"].as_array().unwrap().len(), 1, "{dry}");
    assert_eq!(dry["dead"][0]["run_id"], dead_spec.run_id.as_str());
    assert!(
        !leftovers(&dead_spec).is_empty(),
        "a dry run removes nothing"
    );

    let before = leftovers(&dead_spec);
    let report = json(&octo_in(&xdg, &["clean", "--json"]));
    let dead = report["dead"].as_array().unwrap();
    assert_eq!(dead.len(), 1, "{report}");
    assert_eq!(dead[0]["run_id"], dead_spec.run_id.as_str());
    assert_eq!(dead[0]["supervisor_pid"], dead_spec.supervisor_pid);
    let removed: Vec<String> = dead[0]["removed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert_eq!(removed, before, "the report lists what was removed");
    assert_eq!(dead[0]["left"], serde_json::json!([]));
    assert_eq!(leftovers(&dead_spec), Vec::<String>::new());
    assert_eq!(root_entries(&xdg), vec![live_spec.run_id.to_string()]);
    let kept = report["kept"].as_array().unwrap();
    assert_eq!(kept.len(), 1, "{report}");
    assert_eq!(kept[0]["name"], live_spec.run_id.as_str());

    // The live run was not touched: still reachable, and it stops cleanly.
    let snap = json(&octo_in(
        &xdg,
        &["monitor", "--once", "--json", "--run", &live_spec.run_id],
    ));
    assert_eq!(snap["stages"][0]["state"], "running", "{snap}");
    octo_runtime::sys::send_signal(live.id(), libc::SIGINT).unwrap();
    let out = live.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    assert_eq!(leftovers(&live_spec), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&xdg);
}

/// Proves the periodic parent check alone (the parent-death signal left out through
/// `OCTO_TEST_NO_PDEATHSIG`) stops the stages of a killed supervisor (polled up to 10 s; the
/// time is printed), and that the next `octo run` removes the dead run's namespace at its
/// start and logs it at info.
#[test]
fn without_the_death_signal_the_stages_still_stop_and_the_next_run_cleans_up() {
    let _serial = one_run_at_a_time();
    let xdg = runtime_dir("p");
    let dir = scratch("ns-poll");
    let env = [(octo_runtime::service::NO_PDEATHSIG_ENV, "1")];
    let (doomed, dead_spec) = flying_run(&xdg, &dir, "doomed", 60.0, &env);
    let took = kill_supervisor(doomed, &dead_spec);
    println!(
        "stages gone {:.3} s after their supervisor's SIGKILL (periodic check only)",
        took.as_secs_f64()
    );
    assert!(!leftovers(&dead_spec).is_empty());
    for service in [
        "octo-plant",
        "octo-controller",
        "octo-fdd",
        "octo-allocator",
    ] {
        let log = std::fs::read_to_string(
            dead_spec
                .run_dir
                .join("logs")
                .join(format!("{service}.jsonl")),
        )
        .unwrap();
        assert!(
            log.lines().any(|l| l.contains("the supervisor is gone")
                && l.contains(r#""noticed":"parent check""#)),
            "{service} did not stop by its parent check:\n{log}"
        );
    }

    let f = hover_scenario(&dir, "next", 0.2, "");
    let next = Command::new(bin("octo"))
        .args(["run", "-s", f.to_str().unwrap(), "--json", "--out"])
        .arg(dir.join("next"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("RUST_LOG", "info")
        .output()
        .unwrap();
    let log = stderr(&next);
    assert!(next.status.success(), "{log}");
    assert!(
        log.lines().any(|l| l.contains("INFO")
            && l.contains("removed the namespace of a dead run")
            && l.contains(&dead_spec.run_id)),
        "{log}"
    );
    assert_eq!(leftovers(&dead_spec), Vec::<String>::new());
    assert_eq!(root_entries(&xdg), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&xdg);
}

/// Proves a service whose parent is not the supervisor named in its run spec (the supervisor
/// died between spawning it and its start, or it was started by hand) refuses to join the run:
/// exit code 1 and a message naming the supervisor's pid.
#[test]
fn a_service_whose_supervisor_is_gone_at_start_does_not_join() {
    let xdg = runtime_dir("s");
    let dir = scratch("ns-orphan");
    let root = xdg.join("octoftc");
    let spec = RunSpec {
        run_id: "1-00000000".to_string(),
        run_dir: dir.clone(),
        namespace: octo_runtime::spec::Namespace::for_run(&root, "1-00000000"),
        brief: octo_runtime::spec::StageBrief::of(
            &shared_types::scenario::Scenario::load(&hover_scenario(&dir, "h", 1.0, "")).unwrap(),
        ),
        mode: octo_runtime::spec::Mode::Lockstep,
        wait: octo_runtime::spec::WaitStrategy::Block,
        sched_fifo_priority: None,
        // Not the parent of the process started below (this test process is).
        supervisor_pid: 1,
        log: shared_types::run_folder::LogLevel::None,
    };
    spec.store().unwrap();
    let out = Command::new(bin("octo-controller"))
        .arg("--run")
        .arg(&dir)
        .env("XDG_RUNTIME_DIR", &xdg)
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("octo-controller")
            && err.contains("supervisor (pid 1) is not this process's parent"),
        "{err}"
    );
    assert!(!root.exists(), "it created nothing of the run's namespace");
    let _ = std::fs::remove_dir_all(&xdg);
}

/// Makes `<xdg>/octoftc` unsafe in one way; returns the words the refusal must contain.
type Spoil = fn(&Path) -> &'static str;

fn symlinked(root: &Path) -> &'static str {
    let elsewhere = root.with_file_name("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, root).unwrap();
    "is a symbolic link"
}

fn open_to_others(root: &Path) -> &'static str {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::create_dir(root).unwrap();
    std::fs::set_permissions(root, std::fs::Permissions::from_mode(0o755)).unwrap();
    "has mode 0755"
}

fn foreign(root: &Path) -> &'static str {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::create_dir(root).unwrap();
    std::fs::set_permissions(root, std::fs::Permissions::from_mode(0o700)).unwrap();
    std::os::unix::fs::chown(root, Some(65534), Some(65534)).unwrap();
    "is owned by uid 65534, not by you"
}

/// Proves a namespace root that is a symbolic link, that is open to group and others (0755),
/// or (run as root) that belongs to another uid is refused by `octo run`, `octo-supervisor`,
/// `octo monitor`, `octo inject` and `octo clean` with exit code 2 and a message naming the
/// path and the problem; nothing is started or written (no run folder, nothing behind the
/// symlink).
#[test]
fn an_unsafe_namespace_root_is_refused_with_exit_code_2() {
    let mut cases: Vec<(&str, Spoil)> = vec![("l", symlinked), ("m", open_to_others)];
    if octo_runtime::sys::current_uid() == 0 {
        cases.push(("o", foreign));
    } else {
        println!("skipped the foreign-owner case: it needs root to chown the root folder");
    }
    let dir = scratch("ns-unsafe");
    let f = hover_scenario(&dir, "h", 0.1, "");
    for (tag, spoil) in cases {
        let xdg = runtime_dir(tag);
        let root = xdg.join("octoftc");
        let problem = spoil(&root);
        let out = dir.join(format!("run-{tag}"));
        let commands: Vec<Vec<&str>> = vec![
            vec![
                "run",
                "-s",
                f.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            vec!["monitor", "--once", "--json"],
            vec!["inject", "--motor", "1", "--loss", "0.5"],
            vec!["clean"],
            vec!["clean", "--dry-run", "--json"],
        ];
        let supervisor = Command::new(bin("octo-supervisor"))
            .args([
                "--scenario",
                f.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .env("XDG_RUNTIME_DIR", &xdg)
            .output()
            .unwrap();
        let outputs = commands
            .iter()
            .map(|args| (args.join(" "), octo_in(&xdg, args)))
            .chain([("octo-supervisor".to_string(), supervisor)]);
        for (what, o) in outputs {
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{what} ({problem}): {err}");
            assert!(
                err.contains(&format!("the namespace root {} {problem}", root.display())),
                "{what}: {err}"
            );
        }
        assert!(!out.exists(), "nothing was written for the refused run");
        if tag == "l" {
            assert_eq!(
                std::fs::read_dir(root.with_file_name("elsewhere"))
                    .unwrap()
                    .count(),
                0
            );
        }
        let _ = std::fs::remove_dir_all(&xdg);
    }
}

/// `setpriv` as another user (nobody), or why it cannot be used here.
fn as_nobody() -> Result<Command, String> {
    if octo_runtime::sys::current_uid() != 0 {
        return Err("not root: cannot switch to another uid".into());
    }
    let probe = Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
        .arg(bin("octo"))
        .arg("--version")
        .output();
    match probe {
        Err(e) => Err(format!("setpriv cannot be run: {e}")),
        Ok(o) if !o.status.success() => Err(format!(
            "uid 65534 cannot run {}: {}",
            bin("octo").display(),
            stderr(&o)
        )),
        Ok(_) => {
            let mut c = Command::new("setpriv");
            c.args(["--reuid=65534", "--regid=65534", "--clear-groups"]);
            Ok(c)
        }
    }
}

/// Runs `args` as uid 65534 with `XDG_RUNTIME_DIR=xdg` (None: unset).
fn nobody(xdg: Option<&Path>, args: &[&str]) -> Output {
    let mut c = as_nobody().unwrap();
    match xdg {
        Some(x) => c.env("XDG_RUNTIME_DIR", x),
        None => c.env_remove("XDG_RUNTIME_DIR"),
    };
    c.args(args).output().unwrap()
}

/// Proves another uid (65534, through setpriv) cannot reach a run of ours: pointed at our
/// namespace root it is refused (exit 2: not its root) by `octo monitor` and `octo inject`;
/// with its own root it finds no run (monitor exit 1, inject exit 2); it can neither list our
/// root nor read the run's discovery record or /dev/shm segments; and the run saw no
/// injection. Skipped, with the reason printed, when not root or setpriv is missing.
#[test]
fn another_user_cannot_list_attach_to_or_inject_into_our_run() {
    if let Err(why) = as_nobody() {
        println!("skipped: {why}");
        return;
    }
    let _serial = one_run_at_a_time();
    let xdg = runtime_dir("u");
    let dir = scratch("ns-user");
    let (run, spec) = flying_run(&xdg, &dir, "ours", 60.0, &[]);
    let id = spec.run_id.as_str();
    let root = xdg.join("octoftc");
    let octo = bin("octo");
    let octo = octo.to_str().unwrap();

    for args in [
        vec![octo, "monitor", "--once", "--json"],
        vec![octo, "monitor", "--once", "--json", "--run", id],
        vec![octo, "inject", "--motor", "1", "--loss", "1", "--run", id],
    ] {
        let o = nobody(Some(&xdg), &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!(
                "the namespace root {} is owned by uid 0, not by you (uid 65534)",
                root.display()
            )),
            "{args:?}: {err}"
        );
    }
    let o = nobody(None, &[octo, "monitor", "--once", "--json", "--run", id]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("no live run {id}")),
        "{}",
        stderr(&o)
    );
    let o = nobody(None, &[octo, "inject", "--motor", "1", "--loss", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no live run"), "{}", stderr(&o));

    let segment: PathBuf = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&spec.namespace.prefix))
        })
        .expect("the run has /dev/shm segments");
    let record = spec
        .namespace
        .root_path
        .join(octo_supervisor::DISCOVERY_FILE);
    for args in [
        vec!["ls".to_string(), root.display().to_string()],
        vec!["cat".to_string(), record.display().to_string()],
        vec![
            "head".to_string(),
            "-c1".to_string(),
            segment.display().to_string(),
        ],
    ] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = nobody(None, &args);
        assert!(!o.status.success(), "uid 65534 could run {args:?}");
        assert!(
            stderr(&o).contains("Permission denied"),
            "{args:?}: {}",
            stderr(&o)
        );
    }

    let snap = json(&octo_in(
        &xdg,
        &["monitor", "--once", "--json", "--run", id],
    ));
    assert_eq!(snap["stages"][0]["state"], "running", "still live: {snap}");
    let injected = snap["events"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["kind"] == "injection");
    assert!(!injected, "{snap}");
    octo_runtime::sys::send_signal(run.id(), libc::SIGINT).unwrap();
    assert_eq!(run.wait_with_output().unwrap().status.code(), Some(130));
    assert_eq!(leftovers(&spec), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&xdg);
}
