//! Argument types of the `dynservo` command (clap derive).

use crate::motion::Method;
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
    /// Estimate the FOE and the affine motion parameters from two frames.
    ///
    /// Exit status 2 with a message naming the file or flag on bad input:
    /// a frame that cannot be read or decoded, frames smaller than the
    /// estimator's minimum (5×5 pixels with the default derivative cell) or
    /// of different sizes, invalid intrinsics. A numerical outcome on valid
    /// frames is not an error: the report's `status` says `no_texture`,
    /// `ill_conditioned`, `foe_at_infinity`, … (instead of `ok`) and the exit
    /// status is 0.
    Estimate(EstimateArgs),
    /// Render one frame of a robot scenario's camera to an 8-bit gray PNG.
    Render {
        /// Built-in scenario name or path to a TOML file (robot world).
        scenario: String,
        /// PNG file to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
        /// Iteration whose first image is rendered (0: the start pose; at
        /// most the scenario's `control.iterations` − 1).
        #[arg(long, default_value_t = 0)]
        frame: u32,
    },
    /// Draw a run's figure as PNG from its recording or CSV table.
    ///
    /// `--what report` is the report's four panels (Figs. 7–10): translation
    /// U, V, W; rotation A, B; task-function norm; angle. `affine`, `joints`
    /// and `detection` draw the other series (the last two only from a
    /// robot run's `.rrd`). Exit status 2 when the input cannot be read or
    /// lacks the series.
    Plot {
        /// A `.rrd` recording or a `--csv` table written by `dynservo run`.
        input: PathBuf,
        /// PNG file to write.
        #[arg(long, value_name = "FIG.png")]
        out: PathBuf,
        /// Which figure.
        #[arg(long, value_enum, default_value_t = crate::plot::Figure::Report)]
        what: crate::plot::Figure,
        /// Title (default: the input's file name without extension).
        #[arg(long)]
        title: Option<String>,
    },
    /// Run a study: every variant of a sweep file (grid and random axes over
    /// scenario fields) on worker threads, results in Parquet.
    ///
    /// `dynservo sweep basin-robot` runs a built-in sweep (`--list` shows
    /// them) into `sweeps/<name>/`: `results.parquet` (one row per case),
    /// `summary.json`, `report.png` and `comparison.rrd`. `--shard K/N`
    /// runs a disjoint slice for a cluster job array; `sweep merge DIR`
    /// joins the shards. A killed sweep is completed with `--resume`.
    /// Exit status 2 on a bad sweep file or output directory.
    Sweep(SweepArgs),
    /// Export the real-photograph test set: bundled photographs
    /// warped by known affine and homography motions, at 182×128 and
    /// 320×240, as PNG pairs plus `truth.json`; prints the robust
    /// estimator's accuracy on each pair.
    ///
    /// Exit status 2 when the directory cannot be written.
    Photos {
        /// Directory to write (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// List what a URDF offers the workbench: its chains, actuated, fixed
    /// and held joints, the candidate camera links; with `--scenario-out`,
    /// write a starter robot scenario for the arm.
    ///
    /// Exit status 2 with a message naming the file (and line and column)
    /// on a URDF that cannot be read or is broken, on an unusable camera
    /// link, and on a scenario path that cannot be written.
    Robot(RobotArgs),
    /// Check or rewrite the generated tables of README.md and docs/*.md
    /// (built-in scenarios, sweeps and their results, from the built-ins
    /// and the golden runs under tests/golden).
    ///
    /// Run it at the repository's root. `--check` exits with status 1 and a
    /// diff when a table is stale; `--write` rewrites the stale ones.
    Docs {
        /// Fail with a diff when a generated table is stale.
        #[arg(long, conflicts_with = "write", required_unless_present = "write")]
        check: bool,
        /// Rewrite the stale generated tables.
        #[arg(long)]
        write: bool,
        /// The repository's root.
        #[arg(long, value_name = "DIR", default_value = ".")]
        root: PathBuf,
    },
    /// Time every stage of the pipeline and print a table.
    Bench {
        /// Fewer repetitions (a quick look, noisier figures).
        #[arg(long)]
        quick: bool,
    },
}

/// Arguments of `dynservo estimate`.
#[derive(Debug, clap::Args)]
pub struct EstimateArgs {
    /// First frame (PNG or PGM, gray or colour).
    pub frame1: PathBuf,
    /// Second frame, same size.
    pub frame2: PathBuf,
    /// Horizontal focal length in pixels (with --fy, --cx, --cy).
    #[arg(long, requires_all = ["fy", "cx", "cy"], conflicts_with = "fov")]
    pub fx: Option<f64>,
    /// Vertical focal length in pixels.
    #[arg(long, requires_all = ["fx", "cx", "cy"])]
    pub fy: Option<f64>,
    /// Principal point, horizontal, pixels.
    #[arg(long, requires_all = ["fx", "fy", "cy"])]
    pub cx: Option<f64>,
    /// Principal point, vertical, pixels.
    #[arg(long, requires_all = ["fx", "fy", "cx"])]
    pub cy: Option<f64>,
    /// Horizontal field of view in degrees (principal point at the centre; default 35).
    #[arg(long)]
    pub fov: Option<f64>,
    /// What to estimate: the sign-count FOE, the affine parameters by plain
    /// least squares, or by robust multiresolution estimation.
    #[arg(long, value_enum, default_value_t = Method::Affine)]
    pub method: Method,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `dynservo robot`.
#[derive(Debug, clap::Args)]
pub struct RobotArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// The link that carries the camera (default: the leaf of the longest
    /// chain with at least 6 actuated joints and no gripper joint,
    /// preferring names with `camera`, `tool0`, `flange`, `ee`, `hand`).
    #[arg(long, value_name = "LINK")]
    pub camera_link: Option<String>,
    /// Write a starter robot scenario for the arm (Eq. 22, affine
    /// estimator, discrete control, a reachable `[robot.start]`).
    #[arg(long, value_name = "FILE.toml")]
    pub scenario_out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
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

/// Arguments of `dynservo sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// `merge` or `report` on an output directory.
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// Built-in sweep name (see `--list`) or path to a sweep TOML file.
    pub sweep: Option<String>,
    /// List the built-in sweeps.
    #[arg(long)]
    pub list: bool,
    /// Worker threads, 1 … 1024 (default: every core).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Run only shard K of N (1-based): cases with index mod N = K − 1.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Output directory (default `sweeps/<name>`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run only the cases missing from the output directory.
    #[arg(long)]
    pub resume: bool,
    /// Keep an `.rrd` of every case that did not converge (`DIR/failures/`).
    #[arg(long)]
    pub record_failures: bool,
    /// No progress output, no group table.
    #[arg(long)]
    pub quiet: bool,
    /// Rows per Parquet part written while the sweep runs (every row is
    /// journalled at once anyway).
    #[arg(long, value_name = "N", default_value_t = crate::study::store::CHUNK_ROWS)]
    pub chunk_rows: usize,
}

/// What `dynservo sweep` does to an output directory.
#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Join the shard results (and any parts and journals) found in DIR and
    /// its sub-directories into DIR/results.parquet, one row per case; then
    /// the summary, report and comparison when every case is in.
    Merge {
        /// The output directory (or a directory of shard directories).
        dir: PathBuf,
    },
    /// Redraw DIR/report.png, summary.json and comparison.rrd from
    /// DIR/results.parquet.
    Report {
        /// The output directory.
        dir: PathBuf,
    },
}
