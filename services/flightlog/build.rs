//! Records which build wrote a flight log: the git commit the workspace was built from
//! (`OCTO_BUILD_COMMIT`, "unknown" outside a git checkout). `octo replay` refuses a log written
//! by another build.

use std::path::Path;
use std::process::Command;

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=OCTO_BUILD_COMMIT={commit}");
    // Rebuild when the checkout moves to another commit: watch HEAD, the branch's ref and the
    // packed refs where git keeps them (`.git` may be a file, in a worktree), and only those
    // that exist — cargo reruns a script on every build while a watched path is missing.
    println!("cargo:rerun-if-changed=build.rs");
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    if let Some(reference) = git(&["symbolic-ref", "-q", "HEAD"]) {
        watched.push(reference);
    }
    for name in watched {
        if let Some(path) = git(&["rev-parse", "--path-format=absolute", "--git-path", &name])
            && Path::new(&path).exists()
        {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}

/// What `git ARGS` prints, trimmed; None when it fails or prints nothing.
fn git(args: &[&str]) -> Option<String> {
    Command::new("git")
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}
