//! Clean-up of dead runs: the namespaces under the namespace root whose run is over without
//! having removed them (its supervisor was killed, or died), found and removed — what
//! `octo clean` does, and every run at its start ([`crate::run()`]).
//!
//! A run's folder is taken for dead ([`verdict`], a pure function of what was observed) when
//! none of its iceoryx2 nodes is alive (their owners' file locks are released) and either its
//! discovery record names a supervisor that is gone (or whose node is dead, its pid reused),
//! or it has no readable record and has not changed for [`STARTUP_GRACE`]. Anything else is
//! left alone: a live run is never touched. A dead run's nodes are cleaned by iceoryx2
//! ([`reap_dead_nodes`]), then its /dev/shm segments (by prefix) and its folder are removed.

use std::path::{Path, PathBuf};
use std::time::Duration;

use octo_runtime::bus::{
    NodeEntry, NodeLiveness, list_nodes, namespace_leftovers, reap_dead_nodes, remove_namespace,
};
use octo_runtime::spec::Namespace;
use serde::Serialize;

use crate::discovery::{LiveRun, read_record};

/// How long a run folder without a readable discovery record (a run being set up: its record
/// is written once its supervisor's node exists) is left alone after its last change.
pub const STARTUP_GRACE: Duration = Duration::from_secs(30);

/// What is known of one run folder.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Evidence<'a> {
    /// Its discovery record, when readable.
    pub record: Option<&'a LiveRun>,
    /// The record's supervisor process exists.
    pub supervisor_alive: bool,
    /// Its iceoryx2 nodes (None: they could not be listed).
    pub nodes: Option<&'a [NodeEntry]>,
    /// Time since the folder last changed.
    pub age: Duration,
}

/// Whether a run folder is dead, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Dead: to be removed.
    Dead(String),
    /// Live (or not known to be dead): left alone.
    Live(String),
}

/// The verdict on a run folder (see the module doc).
pub(crate) fn verdict(e: &Evidence) -> Verdict {
    let Some(nodes) = e.nodes else {
        return Verdict::Live("its nodes cannot be listed".to_string());
    };
    let young = e.age < STARTUP_GRACE;
    for n in nodes {
        let who = match n.pid {
            Some(pid) => format!("{} (pid {pid})", n.name),
            None => n.name.clone(),
        };
        match n.liveness {
            NodeLiveness::Alive => return Verdict::Live(format!("node {who} is alive")),
            NodeLiveness::Inaccessible => {
                return Verdict::Live("a node's state cannot be read".to_string());
            }
            NodeLiveness::Undefined if young => {
                return Verdict::Live("a node is being created or removed".to_string());
            }
            NodeLiveness::Dead | NodeLiveness::Undefined => {}
        }
    }
    match e.record {
        Some(r) if !e.supervisor_alive => Verdict::Dead(format!(
            "its supervisor (pid {}) is gone and no node is alive",
            r.supervisor_pid
        )),
        Some(r)
            if nodes.iter().any(|n| {
                n.name == "octo-supervisor"
                    && n.liveness == NodeLiveness::Dead
                    && n.pid.is_none_or(|p| p == r.supervisor_pid)
            }) =>
        {
            Verdict::Dead(format!(
                "its supervisor's node is dead (pid {} now belongs to another process)",
                r.supervisor_pid
            ))
        }
        Some(r) => Verdict::Live(format!(
            "its supervisor (pid {}) is running",
            r.supervisor_pid
        )),
        None if young => Verdict::Live("being set up (no discovery record yet)".to_string()),
        None => Verdict::Dead(format!(
            "no discovery record, no live node, unchanged for {} s or more",
            STARTUP_GRACE.as_secs()
        )),
    }
}

/// A dead run found under the root.
#[derive(Debug, Clone, Serialize)]
pub struct DeadRun {
    pub run_id: String,
    /// Its scenario, method and mode, from its discovery record.
    pub scenario: Option<String>,
    pub method: Option<String>,
    pub mode: Option<String>,
    pub supervisor_pid: Option<u32>,
    /// Why it is taken for dead.
    pub reason: String,
    /// What was removed (with `dry_run`: what would be): /dev/shm segments, then its folder.
    pub removed: Vec<String>,
    /// What is still there after the removal (empty when it worked).
    pub left: Vec<String>,
    /// Why the removal failed, when it did.
    pub error: Option<String>,
}

