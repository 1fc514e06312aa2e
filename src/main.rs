//! The `quakedrive` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use quakedrive::example::example_field;
use quakedrive::sim::{
    simulate, HistoryRequest, Origin, Preset, Scenario, SolverOptions, Travel, VehicleParams,
};

#[derive(Parser)]
#[command(
    name = "quakedrive",
    version,
    about = "Seismic risk of vehicles running on bridges"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a vehicle on the bundled example bridge and synthetic earthquake and print
    /// the risk summary as JSON.
    Demo {
        /// car, bus, truck, or a JSON file with custom vehicle parameters.
        #[arg(long, default_value = "car")]
        vehicle: String,
        /// Intended speed [m/s], 0 to 40.
        #[arg(long, default_value_t = 20.0)]
        speed: f64,
        /// Origin chainage [m]; the bridge runs from 0 to 1330 m.
        #[arg(long, default_value_t = 0.0, conflicts_with = "origin_node")]
        origin: f64,
        /// Origin as a deck node number (1..=91) instead of a chainage.
        #[arg(long)]
        origin_node: Option<usize>,
        /// Travel towards decreasing chainage.
        #[arg(long)]
        reverse: bool,
        /// Time step [s].
        #[arg(long, default_value_t = SolverOptions::default().dt_s)]
        dt: f64,
        /// Low-speed slip regularisation [m/s] (see docs/model.md).
        #[arg(long, default_value_t = SolverOptions::default().low_speed_m_s)]
        low_speed: f64,
        /// Steps per --dt for a vehicle at rest (stick-slip friction).
        #[arg(long, default_value_t = SolverOptions::default().rest_substeps)]
        rest_substeps: usize,
        /// Also write all time histories as CSV to this file.
        #[arg(long)]
        history_csv: Option<PathBuf>,
        /// Keep every n-th step in the time histories.
        #[arg(long, default_value_t = 10)]
        decimation: usize,
    },
    /// Print the preset vehicles (car, bus, truck) as JSON.
    Presets,
}

fn vehicle_from_arg(arg: &str) -> Result<VehicleParams, String> {
    if let Some(p) = Preset::from_name(arg) {
        return Ok(VehicleParams::preset(p));
    }
    let text = std::fs::read_to_string(arg).map_err(|e| {
        format!("--vehicle {arg}: not car, bus or truck, and not a readable file: {e}")
    })?;
    serde_json::from_str(&text).map_err(|e| format!("{arg}: not a vehicle JSON document: {e}"))
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Presets => {
            let presets: Vec<VehicleParams> =
                Preset::ALL.into_iter().map(VehicleParams::preset).collect();
            println!(
                "{}",
                serde_json::to_string_pretty(&presets).map_err(|e| e.to_string())?
            );
        }
        Command::Demo {
            vehicle,
            speed,
            origin,
            origin_node,
            reverse,
            dt,
            low_speed,
            rest_substeps,
            history_csv,
            decimation,
        } => {
            let field = example_field();
            let mut scenario = Scenario::new(
                vehicle_from_arg(&vehicle)?,
                origin_node.map_or(Origin::ChainageM(origin), Origin::DeckNode),
                speed,
            );
            if reverse {
                scenario.travel = Travel::DecreasingChainage;
            }
            let options = SolverOptions {
                dt_s: dt,
                low_speed_m_s: low_speed,
                rest_substeps,
            };
            let history = history_csv
                .as_ref()
                .map(|_| HistoryRequest::all(decimation));
            let out = simulate(&field, &scenario, &options, history.as_ref())
                .map_err(|e| e.to_string())?;
            if let Some(path) = history_csv {
                std::fs::write(&path, out.history.to_csv())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            println!(
                "{}",
                serde_json::to_string_pretty(&out.summary).map_err(|e| e.to_string())?
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
