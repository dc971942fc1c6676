//! Command-line interface: parse arguments, run, print; errors are one line and exit 2.

mod benchmark_cmd;
mod contrast_cmd;
mod gait_cmd;
mod iss_cmd;
mod model_cmd;
mod rate_cmd;
mod reproduce_cmd;
mod run_cmd;
mod sim_cmd;
mod sweep_cmd;
mod tolerance_cmd;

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
    /// Design and analyse gaits (Bézier virtual constraints).
    Gait {
        #[command(subcommand)]
        command: gait_cmd::GaitCommand,
    },
    /// Run a scenario file: robot, gait, controller, observer, disturbances, outputs.
    Run(run_cmd::RunArgs),
    /// Run a sweep file: one scenario many times over a grid or random samples, in parallel.
    Sweep(sweep_cmd::SweepArgs),
    /// Merge the tables of a sweep's shards (`sweep --shard i/n`) into one, with its maps.
    MergeShards(sweep_cmd::MergeArgs),
    /// Simulate undisturbed walking from the gait's periodic orbit.
    Simulate(sim_cmd::SimArgs),
    /// Reproduce the paper's push-recovery experiment (Section VI) and write its figures.
    Reproduce(reproduce_cmd::ReproduceArgs),
    /// Largest push each controller survives (nominal, NDOB, ideal) for several ε_c.
    PushTolerance(tolerance_cmd::ToleranceArgs),
    /// The paper's push with the controller and the NDOB on a clock: how the rate and the
    /// observer's discretisation decide recovery.
    RateStudy(rate_cmd::RateArgs),
    /// Theorem 1 numerically: the ultimate bound of the distance to the orbit against the size
    /// of hip pushes (constant, sinusoidal, random), nominal vs NDOB vs momentum observer vs
    /// ideal, and the gains.
    IssStudy(iss_cmd::IssArgs),
    /// The observers side by side: NDOB, momentum observer, extended-state observer and Kalman
    /// filter beside
    /// the nominal controller and the ideal compensation, on the paper's push, model mismatch,
    /// sensor noise, quantisation, a clock with delay, random pushes and a compliant ground.
    Benchmark(benchmark_cmd::BenchmarkArgs),
}

/// A gait file by built-in name or path: the parsed file and the name to report.
pub fn load_gait_file(name: &str) -> anyhow::Result<(hzd_ndob::gait::GaitFile, String)> {
    Ok(hzd_ndob::gait::builtin::load(name, name)?)
}

/// Run the CLI; returns the process exit code.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model { command } => model_cmd::run(command),
        Command::Gait { command } => gait_cmd::run(command),
        Command::Run(a) => run_cmd::run(a),
        Command::Sweep(a) => sweep_cmd::sweep(a),
        Command::MergeShards(a) => sweep_cmd::merge_shards(a),
        Command::Simulate(a) => sim_cmd::run(a),
        Command::Reproduce(a) => reproduce_cmd::run(a),
        Command::PushTolerance(a) => tolerance_cmd::tolerance(a),
        Command::RateStudy(a) => rate_cmd::run(a),
        Command::IssStudy(a) => iss_cmd::run(a),
        Command::Benchmark(a) => benchmark_cmd::run(a),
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
