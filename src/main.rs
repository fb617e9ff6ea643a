use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = facade::cli::Cli::parse();
    match facade::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}", e.report());
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
