//! `octo alloc-table`: regenerates the offline allocation table, or checks the stored one.

use std::path::PathBuf;

use super::{CliError, OrCli};

/// Arguments of `octo alloc-table`.
#[derive(Debug, clap::Args)]
pub struct AllocTableArgs {
    /// File to write (default: the repository's
    /// services/allocator/data/allocation-table.json).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Do not write: exit 1 if the file differs from a fresh build.
    #[arg(long)]
    pub check: bool,
}

/// Builds the table for the reference vehicle; writes it, or with `--check` compares it with
/// the stored file (differs: exit 1; unreadable: exit 2).
pub fn run_alloc_table(args: AllocTableArgs) -> Result<(), CliError> {
    let table = octo_allocator::table::AllocationTable::build(
        &octo_model::params::VehicleParams::default(),
    );
    let text = table.to_file_text();
    let controllable = table.entries.iter().filter(|e| e.controllable).count();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::paths::shipped("services/allocator/data/allocation-table.json"));
    let path = out.display();
    if args.check {
        let stored = std::fs::read_to_string(&out).or_bad_input(format!("cannot read {path}"))?;
        if stored != text {
            return Err(CliError::failure(format!(
                "{path} differs from a fresh build; run `octo alloc-table`"
            )));
        }
        println!("{path} is current ({controllable} of 256 subsets controllable)");
        return Ok(());
    }
    std::fs::write(&out, text).or_failure(format!("cannot write {path}"))?;
    println!("wrote {path} ({controllable} of 256 subsets controllable)");
    Ok(())
}
