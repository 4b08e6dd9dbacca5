//! Argument types of the `dynservo` command (clap derive).

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Visual servoing with dynamic image parameters: align a camera's optical
/// axis with its unknown direction of translation from the focus of
/// expansion or the 2D affine motion parameters.
#[derive(Debug, Parser)]
#[command(name = "dynservo", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the built-in scenarios with a one-line description.
    List,
    /// Run a scenario (built-in name or TOML file) and record it.
    Run(RunArgs),
    /// Check a scenario file without running it.
    Validate {
        /// Built-in scenario name or path to a TOML file.
        scenario: String,
    },
    /// Print a scenario with every default filled in.
    Show {
        /// Built-in scenario name or path to a TOML file.
        scenario: String,
    },
    /// Tell what a recording holds: entity paths, iterations, final angle.
    Inspect {
        /// A `.rrd` file written by `dynservo run`.
        recording: String,
    },
}

/// Arguments of `dynservo run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Built-in scenario name (see `dynservo list`) or path to a TOML file
    /// (default: the built-in `paper-fig10-vel22`).
    #[arg(default_value = crate::scenario::builtin::DEFAULT)]
    pub scenario: String,
    /// Recording to write (default `recordings/<scenario>.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub out: Option<PathBuf>,
    /// Write one CSV row per iteration.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write a JSON summary.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also stream to a Rerun viewer spawned for the purpose.
    #[arg(long)]
    pub spawn: bool,
    /// Print only the one-line summary.
    #[arg(long)]
    pub quiet: bool,
}
