use clap::Parser;
use facade::cli::Outcome;
use std::process::ExitCode;

/// The exit code of a run stopped by Ctrl-C, as shells report a SIGINT (128 + 2).
const INTERRUPTED: u8 = 130;

fn main() -> ExitCode {
    // A reader that stops early (`facade plan | head`) ends the output, as for any Unix
    // tool: the default SIGPIPE action, not a panic on the failed write (Rust ignores the
    // signal by default).
    // SAFETY: called first, before any thread exists; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let run =
        facade::cli::install_limits().and_then(|()| facade::cli::run(facade::cli::Cli::parse()));
    match run {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(INTERRUPTED),
        Err(e) => {
            eprintln!("{}", e.report());
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
