//! Where the shipped files are found (the paper's scenarios, the campaign scenarios, the
//! allocation table, the FDD calibration) when `octo` runs from another working directory:
//! a default path written relative to the repository is looked for in the working directory
//! first, then beside the executable — in each folder above it (a build's `target/release/`
//! sits two below the repository) and in `share/octoftc/` of each (an install prefix:
//! `PREFIX/bin/octo` finds `PREFIX/share/octoftc/launch/scenarios`). A path the user gives is
//! taken as given.

use std::path::{Path, PathBuf};

/// A default path relative to the repository, resolved as the module doc says; when it is
/// found nowhere, `rel` itself (so the error names the path the user would look for).
pub fn shipped(rel: impl AsRef<Path>) -> PathBuf {
    let rel = rel.as_ref();
    if rel.is_absolute() || rel.exists() {
        return rel.to_path_buf();
    }
    std::env::current_exe()
        .ok()
        .and_then(|exe| beside(&exe, rel))
        .unwrap_or_else(|| rel.to_path_buf())
}

/// `rel` in a folder above `exe`, or in `share/octoftc/` of one, the nearest first.
pub fn beside(exe: &Path, rel: &Path) -> Option<PathBuf> {
    exe.ancestors()
        .skip(1)
        .flat_map(|a| [a.join(rel), a.join("share").join("octoftc").join(rel)])
        .find(|p| p.exists())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves a repository found above a build's executable, an install prefix's share
    /// folder, and nothing found.
    #[test]
    fn shipped_files_are_found_above_the_executable_or_in_the_prefix_share() {
        let root = std::env::temp_dir().join(format!("octo-paths-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let repo = root.join("repo");
        std::fs::create_dir_all(repo.join("launch/scenarios")).unwrap();
        std::fs::create_dir_all(repo.join("target/release")).unwrap();
        let rel = Path::new("launch/scenarios");
        assert_eq!(
            beside(&repo.join("target/release/octo"), rel),
            Some(repo.join("launch/scenarios"))
        );
        let prefix = root.join("usr");
        std::fs::create_dir_all(prefix.join("share/octoftc/launch/scenarios")).unwrap();
        std::fs::create_dir_all(prefix.join("bin")).unwrap();
        assert_eq!(
            beside(&prefix.join("bin/octo"), rel),
            Some(prefix.join("share/octoftc/launch/scenarios"))
        );
        assert_eq!(
            beside(&root.join("elsewhere/octo"), Path::new("nope/x")),
            None
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}
