//! The private namespace root: the one folder under which every run of this user keeps its
//! iceoryx2 namespace (one sub-folder per run, see [`crate::spec::Namespace`]).
//!
//! - [`runs_root`] says where it is: `$XDG_RUNTIME_DIR/octoftc` when `XDG_RUNTIME_DIR` is set,
//!   non-empty, absolute, UTF-8 and short enough for iceoryx2's unix sockets
//!   ([`ROOT_PATH_MAX`]); otherwise `/tmp/octoftc-<uid>`.
//! - [`prepare`] creates it (mode 0700) or checks the one that exists; [`existing`] only checks
//!   (tools that look for runs never create it).
//! - [`check`] is the rule, a pure function of the folder's metadata: refused when it is a
//!   symbolic link, not a directory, owned by another uid, or open to group or others
//!   ([`RunsRootError`] names the path, the problem and the fix).
//!
//! So another local user can neither pre-create the folder (or a symlink in its place) for
//! our runs to follow, nor enter it to find, attach to or inject into a run.

use std::ffi::OsStr;
use std::fs::Metadata;
use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _};
use std::path::{Path, PathBuf};

use crate::sys;

/// The root's folder name inside `XDG_RUNTIME_DIR`, and the stem of the fallback in /tmp.
pub const ROOT_NAME: &str = "octoftc";

/// Longest path of a unix socket (`sun_path` holds 108 bytes with the terminating NUL).
pub const SOCKET_PATH_MAX: usize = 107;

/// Longest run id made by [`crate::spec::Namespace::fresh`]: `<pid>-<8 hex digits>`, the pid
/// at most 7 digits (Linux's `pid_max` is at most 2^22).
pub const RUN_ID_MAX: usize = 7 + 1 + 8;

/// Longest iceoryx2 prefix of a run: `o<run id>_` ([`crate::spec::Namespace::for_run`]).
pub const PREFIX_MAX: usize = RUN_ID_MAX + 2;

/// Digits of the longest iceoryx2 unique id (a `u128` in decimal), part of each socket's name.
const UNIQUE_ID_DIGITS_MAX: usize = 39;

/// Longest root for which the longest socket iceoryx2 makes in a run's namespace,
/// `<root>/<run id>/<prefix><unique id>.event`, still fits [`SOCKET_PATH_MAX`]: 26 bytes.
pub const ROOT_PATH_MAX: usize =
    SOCKET_PATH_MAX - (1 + RUN_ID_MAX + 1 + PREFIX_MAX + UNIQUE_ID_DIGITS_MAX + ".event".len());

/// The namespace root of this process's user: see the module doc.
pub fn runs_root() -> PathBuf {
    root_for(
        std::env::var_os("XDG_RUNTIME_DIR").as_deref(),
        sys::current_uid(),
    )
}

/// The namespace root for the value of `XDG_RUNTIME_DIR` (if any) and the user `uid`.
pub fn root_for(xdg_runtime_dir: Option<&OsStr>, uid: u32) -> PathBuf {
    xdg_runtime_dir
        .map(Path::new)
        .filter(|d| d.is_absolute())
        .map(|d| d.join(ROOT_NAME))
        .filter(|root| root.to_str().is_some_and(|s| s.len() <= ROOT_PATH_MAX))
        .unwrap_or_else(|| PathBuf::from(format!("/tmp/{ROOT_NAME}-{uid}")))
}

/// What [`check`] needs of the root folder, from its `symlink_metadata` (never followed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RootFacts {
    /// It is a symbolic link.
    pub is_symlink: bool,
    /// It is a directory.
    pub is_dir: bool,
    /// Its owner's uid.
    pub owner: u32,
    /// Its mode (file type and permission bits, as `st_mode`).
    pub mode: u32,
}

impl RootFacts {
    /// The facts of `meta` (from [`std::fs::symlink_metadata`]).
    pub fn of(meta: &Metadata) -> Self {
        Self {
            is_symlink: meta.file_type().is_symlink(),
            is_dir: meta.is_dir(),
            owner: meta.uid(),
            mode: meta.mode(),
        }
    }
}

