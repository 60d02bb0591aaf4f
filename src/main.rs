//! `ratbrdf`: a thin command line over the library. One verb per job; each
//! verb's arguments and code are in `src/cli/<verb>.rs`.

use clap::{Parser, Subcommand};
use cli::fit::{run_fit, FitArgs};
use std::path::Path;
use std::process::ExitCode;

/// `println!` that ignores a closed standard output (`ratbrdf fit ... |
/// head -1`): std's `println!` panics on a broken pipe, which ended the
/// command before it wrote its output files. The command goes on.
macro_rules! out {
    () => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout());
    }};
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that ignores a closed standard output (see `out!`).
macro_rules! out_part {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

/// `eprintln!` that ignores a closed standard error (see `out!`).
macro_rules! note {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

mod cli;

/// Bundled default data set (sparse 3M yellow tape, see data/README.md).
const DEFAULT_DATA: &str = "data/retro-3M-jaune.dat";

#[derive(Parser)]
#[command(name = "ratbrdf", version, about = "Fit measured BRDFs with verified, pole-free rational functions")]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Fit a data file with the smallest rational function inside the tolerance.
    Fit(Box<FitArgs>),
    /// Evaluate a model against a data file: Linf, L2, samples outside the tolerance.
    Eval(cli::eval::EvalArgs),
    /// Error against run time and coefficient count over configurations: CSV, Markdown, SVG plots.
    Report(cli::report::Args),
    /// Export a model as shader code (GLSL, WGSL).
    Export(cli::export::Args),
    /// Pack the materials and channels a scene uses into one bundle.
    Pack(cli::pack::Args),
    /// Convert data between formats and parametrizations.
    Convert(cli::convert::Args),
    /// Convert a model file (ALTA rational function files included) to .json, .rbrdf or .brdf, with Q > 0
    /// checked on its box.
    ConvertModel(cli::convert_model::Args),
    /// Compare parametric models with the rational fit (Table 1 of the paper).
    Compare(cli::compare::Args),
    /// Moment analysis of the lobe per incidence (Figure 6 of the paper).
    Moments(cli::moments::Args),
    /// Fit a material database from a manifest, in shards (Slurm arrays, Kubernetes Indexed Jobs);
    /// `batch status` and `batch merge` tabulate the results.
    Batch(cli::batch::Args),
    /// One self-contained HTML page of a model (and a second one, and data): the plane of incidence, a map
    /// of the lobe, a lit sphere, the model's facts.
    View(cli::view::Args),
}

fn main() -> ExitCode {
    // Ctrl-C, SIGTERM (a scheduler's cancel) and SIGHUP end the run as the
    // shell would (exit 130), after removing the temporary files of any
    // write in progress: a target is either complete or untouched, and no
    // `.ratbrdf-*.tmp` is left beside it. (`kill -9` cannot be caught: the
    // next write into that folder sweeps what it left once it is 10 minutes
    // old, `ratbrdf::io`.)
    let _ = ctrlc::set_handler(|| {
        ratbrdf::io::remove_pending_temp_files();
        note!("interrupted: the file being written (if any) was removed; files already complete stay");
        std::process::exit(130);
    });
    let cli = Cli::parse();
    let result = match cli.cmd {
        Some(Cmd::Fit(a)) => run_fit(&a),
        Some(Cmd::Eval(a)) => cli::eval::run(&a),
        Some(Cmd::Report(a)) => cli::report::run(&a),
        Some(Cmd::Export(a)) => cli::export::run(&a),
        Some(Cmd::Pack(a)) => cli::pack::run(&a),
        Some(Cmd::Convert(a)) => cli::convert::run(&a),
        Some(Cmd::ConvertModel(a)) => cli::convert_model::run(&a),
        Some(Cmd::Compare(a)) => cli::compare::run(&a),
        Some(Cmd::Moments(a)) => cli::moments::run(&a),
        Some(Cmd::Batch(a)) => cli::batch::run(&a),
        Some(Cmd::View(a)) => cli::view::run(&a),
        None => run_default(),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            note!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run_default() -> Result<ExitCode, ratbrdf::Error> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_DATA);
    note!("ratbrdf: no command given; fitting the bundled sample {DEFAULT_DATA}");
    note!("         (retro half, back parametrization, absolute tolerance 1.5: next to the 15 degree");
    note!("         retro peak this raw file has samples 0.01 rad apart whose values differ by 2.7, so");
    note!("         no smooth function comes within 0.5 of all of them). `ratbrdf --help` lists the commands.");
    match Cli::parse_from(["ratbrdf", "fit", data.to_str().unwrap_or(DEFAULT_DATA), "--retro-half", "--dt", "1.5"]).cmd
    {
        Some(Cmd::Fit(a)) => run_fit(&a),
        _ => unreachable!("the default command is a fit"),
    }
}