/// A folder under the root that was left alone.
#[derive(Debug, Clone, Serialize)]
pub struct KeptRun {
    /// The folder's name (the run id, for a run).
    pub name: String,
    /// Why it was left alone.
    pub reason: String,
}

/// What a clean-up found and did.
#[derive(Debug, Clone, Serialize)]
pub struct CleanReport {
    /// The namespace root searched.
    pub root: PathBuf,
    /// Nothing was removed: the report says what would have been.
    pub dry_run: bool,
    /// The dead runs, removed unless `dry_run`.
    pub dead: Vec<DeadRun>,
    /// What was left alone, with why (live runs first of all).
    pub kept: Vec<KeptRun>,
}

impl CleanReport {
    /// True when every dead run was removed completely.
    pub fn is_complete(&self) -> bool {
        self.dead
            .iter()
            .all(|d| d.left.is_empty() && d.error.is_none())
    }

    /// Logs the removals at info, what could not be removed as a warning (the start of a
    /// run's clean-up).
    pub fn log(&self) {
        for d in &self.dead {
            tracing::info!(run = %d.run_id, removed = d.removed.len(), reason = %d.reason,
                "removed the namespace of a dead run");
            if !d.left.is_empty() || d.error.is_some() {
                tracing::warn!(run = %d.run_id, left = ?d.left, error = ?d.error,
                    "could not remove all of a dead run's namespace");
            }
        }
    }
}

/// Finds the dead runs under the namespace `root` and, unless `dry_run`, removes them.
/// `root` must have been checked ([`octo_runtime::runs_root`]).
pub fn clean_dead_runs(root: &Path, dry_run: bool) -> CleanReport {
    let mut report = CleanReport {
        root: root.to_path_buf(),
        dry_run,
        dead: Vec::new(),
        kept: Vec::new(),
    };
    let mut entries: Vec<(String, PathBuf)> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| (e.file_name().to_string_lossy().to_string(), e.path()))
        .collect();
    entries.sort();
    for (name, path) in entries {
        let is_dir = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
        if !is_dir || !Namespace::is_run_id(&name) {
            report.kept.push(KeptRun {
                name,
                reason: "not a run's namespace folder".to_string(),
            });
            continue;
        }
        let namespace = Namespace::for_run(root, &name);
        match judge(&path, &namespace) {
            (Verdict::Live(reason), _) => report.kept.push(KeptRun { name, reason }),
            (Verdict::Dead(reason), record) => {
                report
                    .dead
                    .push(remove(name, &namespace, reason, record, dry_run));
            }
        }
    }
    report
}

/// The verdict on the run folder `path` of `namespace`, with its record.
fn judge(path: &Path, namespace: &Namespace) -> (Verdict, Option<LiveRun>) {
    let record = read_record(path);
    let nodes = list_nodes(namespace).ok();
    let age = std::fs::metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .unwrap_or_default();
    let evidence = Evidence {
        record: record.as_ref(),
        supervisor_alive: record.as_ref().is_some_and(LiveRun::is_alive),
        nodes: nodes.as_deref(),
        age,
    };
    (verdict(&evidence), record)
}

