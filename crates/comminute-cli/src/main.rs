//! `comminute`: the command line of the comminute simulator, a thin layer over the libraries.
//!
//! Every command prints a human-readable table by default and one JSON object with `--json`.
//!
//! ```text
//! comminute simulate --out results                       # the main job on its embedded default
//! comminute characterise                                  # breakage characterisation of a material
//! comminute breakage tn --material copper_ore --t10 20 --json
//! comminute fit jk --data examples/data/drop-weight.csv
//! comminute dwt simulate --out dwt-out                   # a simulated drop-weight series and its JK fit
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;
mod common;
#[cfg(test)]
mod fuzz;

/// Comminution simulator: breakage characterisation, population balances, DEM and the
/// mechanistic ball mill model.
#[derive(Parser, Debug)]
#[command(name = "comminute", version, about, long_about = None)]
struct Cli {
    /// Extra materials from a TOML file (see `comminute materials --help`); they are searched
    /// before the built-in library.
    #[arg(long, global = true, value_name = "FILE.toml")]
    materials: Option<PathBuf>,
    /// Print one JSON object instead of tables.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
// Parsed once per process: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
enum Command {
    /// The main job: DEM of a mill -> collision spectra -> the mechanistic ball mill model of a
    /// material -> product size distributions, breakage rates, fits and an HTML report.
    Simulate(commands::simulate::SimulateArgs),
    /// DEM + the mechanistic model over a grid of mill conditions and materials (`[sweep]`),
    /// in parallel, with DEM spectra cached by mill; S1 against the scale-up relations.
    Sweep(commands::sweep::SweepArgs),
    /// Breakage characterisation of a material: its t-family, the strength of each size class
    /// and its breakage at one impact energy, and a breakage matrix.
    Characterise(commands::characterise::CharacteriseArgs),
    /// Deprecated name of `characterise` (prints a notice on stderr).
    #[command(hide = true)]
    Run(commands::characterise::CharacteriseArgs),
    /// The material library.
    Materials {
        #[command(subcommand)]
        command: commands::materials::MaterialsCommand,
    },
    /// Breakage distributions: t-families and breakage matrices.
    Breakage {
        #[command(subcommand)]
        command: commands::breakage::BreakageCommand,
    },
    /// Fit breakage and fracture models to laboratory data.
    Fit {
        #[command(subcommand)]
        command: commands::fit::FitCommand,
    },
    /// Population balance models of mills: batch, continuous, closed circuits.
    Pbm {
        #[command(subcommand)]
        command: commands::pbm::PbmCommand,
    },
    /// Discrete element simulation of the grinding media (collision energy spectra, power).
    Dem {
        #[command(subcommand)]
        command: commands::dem::DemCommand,
    },
    /// Simulated JK drop-weight tests: a whole series in the DEM and the fit of A, b (M-1) to it.
    Dwt {
        #[command(subcommand)]
        command: commands::dwt::DwtCommand,
    },
    /// The studies of de Carvalho & Tavares (2013) with our DEM and model, against the paper.
    Validate {
        #[command(subcommand)]
        command: commands::validate::ValidateCommand,
    },
    /// A DEM of the JK tumbling (abrasion) test: stressing events per rock and the
    /// surface-breakage fraction per event kappa of the mechanistic model (M-40a).
    Abrasion {
        #[command(subcommand)]
        command: commands::abrasion::AbrasionCommand,
    },
    /// Scale breakage rates from one mill to another (speed, filling, diameter: M-27 .. M-31).
    Scaleup(commands::scaleup::ScaleupArgs),
    /// Mill power and energy from the empirical models (Bond / Rowland-Kjos, Morrell, Bond's law).
    Power {
        #[command(subcommand)]
        command: commands::power::PowerCommand,
    },
    /// Summarise a measured size distribution: P80, P50 (any Pxx), Rosin-Rammler and GGS fits.
    Psd(commands::psd::PsdArgs),
}

/// Options shared by every command.
#[derive(Debug, Clone)]
pub struct Global {
    /// User materials file.
    pub materials: Option<PathBuf>,
    /// JSON output.
    pub json: bool,
    /// The material library of `materials`, read when a command first needs it.
    library: std::sync::OnceLock<comminute_io::materials::MaterialLibrary>,
}

impl Global {
    /// The options of a run: the user's materials file (`--materials`) and JSON output.
    pub fn new(materials: Option<PathBuf>, json: bool) -> Self {
        Self { materials, json, library: std::sync::OnceLock::new() }
    }

