//! `sextant`: the command line of the Sextant localizer.

mod cmd;
mod config;
mod nav2_params;
mod pipeline;

use clap::{Parser, Subcommand};

/// Monte Carlo Localization for 2D LiDAR robots.
#[derive(Parser)]
#[command(name = "sextant", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Benchmarks: ray casting and full filter steps.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Simulate a race on a generated track, localize, evaluate and write plots.
    Demo(cmd::demo::DemoArgs),
    /// Map tools.
    #[command(subcommand)]
    Map(MapCommand),
    /// Sensor-model tools.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Simulate a drive on a map and write the sequence.
    Simulate(cmd::simulate::SimulateArgs),
    /// Repeated simulated runs: global localization, kidnap recovery, wheel slip.
    Experiment(cmd::experiment::ExperimentArgs),
    /// Localize a recording (rosbag2, MCAP, ROS 1 bag, CARMEN log) on a map.
    Localize(cmd::localize::LocalizeArgs),
    /// The live ROS 2 node: a drop-in for nav2_amcl (pure-Rust DDS).
    Ros(cmd::ros::RosArgs),
    /// Score an estimated trajectory against a truth trajectory (TUM files).
    Eval(cmd::eval::EvalArgs),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Build, time and check every ray-casting backend on a map.
    Raycast(cmd::bench::BenchRaycastArgs),
    /// Full filter steps per second on a map.
    Filter(cmd::bench::BenchFilterArgs),
}

#[derive(Subcommand)]
enum MapCommand {
    /// Print size, resolution, origin and cell counts of a map_server map.
    Info(cmd::map_info::MapInfoArgs),
    /// Generate a race track or floor plan as a map_server map.
    Generate(cmd::map_generate::MapGenerateArgs),
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Write the seed's beam-model table as CSV and/or PNG.
    Table(cmd::model_table::ModelTableArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bench(BenchCommand::Raycast(a)) => cmd::bench::run_raycast(a),
        Command::Bench(BenchCommand::Filter(a)) => cmd::bench::run_filter(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Map(MapCommand::Info(a)) => cmd::map_info::run(a),
        Command::Map(MapCommand::Generate(a)) => cmd::map_generate::run(a),
        Command::Model(ModelCommand::Table(a)) => cmd::model_table::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Experiment(a) => cmd::experiment::run(a),
        Command::Localize(a) => cmd::localize::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Ros(a) => cmd::ros::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes, `: `-separated as anyhow's `{:#}` writes them, except that a
/// cause already at the end of the message before it is not repeated: the library errors
/// name their cause in their own message (`path: No such file or directory`), which
/// `{:#}` printed twice.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.ends_with(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    #[test]
    fn a_cause_named_by_its_error_is_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        // A library error that names its cause, as SimError::Io does.
        #[derive(Debug)]
        struct Named {
            source: std::io::Error,
        }
        impl std::fmt::Display for Named {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "track.csv: {}", self.source)
            }
        }
        impl std::error::Error for Named {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.source)
            }
        }
        let e = anyhow::Error::new(Named { source: io }).context("reading the path");
        assert_eq!(error_chain(&e), "reading the path: track.csv: no such file");
        // A cause that its error does not name is still printed.
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_chain(&e), "outer: inner");
    }
}