/// Why the namespace root cannot be used. Each message names the folder, the problem and the
/// fix; the command line maps every one to exit code 2 (nothing was started).
#[derive(Debug, thiserror::Error)]
pub enum RunsRootError {
    #[error(
        "the namespace root {path} is a symbolic link{target}; octoftc does not follow it (another user could point it anywhere): remove it (`rm {path}`) and try again, or set XDG_RUNTIME_DIR to a private folder"
    )]
    Symlink { path: String, target: String },
    #[error("the namespace root {path} is not a directory: remove it (`rm {path}`) and try again")]
    NotADirectory { path: String },
    #[error(
        "the namespace root {path} is owned by uid {owner}, not by you (uid {uid}): another user may have made it to reach your runs; remove it (as root: `rm -r {path}`) and try again, or set XDG_RUNTIME_DIR to a private folder"
    )]
    ForeignOwner { path: String, owner: u32, uid: u32 },
    #[error(
        "the namespace root {path} has mode {mode:04o}: group or others may enter it and reach your runs; make it private (`chmod 700 {path}`) and try again"
    )]
    Accessible { path: String, mode: u32 },
    #[error(
        "cannot create the namespace root {path} (XDG_RUNTIME_DIR must name an existing folder of yours, or be unset)"
    )]
    Create {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot inspect the namespace root {path}")]
    Inspect {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Accepts the root `path` with `facts` for the user `uid`: a directory (not a symbolic link)
/// owned by `uid` with no permission bit for group or others.
pub fn check(path: &Path, facts: &RootFacts, uid: u32) -> Result<(), RunsRootError> {
    let shown = path.display().to_string();
    if facts.is_symlink {
        let target = std::fs::read_link(path)
            .map(|t| format!(" (to {})", t.display()))
            .unwrap_or_default();
        return Err(RunsRootError::Symlink {
            path: shown,
            target,
        });
    }
    if !facts.is_dir {
        return Err(RunsRootError::NotADirectory { path: shown });
    }
    if facts.owner != uid {
        return Err(RunsRootError::ForeignOwner {
            path: shown,
            owner: facts.owner,
            uid,
        });
    }
    if facts.mode & 0o077 != 0 {
        return Err(RunsRootError::Accessible {
            path: shown,
            mode: facts.mode & 0o7777,
        });
    }
    Ok(())
}

/// Checks the existing folder `path`.
fn check_at(path: &Path) -> Result<(), RunsRootError> {
    let meta = std::fs::symlink_metadata(path).map_err(|source| RunsRootError::Inspect {
        path: path.display().to_string(),
        source,
    })?;
    check(path, &RootFacts::of(&meta), sys::current_uid())
}

/// The namespace root, created with mode 0700 when absent and checked ([`check`]) either way.
/// What `octo run` and the supervisor call before they make a namespace.
pub fn prepare() -> Result<PathBuf, RunsRootError> {
    let path = runs_root();
    match std::fs::DirBuilder::new().mode(0o700).create(&path) {
        Ok(()) => {}
        // Made by an earlier run, by a run starting now — or by someone else: checked below.
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(source) => {
            return Err(RunsRootError::Create {
                path: path.display().to_string(),
                source,
            });
        }
    }
    check_at(&path)?;
    Ok(path)
}

/// The namespace root if it exists (checked), `None` if it does not. What tools that look
/// for runs call (`octo monitor`, `octo inject`, `octo clean`): they never create it.
pub fn existing() -> Result<Option<PathBuf>, RunsRootError> {
    let path = runs_root();
    match std::fs::symlink_metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        _ => check_at(&path).map(|()| Some(path)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DIR: u32 = 0o040_000;

    fn dir(owner: u32, perms: u32) -> RootFacts {
        RootFacts {
            is_symlink: false,
            is_dir: true,
            owner,
            mode: DIR | perms,
        }
    }

    /// Proves the root is `$XDG_RUNTIME_DIR/octoftc` only for a usable value (set, absolute,
    /// short enough), else `/tmp/octoftc-<uid>`.
    #[test]
    fn the_root_is_in_xdg_runtime_dir_when_usable_else_in_tmp_per_uid() {
        let xdg = |s: &str| root_for(Some(OsStr::new(s)), 1000);
        assert_eq!(xdg("/run/user/1000"), Path::new("/run/user/1000/octoftc"));
        assert_eq!(xdg(""), Path::new("/tmp/octoftc-1000"));
        assert_eq!(xdg("run/user/1000"), Path::new("/tmp/octoftc-1000"));
        assert_eq!(
            xdg("/a/very/long/runtime/directory/of/some/user"),
            Path::new("/tmp/octoftc-1000")
        );
        assert_eq!(root_for(None, 0), Path::new("/tmp/octoftc-0"));
    }

    /// Proves the longest socket path of a run stays within the unix limit for the longest
    /// root taken from XDG_RUNTIME_DIR and for the fallback of the largest uid.
    #[test]
    fn the_longest_socket_path_fits_for_every_root_chosen() {
        assert_eq!(ROOT_PATH_MAX, 26);
        let longest_xdg = format!("/{}", "x".repeat(ROOT_PATH_MAX - 1 - 1 - ROOT_NAME.len()));
        let roots = [
            root_for(Some(OsStr::new(&longest_xdg)), 0),
            root_for(None, u32::MAX),
        ];
        assert!(roots[0].starts_with(&longest_xdg), "{:?}", roots[0]);
        for root in roots {
            let (id, ns) = crate::spec::Namespace::fresh(&root);
            assert!(id.len() <= RUN_ID_MAX && ns.prefix.len() <= PREFIX_MAX);
            let worst = format!(
                "{}/{}/{}{}.event",
                root.display(),
                "1".repeat(RUN_ID_MAX),
                "o".repeat(PREFIX_MAX),
                u128::MAX
            );
            assert!(worst.len() <= SOCKET_PATH_MAX, "{worst} ({})", worst.len());
        }
    }

    /// Proves a private directory of ours is accepted and each unsafe root is refused with a
    /// message naming the path and the problem.
    #[test]
    fn only_a_private_directory_of_ours_is_accepted() {
        let p = Path::new("/tmp/octoftc-1000");
        assert!(check(p, &dir(1000, 0o700), 1000).is_ok());
        assert!(check(p, &dir(1000, 0o500), 1000).is_ok());
        let refused = |facts: RootFacts| check(p, &facts, 1000).unwrap_err().to_string();
        let link = refused(RootFacts {
            is_symlink: true,
            is_dir: false,
            owner: 1000,
            mode: 0o120_777,
        });
        assert!(
            link.contains("/tmp/octoftc-1000 is a symbolic link"),
            "{link}"
        );
        let foreign = refused(dir(65534, 0o700));
        assert!(
            foreign.contains("/tmp/octoftc-1000 is owned by uid 65534, not by you (uid 1000)"),
            "{foreign}"
        );
        for perms in [0o750, 0o705, 0o755, 0o777, 0o710, 0o701] {
            let open = refused(dir(1000, perms));
            assert!(
                open.contains(&format!("has mode {perms:04o}"))
                    && open.contains("chmod 700 /tmp/octoftc-1000"),
                "{open}"
            );
        }
        let file = refused(RootFacts {
            is_symlink: false,
            is_dir: false,
            owner: 1000,
            mode: 0o100_600,
        });
        assert!(file.contains("is not a directory"), "{file}");
    }
}
