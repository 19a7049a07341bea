//! `octo clean`: removes the namespaces of dead runs under this user's namespace root (see
//! [`octo_supervisor::clean`]) and says what it removed.

use octo_supervisor::{CleanReport, clean_dead_runs};

use super::{CliError, OrCli};

/// Arguments of `octo clean`.
#[derive(Debug, clap::Args)]
pub struct CleanArgs {
    /// Only list what would be removed; remove nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the report as JSON (root, dry_run, dead runs with what was removed and what is
    /// left, folders kept with why) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Finds and removes the dead runs; an unsafe root is bad input (exit 2), a dead run that
/// could not be removed completely a failure (exit 1, after the report).
pub fn run_clean(args: CleanArgs) -> Result<(), CliError> {
    let root = octo_runtime::runs_root::existing().or_bad_input("")?;
    let report = match root {
        Some(root) => clean_dead_runs(&root, args.dry_run),
        None => CleanReport {
            root: octo_runtime::runs_root::runs_root(),
            dry_run: args.dry_run,
            dead: Vec::new(),
            kept: Vec::new(),
        },
    };
    if args.json {
        let json = serde_json::to_string_pretty(&report).or_failure("cannot render the report")?;
        println!("{json}");
    } else {
        print!("{}", render(&report));
    }
    if report.is_complete() {
        Ok(())
    } else {
        Err(CliError::failure(
            "some files of dead runs could not be removed (listed above)",
        ))
    }
}

/// The report as text: one paragraph per dead run, then what was kept.
fn render(report: &CleanReport) -> String {
    let mut text = String::new();
    let root = report.root.display();
    let verb = if report.dry_run {
        "would remove"
    } else {
        "removed"
    };
    for d in &report.dead {
        let what = match (&d.scenario, &d.method, &d.mode) {
            (Some(s), Some(m), Some(mode)) => format!(" ({s} {m} {mode})"),
            _ => String::new(),
        };
        text += &format!(
            "{verb} dead run {}{what}: {}; {} file(s)\n",
            d.run_id,
            d.reason,
            d.removed.len()
        );
        for f in &d.removed {
            text += &format!("  {f}\n");
        }
        for f in &d.left {
            text += &format!("  NOT REMOVED {f}\n");
        }
        if let Some(e) = &d.error {
            text += &format!("  error: {e}\n");
        }
    }
    if report.dead.is_empty() {
        text += &format!("no dead run under {root}\n");
    }
    for k in &report.kept {
        text += &format!("kept {}: {}\n", k.name, k.reason);
    }
    text
}
