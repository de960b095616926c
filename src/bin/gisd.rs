//! The `gisd` command-line tool: argument parsing, printing and file formats around the
//! library; every algorithm lives in the library.

#[path = "gisd/curvature.rs"]
mod curvature;
#[path = "gisd/demo.rs"]
mod demo;
#[path = "gisd/detect.rs"]
mod detect;
#[path = "gisd/features.rs"]
mod features;
#[path = "gisd/info.rs"]
mod info;
#[path = "gisd/progress.rs"]
mod progress;
#[path = "gisd/scene.rs"]
mod scene;
#[path = "gisd/transfer.rs"]
mod transfer;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use clap::{Args, Parser, Subcommand, ValueEnum};
use gisd::io::FileError;
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Error, Params, Preset, Stage};

const EXIT_CODES: &str = "\
Exit codes:
  0  success
  1  internal error (a bug in gisd: please report it)
  2  bad command-line arguments
  3  a file could not be read or written
  4  an input file is malformed, truncated or of an unsupported type
  5  an invalid parameter value (e.g. a negative --scale)
  6  the input geometry cannot be analysed (NaN coordinates, degenerate, too small)
  7  out of memory
  8  cancelled";

/// Generalized intrinsic symmetry detection (Berner et al.) for meshes and point clouds.
#[derive(Debug, Parser)]
#[command(name = "gisd", version, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print size, bounding box, automatic scale ε and sample count of a mesh or point cloud.
    Info(info::InfoArgs),
    /// Estimate per-vertex curvature and write it as PLY properties or a CSV table.
    Curvature(curvature::CurvatureArgs),
    /// Extract the feature graph (crease lines, or Gaussian-curvature peaks with
    /// `--preset intrinsic`) and write it as a PLY point cloud and optionally as JSON.
    Features(features::FeaturesArgs),
    /// Detect symmetries; with `--discrete-only`, the graph matching's instance sets as JSON.
    Detect(detect::DetectArgs),
    /// Generate a synthetic test scene with its ground truth.
    Scene(scene::SceneArgs),
    /// Run the pipeline on an embedded scene (no input file needed) and print a summary.
    Demo(demo::DemoArgs),
    /// Detect symmetries and carry per-vertex values (colours, a CSV table) from one
    /// instance to every other instance of a symmetry ("painting").
    Transfer(transfer::TransferArgs),
}

/// Options shared by every subcommand.
#[derive(Debug, Args)]
struct CommonArgs {
    /// Analysis scale ε in model units [default: automatic, twice the input's typical spacing]
    #[arg(long, global = true, value_name = "ε", allow_negative_numbers = true)]
    scale: Option<f64>,
    /// Worker threads (0 = all cores); results do not depend on it
    #[arg(long, global = true, default_value_t = 0, value_name = "N")]
    threads: usize,
    /// Seed of every random choice
    #[arg(long, global = true, default_value_t = 0, value_name = "S")]
    seed: u64,
    /// Parameter preset
    #[arg(long, global = true, value_enum, default_value_t = PresetArg::Generalized)]
    preset: PresetArg,
    /// No progress bars or status messages
    #[arg(short, long, global = true)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PresetArg {
    /// Extrinsic creases, tolerant of general smooth deformations
    Generalized,
    /// Extrinsic creases, strict: rigid and near-isometric instances
    Isometric,
    /// Gaussian-curvature peaks, strict: purely intrinsic
    Intrinsic,
}

impl CommonArgs {
    /// The library parameters these options select.
    fn params(&self) -> Params {
        let preset = match self.preset {
            PresetArg::Generalized => Preset::Generalized,
            PresetArg::Isometric => Preset::Isometric,
            PresetArg::Intrinsic => Preset::Intrinsic,
        };
        Params {
            scale: self.scale.unwrap_or(0.0),
            seed: self.seed,
            threads: self.threads,
            ..Params::preset(preset)
        }
    }

    /// Prints a status line on stderr unless `--quiet`.
    fn status(&self, message: impl std::fmt::Display) {
        if !self.quiet {
            eprintln!("{message}");
        }
    }

    /// Runs `analysis` up to `until`, with progress bars when stderr is a terminal.
    fn run(&self, analysis: &mut Analysis, until: Stage) -> Result<(), CliError> {
        progress::run(analysis, until, !self.quiet)?;
        Ok(())
    }
}

/// Everything that can make a command fail, classified for the exit code.
#[derive(Debug)]
enum CliError {
    /// Bad command-line usage that clap could not catch.
    Usage(String),
    /// Reading or writing a file failed.
    File(FileError),
    /// The library refused or failed.
    Gisd(Error),
}

impl From<FileError> for CliError {
    fn from(e: FileError) -> Self {
        CliError::File(e)
    }
}

impl From<Error> for CliError {
    fn from(e: Error) -> Self {
        CliError::Gisd(e)
    }
}

impl CliError {
    /// The documented exit code of this error (see `EXIT_CODES`).
    fn exit_code(&self) -> u8 {
        match self {
            CliError::Usage(_) => 2,
            CliError::File(FileError::Io { .. }) => 3,
            CliError::File(FileError::Parse { .. } | FileError::UnsupportedFormat { .. }) => 4,
            CliError::File(FileError::InvalidOutput { .. }) => 1,
            CliError::Gisd(e) => match e {
                Error::Internal(_) | Error::NotReady(_) => 1,
                Error::InvalidArgument(_) => 5,
                Error::InvalidGeometry(_) => 6,
                Error::OutOfMemory(_) => 7,
                Error::Cancelled => 8,
            },
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m) => f.write_str(m),
            CliError::File(e) => e.fmt(f),
            CliError::Gisd(e) => e.fmt(f),
        }
    }
}

/// Reads `path` and validates it as a library surface.
fn load(path: &Path) -> Result<Arc<SurfaceInput>, CliError> {
    let named = |m: String| format!("{}: {m}", path.display());
    let surface = gisd::io::read_mesh(path)?
        .into_surface()
        .map_err(|e| match e {
            Error::InvalidGeometry(m) => Error::InvalidGeometry(named(m)),
            Error::InvalidArgument(m) => Error::InvalidArgument(named(m)),
            other => other,
        })?;
    Ok(Arc::new(surface))
}

/// The lower-case extension of `path`, if any.
fn extension(path: &Path) -> Option<String> {
    Some(path.extension()?.to_str()?.to_ascii_lowercase())
}

/// True for an output path ending in .csv, false for .ply; a usage error otherwise.
fn is_csv_output(path: &Path) -> Result<bool, CliError> {
    match extension(path).as_deref() {
        Some("csv") => Ok(true),
        Some("ply") => Ok(false),
        _ => Err(CliError::Usage(format!(
            "{}: the output must end in .ply or .csv",
            path.display()
        ))),
    }
}

/// `dir/name`, or `name` when `dir` is `None`.
fn output_path(dir: Option<&Path>, name: &str) -> PathBuf {
    dir.map_or_else(|| PathBuf::from(name), |d| d.join(name))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Info(args) => info::run(args, &cli.common),
        Command::Curvature(args) => curvature::run(args, &cli.common),
        Command::Features(args) => features::run(args, &cli.common),
        Command::Detect(args) => detect::run(args, &cli.common),
        Command::Scene(args) => scene::run(args, &cli.common),
        Command::Demo(args) => demo::run(args, &cli.common),
        Command::Transfer(args) => transfer::run(args, &cli.common),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gisd: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
