//! The documentation's examples run: every command of a fenced block marked ```` ```sh runnable ````
//! in README.md and docs/*.md is run, in the order written, and must exit 0 — so an example
//! that a change breaks fails the tests.
//!
//! Each block runs in a scratch folder of its own that links `launch/` and `target/` of the
//! repository (so the commands read as written: `target/release/octo`, `launch/scenarios/…`,
//! and `octo` alone through `PATH`) and takes what they write: `runs/…`, `summary.json`, and
//! any `/tmp/…` path (moved under the folder). Only the cost is shortened: a flight is 2 s
//! (`--duration-s 2`, given or added to `octo sim`, `run`, `compare`, `campaign` and
//! `launch/run.sh`), a campaign or calibration flies 1 world per scenario (`--flights 1`,
//! `--holdout-flights 1`). A runnable block may not hold a placeholder (`RUN_DIR`) or run
//! anything in the background: marking one so is itself a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

use octo_tests::{bin, one_run_at_a_time, scratch, workspace_root};

/// A command of a runnable block: where it is written, and its text (continuation lines
/// joined, the trailing comment removed).
#[derive(Debug, Clone, PartialEq)]
struct DocCommand {
    file: String,
    line: usize,
    text: String,
}

/// The runnable blocks of `text` (a Markdown page named `file`), each as its commands.
fn runnable_blocks(file: &str, text: &str) -> Vec<Vec<DocCommand>> {
    let mut blocks = Vec::new();
    let mut current: Option<Vec<DocCommand>> = None;
    let mut pending: Option<DocCommand> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim_end();
        if line.starts_with("```") {
            match current.take() {
                Some(block) => blocks.push(block),
                None if line == "```sh runnable" => current = Some(Vec::new()),
                None => {}
            }
            continue;
        }
        let Some(block) = current.as_mut() else {
            continue;
        };
        // A comment starts at ` #` (the pages' commands quote no `#`).
        let code = line.split(" #").next().unwrap_or("").trim_end();
        let (code, continues) = match code.strip_suffix('\\') {
            Some(c) => (c.trim_end(), true),
            None => (code, false),
        };
        let cmd = pending.get_or_insert_with(|| DocCommand {
            file: file.to_string(),
            line: i + 1,
            text: String::new(),
        });
        if !code.trim().is_empty() {
            if !cmd.text.is_empty() {
                cmd.text.push(' ');
            }
            cmd.text.push_str(code.trim());
        }
        if !continues && let Some(c) = pending.take().filter(|c| !c.text.is_empty()) {
            block.push(c);
        }
    }
    blocks
}

/// The subcommands whose flights `--duration-s` shortens.
fn flies(words: &[String]) -> bool {
    let octo = words
        .first()
        .is_some_and(|w| w == "octo" || w.ends_with("/octo"));
    let sub = words.get(1).map(String::as_str);
    let campaign_fly = sub == Some("campaign")
        && !matches!(words.get(2).map(String::as_str), Some("merge" | "report"));
    (octo && (matches!(sub, Some("sim" | "run" | "compare")) || campaign_fly))
        || words.first().is_some_and(|w| w == "launch/run.sh")
}

/// The command as run: durations 2 s, one world per scenario, `/tmp/…` under `dir`.
fn shortened(text: &str, dir: &Path) -> String {
    let mut words: Vec<String> = text.split_whitespace().map(str::to_string).collect();
    let mut i = 0;
    while i < words.len() {
        let w = words[i].clone();
        match w.as_str() {
            "--duration-s" | "--flights" | "--holdout-flights" if i + 1 < words.len() => {
                words[i + 1] = if w == "--duration-s" { "2" } else { "1" }.to_string();
                i += 1;
            }
            _ if w.starts_with("/tmp/") => {
                words[i] = dir.join(w.trim_start_matches('/')).display().to_string();
            }
            _ => {}
        }
        i += 1;
    }
    let has = |flag: &str| words.iter().any(|w| w == flag);
    let redirect = words.iter().position(|w| w == ">").unwrap_or(words.len());
    let mut added = Vec::new();
    if flies(&words) && !has("--duration-s") {
        added.extend(["--duration-s", "2"]);
    }
    if words.get(1).is_some_and(|w| w == "calibrate-fdd") {
        if !has("--flights") {
            added.extend(["--flights", "1"]);
        }
        if !has("--holdout-flights") {
            added.extend(["--holdout-flights", "1"]);
        }
    }
    if words.get(1).is_some_and(|w| w == "campaign") && flies(&words) && !has("--flights") {
        added.extend(["--flights", "1"]);
    }
    words.splice(redirect..redirect, added.into_iter().map(str::to_string));
    words.join(" ")
}

