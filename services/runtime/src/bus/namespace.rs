//! The run's iceoryx2 namespace: its config (own root path and prefix), dead-node cleanup and
//! removal of everything it left.

use std::path::Path as StdPath;

use iceoryx2::prelude::*;

use super::BusError;
use crate::spec::Namespace;

/// The iceoryx2 config of a namespace.
pub fn config(ns: &Namespace) -> Result<Config, BusError> {
    let err = |problem: &str, source: Option<SemanticStringError>| BusError::Namespace {
        root: ns.root_path.display().to_string(),
        prefix: ns.prefix.clone(),
        problem: problem.to_string(),
        source,
    };
    let mut cfg = Config::default();
    let root = ns
        .root_path
        .to_str()
        .ok_or_else(|| err("the root path is not UTF-8", None))?;
    cfg.global.set_root_path(
        &Path::new(root.as_bytes())
            .map_err(|e| err("the root path is not a valid path", Some(e)))?,
    );
    cfg.global.prefix = FileName::new(ns.prefix.as_bytes())
        .map_err(|e| err("the prefix is not a valid file name", Some(e)))?;
    Ok(cfg)
}

/// The names of the namespace's nodes whose process is gone (iceoryx2 sees the dead owner's
/// file lock released), after removing what they left in shared memory.
pub fn reap_dead_nodes(ns: &Namespace) -> Result<Vec<String>, BusError> {
    use iceoryx2::node::NodeView;
    let cfg = config(ns)?;
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            let name = view
                .details()
                .as_ref()
                .map_or_else(|| "?".to_string(), |d| d.name().to_string());
            let _ = view.try_remove_stale_resources();
            dead.push(name);
        }
        CallbackProgression::Continue
    });
    Ok(dead)
}

/// The state of one iceoryx2 node of a namespace, as its owner's file lock shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NodeLiveness {
    /// Its process holds the lock: alive.
    Alive,
    /// The lock is released but the node's files are there: its process died.
    Dead,
    /// This process may not look (another user's node).
    Inaccessible,
    /// Half made or half removed (a process starting or stopping, or damaged files).
    Undefined,
}

/// One node of a namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntry {
    /// The node's name (`octo-supervisor`, `octo-plant`, …; `?` when its details are unreadable).
    pub name: String,
    /// Its owner's process id, when known.
    pub pid: Option<u32>,
    pub liveness: NodeLiveness,
}

/// Every node of the namespace `ns` and its state. Touches nothing.
pub fn list_nodes(ns: &Namespace) -> Result<Vec<NodeEntry>, BusError> {
    use iceoryx2::node::NodeView;
    let cfg = config(ns)?;
    let mut nodes = Vec::new();
    let entry = |details: &Option<iceoryx2::node::NodeDetails>, liveness| NodeEntry {
        name: details
            .as_ref()
            .map_or_else(|| "?".to_string(), |d| d.name().to_string()),
        pid: details
            .as_ref()
            .and_then(|d| u32::try_from(d.process_id().value()).ok()),
        liveness,
    };
    Node::<ipc::Service>::list(&cfg, |state| {
        nodes.push(match &state {
            NodeState::Alive(view) => entry(view.details(), NodeLiveness::Alive),
            NodeState::Dead(view) => entry(view.details(), NodeLiveness::Dead),
            NodeState::Inaccessible(_) => entry(&None, NodeLiveness::Inaccessible),
            NodeState::Undefined(_) => entry(&None, NodeLiveness::Undefined),
        });
        CallbackProgression::Continue
    })
    .map_err(|source| BusError::ListNodes {
        root: ns.root_path.display().to_string(),
        source,
    })?;
    Ok(nodes)
}

/// Removes every file of a namespace: its /dev/shm segments (by prefix) and its root folder.
/// Call only when no process of the run is left. What another process removes at the same time
/// (two clean-ups of one dead run) is no error.
pub fn remove_namespace(ns: &Namespace) -> std::io::Result<usize> {
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&ns.prefix)
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    if StdPath::new(&ns.root_path).exists() {
        match std::fs::remove_dir_all(&ns.root_path) {
            Ok(()) => removed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    Ok(removed)
}

/// What is left of a namespace: /dev/shm entries with its prefix and its root folder.
pub fn namespace_leftovers(ns: &Namespace) -> Vec<String> {
    let mut left = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with(&ns.prefix) {
                left.push(format!("/dev/shm/{name}"));
            }
        }
    }
    if StdPath::new(&ns.root_path).exists() {
        left.push(ns.root_path.display().to_string());
    }
    left
}
