//! Command-line interface: parse arguments, run, print; errors are one line and exit 2.

mod model_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "hzd-ndob",
    version,
    about = "Planar biped HZD control with a hybrid nonlinear disturbance observer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect a robot model: its description, dynamics at a state, the impact map.
    Model {
        #[command(subcommand)]
        command: model_cmd::ModelCommand,
    },
}

/// Run the CLI; returns the process exit code.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model { command } => model_cmd::run(command),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            2
        }
    }
}