/// Every runnable block of the README and of docs/*.md.
fn all_runnable_blocks() -> Vec<Vec<DocCommand>> {
    let root = workspace_root();
    let mut pages = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
        .iter()
        .flat_map(|p| {
            let name = p.strip_prefix(&root).unwrap().display().to_string();
            runnable_blocks(&name, &std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

/// Proves the block reader and the shortening on a page written here: blocks not marked
/// runnable are left out, continuation lines are joined, comments dropped, durations and
/// flight counts shortened (given or added), `/tmp/` paths moved, a redirection kept last.
#[test]
fn runnable_blocks_are_read_and_shortened_as_documented() {
    let page = "text\n```sh\nnot run\n```\n```sh runnable\nocto sim -s a.toml   # one\nocto campaign -s b.toml \\\n  --method sta --flights 100 --out runs/x\n\nocto calibrate-fdd --out /tmp/cal\nocto sim -s c.toml --json > s.json\n```\n";
    let blocks = runnable_blocks("page.md", page);
    assert_eq!(blocks.len(), 1);
    let texts: Vec<&str> = blocks[0].iter().map(|c| c.text.as_str()).collect();
    assert_eq!(
        texts,
        [
            "octo sim -s a.toml",
            "octo campaign -s b.toml --method sta --flights 100 --out runs/x",
            "octo calibrate-fdd --out /tmp/cal",
            "octo sim -s c.toml --json > s.json",
        ]
    );
    assert_eq!(blocks[0][1].line, 7);
    let dir = Path::new("/scratch");
    let short: Vec<String> = texts.iter().map(|t| shortened(t, dir)).collect();
    assert_eq!(short[0], "octo sim -s a.toml --duration-s 2");
    assert_eq!(
        short[1],
        "octo campaign -s b.toml --method sta --flights 1 --out runs/x --duration-s 2"
    );
    assert_eq!(
        short[2],
        "octo calibrate-fdd --out /scratch/tmp/cal --flights 1 --holdout-flights 1"
    );
    assert_eq!(
        short[3],
        "octo sim -s c.toml --json --duration-s 2 > s.json"
    );
    assert_eq!(
        shortened("launch/run.sh --realtime --duration-s 400", dir),
        "launch/run.sh --realtime --duration-s 2"
    );
}

/// Proves every command of every runnable block of the README and docs/ runs and exits 0.
#[test]
fn every_runnable_command_of_the_docs_runs() {
    let _serial = one_run_at_a_time();
    let root = workspace_root();
    let octo = bin("octo");
    let bin_dir = octo.parent().unwrap().to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let blocks = all_runnable_blocks();
    let commands: usize = blocks.iter().map(Vec::len).sum();
    // The pages hold at least this many (14 when this test was written): a reader that
    // found none would pass vacuously.
    assert!(commands >= 12, "only {commands} runnable commands found");
    let base = scratch("docs-commands");
    for (k, block) in blocks.iter().enumerate() {
        let dir = base.join(format!("block-{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        for link in ["launch", "target"] {
            std::os::unix::fs::symlink(root.join(link), dir.join(link)).unwrap();
        }
        for cmd in block {
            let placeholder = cmd
                .text
                .split_whitespace()
                .any(|w| w.len() >= 3 && w.chars().all(|c| c.is_ascii_uppercase() || c == '_'));
            assert!(
                !placeholder && !cmd.text.trim_end().ends_with('&'),
                "{}:{}: a runnable block holds a placeholder or a background job: {}",
                cmd.file,
                cmd.line,
                cmd.text
            );
            let run = shortened(&cmd.text, &dir);
            let out = Command::new("bash")
                .args(["-c", &format!("set -o pipefail; {run}")])
                .current_dir(&dir)
                .env("PATH", &path)
                .env_remove("NO_COLOR")
                .output()
                .expect("bash can be started");
            assert!(
                out.status.success(),
                "{}:{}: `{}` (run as `{run}`) exited {:?}:\n{}",
                cmd.file,
                cmd.line,
                cmd.text,
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}