    /// The material library of the run: the built-in materials and those of `--materials`,
    /// which are searched first (the file is read once, when a command first looks a material
    /// up; a command that names none never reads it).
    pub fn library(&self) -> anyhow::Result<&comminute_io::materials::MaterialLibrary> {
        if let Some(lib) = self.library.get() {
            return Ok(lib);
        }
        let lib = comminute_io::materials::MaterialLibrary::with_user_file(self.materials.as_deref())?;
        Ok(self.library.get_or_init(|| lib))
    }
}

/// Runs the command of a parsed command line (the whole work of `main`, in-process for the
/// tests): the text to print, or the error.
fn dispatch(cli: Cli) -> anyhow::Result<String> {
    let global = Global::new(cli.materials, cli.json);
    // The configuration or data file of the command, if it has one: an error raised by a
    // library from what the file set (a lifter that does not fit, a time step too long, data a
    // fit cannot use) names the file like the reader's own errors do.
    let config = match &cli.command {
        Command::Simulate(a) => a.config.clone(),
        Command::Sweep(a) => Some(a.config.clone()),
        Command::Dem { command: commands::dem::DemCommand::Run(a) } => Some(a.config.clone()),
        Command::Dwt { command: commands::dwt::DwtCommand::Simulate(a) } => a.config.clone(),
        Command::Fit { command } => Some(command.data().to_path_buf()),
        Command::Psd(a) => Some(a.data.clone()),
        Command::Pbm { command } => Some(command.config().to_path_buf()),
        _ => None,
    };
    let r = run_command(&global, cli.command);
    match config {
        Some(p) => r.map_err(|e| {
            let name = p.display().to_string();
            if format!("{e:#}").contains(&name) { e } else { e.context(name) }
        }),
        None => r,
    }
}

/// Runs one command.
fn run_command(global: &Global, command: Command) -> anyhow::Result<String> {
    let global = global.clone();
    match command {
        Command::Simulate(a) => commands::simulate::run(&global, &a),
        Command::Sweep(a) => {
            // Under mpirun the sweep's work is spread over the ranks.
            #[cfg(feature = "mpi")]
            if commands::sweep::launched() {
                return commands::mpi_farm::sweep(&global, &a);
            }
            commands::sweep::run(&global, &a)
        }
        Command::Characterise(a) => commands::characterise::run(&global, &a),
        Command::Run(a) => {
            eprintln!("{}", commands::characterise::RUN_DEPRECATED);
            commands::characterise::run(&global, &a)
        }
        Command::Materials { command } => commands::materials::run(&global, &command),
        Command::Breakage { command } => commands::breakage::run(&global, &command),
        Command::Fit { command } => commands::fit::run(&global, &command),
        Command::Psd(a) => commands::psd::run(&global, &a),
        Command::Pbm { command } => commands::pbm::run(&global, &command),
        Command::Scaleup(a) => commands::scaleup::run(&global, &a),
        Command::Dem { command } => commands::dem::run(&global, &command),
        Command::Dwt { command } => commands::dwt::run(&global, &command),
        Command::Power { command } => commands::power::run(&global, &command),
        Command::Validate { command } => commands::validate::run(&global, &command),
        Command::Abrasion { command } => commands::abrasion::run(&global, &command),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Ctrl-C: no output folder or file is left half-written (the staging folders and temporary
    // files of the run are removed), and the exit status says it was interrupted.
    let _ = ctrlc::set_handler(|| {
        comminute_io::outdir::remove_all_staging();
        eprintln!("interrupted: the run's partial output was removed");
        std::process::exit(130);
    });
    let result = dispatch(cli);
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
