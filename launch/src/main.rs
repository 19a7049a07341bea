//! `octo`: sets up logging, parses the command line, hands over to [`octo::cli::run`].

use clap::Parser;
use tracing_subscriber::EnvFilter;

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(octo_runtime::logging::stderr_colour())
        .init();
    let cli = octo::cli::Cli::parse();
    std::process::exit(octo::cli::run(cli));
}
