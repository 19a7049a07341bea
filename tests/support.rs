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