/// Removes the dead run `run_id` (unless `dry_run`) and says what went.
fn remove(
    run_id: String,
    namespace: &Namespace,
    reason: String,
    record: Option<LiveRun>,
    dry_run: bool,
) -> DeadRun {
    let before = namespace_leftovers(namespace);
    let mut error = None;
    let mut left = Vec::new();
    if !dry_run {
        // iceoryx2's own clean-up of the dead nodes first (their ports, services and
        // segments), then whatever remains of the namespace.
        let _ = reap_dead_nodes(namespace);
        if let Err(e) = remove_namespace(namespace) {
            error = Some(e.to_string());
        }
        left = namespace_leftovers(namespace);
    }
    DeadRun {
        run_id,
        scenario: record.as_ref().map(|r| r.scenario.clone()),
        method: record.as_ref().map(|r| r.method.clone()),
        mode: record.as_ref().map(|r| r.mode.clone()),
        supervisor_pid: record.as_ref().map(|r| r.supervisor_pid),
        reason,
        removed: before.into_iter().filter(|f| !left.contains(f)).collect(),
        left,
        error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> LiveRun {
        serde_json::from_str(
            r#"{"run_id":"42-0000abcd","run_dir":"/r","namespace":{"root_path":"/n/42-0000abcd","prefix":"o42_0000abcd_"},
               "scenario":"hover","method":"sta","mode":"realtime","supervisor_pid":42}"#,
        )
        .unwrap()
    }

    fn node(name: &str, pid: u32, liveness: NodeLiveness) -> NodeEntry {
        NodeEntry {
            name: name.to_string(),
            pid: Some(pid),
            liveness,
        }
    }

    fn judged(
        record: Option<&LiveRun>,
        supervisor_alive: bool,
        nodes: &[NodeEntry],
        age_s: u64,
    ) -> Verdict {
        verdict(&Evidence {
            record,
            supervisor_alive,
            nodes: Some(nodes),
            age: Duration::from_secs(age_s),
        })
    }

    fn is_dead(v: &Verdict) -> bool {
        matches!(v, Verdict::Dead(_))
    }

    /// Proves a run whose supervisor is gone and whose nodes are all dead (or gone) is dead,
    /// at any age, and the reason names the supervisor's pid.
    #[test]
    fn a_run_without_its_supervisor_and_without_live_nodes_is_dead() {
        let r = record();
        let dead = [
            node("octo-supervisor", 42, NodeLiveness::Dead),
            node("octo-plant", 43, NodeLiveness::Dead),
        ];
        let v = judged(Some(&r), false, &dead, 0);
        assert_eq!(
            v,
            Verdict::Dead("its supervisor (pid 42) is gone and no node is alive".into())
        );
        assert!(is_dead(&judged(Some(&r), false, &[], 0)));
    }

    /// Proves a live node, an unreadable node, a node list that cannot be read, or a
    /// supervisor still running keeps a run, whatever else is seen.
    #[test]
    fn any_sign_of_life_keeps_a_run() {
        let r = record();
        let plant_alive = [
            node("octo-supervisor", 42, NodeLiveness::Dead),
            node("octo-plant", 43, NodeLiveness::Alive),
        ];
        assert_eq!(
            judged(Some(&r), false, &plant_alive, 1000),
            Verdict::Live("node octo-plant (pid 43) is alive".into())
        );
        let unreadable = [node("?", 1, NodeLiveness::Inaccessible)];
        assert!(!is_dead(&judged(Some(&r), false, &unreadable, 1000)));
        assert!(!is_dead(&judged(Some(&r), true, &[], 1000)));
        let unlisted = verdict(&Evidence {
            record: Some(&r),
            supervisor_alive: false,
            nodes: None,
            age: Duration::from_secs(1000),
        });
        assert!(!is_dead(&unlisted));
    }

    /// Proves a supervisor pid taken by another process does not keep a run whose supervisor
    /// node is dead.
    #[test]
    fn a_reused_supervisor_pid_does_not_keep_a_dead_run() {
        let r = record();
        let dead = [node("octo-supervisor", 42, NodeLiveness::Dead)];
        assert!(is_dead(&judged(Some(&r), true, &dead, 0)));
    }

    /// Proves a folder without a record (a run being set up) and a half-made node are left
    /// alone for the grace period, and taken for dead after it.
    #[test]
    fn a_run_being_set_up_is_left_alone_for_the_grace_period() {
        let young = STARTUP_GRACE.as_secs() - 1;
        let old = STARTUP_GRACE.as_secs();
        assert!(!is_dead(&judged(None, false, &[], young)));
        assert!(is_dead(&judged(None, false, &[], old)));
        let r = record();
        let half = [node("?", 0, NodeLiveness::Undefined)];
        assert!(!is_dead(&judged(Some(&r), false, &half, young)));
        assert!(is_dead(&judged(Some(&r), false, &half, old)));
    }
}
