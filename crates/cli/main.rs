//! `digitus`: parse arguments, run the command, print its report.
//! Exit codes: 0 success, 1 error (message on stderr), 2 usage error.

use clap::Parser;
use digitus_cli::args::Cli;
use digitus_cli::commands;
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = commands::wants_json(&cli.command);
    match commands::run(&cli.command) {
        Ok(report) => {
            for m in &report.messages {
                eprintln!("{m}");
            }
            let mut out = std::io::stdout().lock();
            let written = if json {
                serde_json::to_writer_pretty(&mut out, &report.json)
                    .map_err(std::io::Error::other)
                    .and_then(|_| writeln!(out))
            } else {
                out.write_all(report.text.as_bytes())
            };
            match written {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: writing output: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
