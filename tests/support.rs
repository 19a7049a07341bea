//! Shared helpers of the end-to-end tests: build the binaries once, find them, make scratch
//! folders, run `octo`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The folder holding the release binaries, built once per test process with
/// `cargo build --release --bins` (a no-op when they are up to date).
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
        let status = Command::new(cargo)
            .args(["build", "--release", "--bins", "--quiet"])
            .current_dir(workspace_root())
            .status()
            .expect("cargo build can be started");
        assert!(status.success(), "cargo build --release --bins failed");
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace_root().join("target"));
        target.join("release")
    })
}

/// Path of a built binary.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(p.exists(), "{} was not built", p.display());
    p
}

/// A fresh scratch folder under the target directory (kept for inspection after a failure).
pub fn scratch(name: &str) -> PathBuf {
    let dir = workspace_root()
        .join("target")
        .join("test-scratch")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder can be created");
    dir
}

/// Path of a shipped scenario.
pub fn scenario(name: &str) -> PathBuf {
    workspace_root()
        .join("launch")
        .join("scenarios")
        .join(format!("{name}.toml"))
}

/// Runs `octo` with `args`.
pub fn octo(args: &[&str]) -> Output {
    Command::new(bin("octo"))
        .args(args)
        .output()
        .expect("octo can be started")
}

/// Runs `octo` and parses its stdout as JSON; panics with stderr when it fails.
pub fn octo_json(args: &[&str]) -> serde_json::Value {
    let out = octo(args);
    assert!(
        out.status.success(),
        "octo {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// Process ids of the running processes whose command line holds `binary` and `arg`.
pub fn pids_of(binary: &str, arg: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return pids;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let parts: Vec<String> = cmdline
            .split(|b| *b == 0)
            .map(|p| String::from_utf8_lossy(p).to_string())
            .collect();
        if parts.first().is_some_and(|p| p.ends_with(binary)) && parts.iter().any(|p| p == arg) {
            pids.push(pid);
        }
    }
    pids
}

/// Waits (without a time bound on success, giving up after a minute) until the service's
/// log in `run_dir` says `started`.
pub fn wait_until_started(run_dir: &Path, service: &str) {
    let log = run_dir.join("logs").join(format!("{service}.jsonl"));
    for _ in 0..6000 {
        if std::fs::read_to_string(&log).is_ok_and(|t| t.contains("started")) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    panic!("{service} never started (see {})", log.display());
}

/// Serialises the tests of one binary that fly real-time runs: each run is five processes on a
/// two-core machine, and several at once would turn the machine's load into the subject.
pub fn one_run_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Nothing of the run's namespace (read from its run.json) is left in /dev/shm or on disk.
pub fn assert_namespace_gone(run_dir: &Path) {
    let spec = octo_runtime::spec::RunSpec::load(run_dir).expect("run.json");
    let left = octo_runtime::bus::namespace_leftovers(&spec.namespace);
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Writes `toml` as a scenario into `dir` and flies it with `octo run --mode realtime --json`
/// into `dir/run`; returns the summary and the run folder. Panics with stderr on failure.
pub fn run_realtime_scenario(dir: &Path, toml: &str) -> (serde_json::Value, PathBuf) {
    let file = dir.join("scenario.toml");
    std::fs::write(&file, toml).expect("scenario written");
    let out = dir.join("run");
    let output = Command::new(bin("octo"))
        .args([
            "run",
            "-s",
            file.to_str().expect("UTF-8 path"),
            "--mode",
            "realtime",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("octo can be started");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    (
        serde_json::from_slice(&output.stdout).expect("summary JSON"),
        out,
    )
}

/// Starts `octo run -s SCENARIO ARGS… --out OUT` in the background: stdout piped (the summary,
/// with `--json`), stderr discarded. The caller waits for it.
pub fn spawn_run(scenario: &Path, args: &[&str], out: &Path) -> std::process::Child {
    Command::new(bin("octo"))
        .arg("run")
        .arg("-s")
        .arg(scenario)
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("octo run started")
}

/// Writes a hover scenario at 5 m of `duration_s` into `dir` as `<file>.toml`, with `extra`
/// TOML appended (e.g. `[[faults]]`), and returns its path.
pub fn hover_scenario(dir: &Path, file: &str, duration_s: f64, extra: &str) -> PathBuf {
    let file = dir.join(format!("{file}.toml"));
    let toml = format!(
        "name = \"hover\"\nduration_s = {duration_s:?}\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n{extra}"
    );
    std::fs::write(&file, toml).expect("scenario written");
    file
}

/// A fresh folder to serve as one test's `XDG_RUNTIME_DIR` (`/tmp/ot<pid>-<tag>`, mode 0755,
/// so another user may enter it but not the namespace root 0700 inside): its namespace root
/// `<dir>/octoftc` keeps the test's runs apart from every other run. Short on purpose: a root
/// longer than `octo_runtime::runs_root::ROOT_PATH_MAX` would not be used.
pub fn runtime_dir(tag: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = PathBuf::from(format!("/tmp/ot{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("runtime dir can be created");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    assert_eq!(
        octo_runtime::runs_root::root_for(Some(dir.as_os_str()), 0),
        dir.join("octoftc"),
        "the test's XDG_RUNTIME_DIR is too long to be used"
    );
    dir
}

/// Runs `octo` with `args` and `XDG_RUNTIME_DIR=xdg`.
pub fn octo_in(xdg: &Path, args: &[&str]) -> Output {
    Command::new(bin("octo"))
        .args(args)
        .env("XDG_RUNTIME_DIR", xdg)
        .output()
        .expect("octo can be started")
}

/// A property test's case count: `PROPTEST_CASES` when set (`launch/fuzz.sh` sets it for
/// long runs), else `default`.
pub fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The property tests' configuration: `cases` cases; a failure is reported with its minimal
/// input and nothing is written into the tree (no failure-persistence files).
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Off)),
        ..proptest::test_runner::Config::default()
    }
}

/// `f` applied to every item on two threads (item i on thread i mod 2), the results in the
/// order of the threads' shares (thread 0's items, then thread 1's): for flying many
/// independent in-process flights on this 2-core machine.
pub fn map_on_two_threads<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    std::thread::scope(|scope| {
        let f = &f;
        let workers: Vec<_> = (0..2usize)
            .map(|w| {
                scope.spawn(move || {
                    items
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| i % 2 == w)
                        .map(|(_, item)| f(item))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|h| h.join().expect("a worker panicked"))
            .collect()
    })
}
