//! `soak`: the long soak test (see `skimmer_tests::soak`). Prints each sample as it is taken;
//! exit status 0 when every band holds, 1 when one does not, 2 when the test could not run.

use clap::Parser;
use skimmer_tests::soak::{self, SoakConfig};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cfg = SoakConfig::parse();
    let rt = match skimmer_tests::command_runtime() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: tokio runtime: {e}");
            return ExitCode::from(2);
        }
    };
    let result = rt.block_on(soak::run(&cfg, |s| {
        eprintln!(
            "{:6.0} s  rss {:.1} MiB  fds {}  workers {:.1} MiB  db {:.2} MB  miss {:.4} %  done {}",
            s.t_s, s.server_rss_mib, s.server_fds, s.workers_rss_mib, s.db_mb, s.miss_pct,
            s.missions_done
        );
    }));
    let result = result.map(|r| {
        let (text, failures) = (r.text(), r.failures.len());
        (r, text, failures)
    });
    skimmer_tests::command_exit(result, cfg.json)
}
