//! `mothership`: parse the command line, hand it to the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    skimmer_server::cli::main(skimmer_server::cli::Cli::parse())
}
