//! `loadtest`: the headless fleet load test (see `skimmer_tests::loadtest`). Exit status 0 when
//! every target is met, 1 when one is missed, 2 when the test could not run.

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use skimmer_tests::loadtest::{self, LoadConfig, Progress, Quiet};
use std::io::IsTerminal;
use std::process::ExitCode;

/// An indicatif bar on stderr.
struct Bar(ProgressBar);

impl Progress for Bar {
    fn phase(&self, msg: &str, len: u64) {
        self.0.set_length(len);
        self.0.set_position(0);
        self.0.set_message(msg.to_string());
    }
    fn set(&self, pos: u64) {
        self.0.set_position(pos);
    }
}

fn main() -> ExitCode {
    let cfg = LoadConfig::parse();
    let rt = match skimmer_tests::command_runtime() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: tokio runtime: {e}");
            return ExitCode::from(2);
        }
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(0);
        if let Ok(style) =
            ProgressStyle::with_template("{msg:>20} [{bar:40}] {pos}/{len} {elapsed}")
        {
            b.set_style(style.progress_chars("=> "));
        }
        Bar(b)
    });
    let progress: &dyn Progress = match &bar {
        Some(b) => b,
        None => &Quiet,
    };
    let result = rt.block_on(loadtest::run(&cfg, progress));
    if let Some(b) = &bar {
        b.0.finish_and_clear();
    }
    let result = result.map(|r| {
        let (text, failures) = (r.text(), r.failures.len());
        (r, text, failures)
    });
    skimmer_tests::command_exit(result, cfg.json)
}
