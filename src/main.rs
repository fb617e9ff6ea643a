use clap::Parser;
use facade::cli::Outcome;
use std::process::ExitCode;

/// The exit code of a run stopped by Ctrl-C, as shells report a SIGINT (128 + 2).
const INTERRUPTED: u8 = 130;

fn main() -> ExitCode {
    let cli = facade::cli::Cli::parse();
    match facade::cli::run(cli) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(INTERRUPTED),
        Err(e) => {
            eprintln!("{}", e.report());
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
