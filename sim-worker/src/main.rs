use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = skimmer_sim::cli::Cli::parse();
    match skimmer_sim::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one line: the error and its causes
            eprintln!("sim-worker: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
