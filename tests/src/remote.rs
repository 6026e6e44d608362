//! Robots on other hosts, for the tests and the benchmarks: keys made by the repo's script,
//! remote `sim-worker run --remote` processes each in an iceoryx2 instance of its own (nothing
//! shared in memory with the mothership), and the mothership's flags to take them.

use crate::{bin_dir, unique};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Keys for remote workers in a temporary directory of their own, made by
/// `scripts/make-remote-keys.sh`; the directory is removed when this is dropped.
#[derive(Debug)]
pub struct Keys {
    /// the directory: each worker's key is `dir/ID.key`
    pub dir: PathBuf,
    /// the mothership's key file (`--remote-keys`)
    pub mothership: PathBuf,
}

impl Keys {
    /// Makes keys for `ids` in a new directory named after `tag`.
    pub fn make(tag: &str, ids: &[&str]) -> Result<Self> {
        let dir = std::env::temp_dir().join(unique(&format!("keys-{tag}-")));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/make-remote-keys.sh");
        let out = Command::new("bash")
            .arg(&script)
            .arg(&dir)
            .args(ids)
            .output()
            .with_context(|| format!("running {}", script.display()))?;
        let keys = Self {
            mothership: dir.join("mothership.keys"),
            dir,
        };
        if !out.status.success() {
            bail!(
                "{} failed: {}",
                script.display(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        Ok(keys)
    }
}

impl Drop for Keys {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A free TCP port on 127.0.0.1 (the OS picks it; free when this returns).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("binding a port")?;
    Ok(l.local_addr()?.port())
}

/// The mothership's flags to listen at `tcp/127.0.0.1:port` for `workers` ((id, robots)) with
/// the key file `keys`, losing a silent one after `lost_after_s` of sim time.
pub fn mothership_args(
    port: u16,
    workers: &[(&str, usize)],
    keys: &Path,
    lost_after_s: f64,
) -> Vec<String> {
    let mut a = vec![
        format!("--remote-listen=tcp/127.0.0.1:{port}"),
        format!("--remote-keys={}", keys.display()),
        format!("--remote-lost-after-s={lost_after_s}"),
    ];
    for (id, n) in workers {
        a.push(if *n == 1 {
            format!("--remote-worker={id}")
        } else {
            format!("--remote-worker={id}:{n}")
        });
    }
    a
}

/// A `sim-worker run --remote` process; killed when dropped.
#[derive(Debug)]
pub struct RemoteWorker {
    child: Option<Child>,
    /// its worker id
    pub worker_id: String,
    /// its own iceoryx2 instance
    pub instance: String,
}

impl RemoteWorker {
    /// Starts worker `worker_id` (`robots` robots) joining the mothership at `endpoint` (e.g.
    /// `tcp/127.0.0.1:7447`) with its key in `keys_dir`; its stderr goes to `stderr` (appended)
    /// or is inherited.
    pub fn spawn(
        worker_id: &str,
        robots: usize,
        endpoint: &str,
        keys_dir: &Path,
        extra: &[String],
        stderr: Option<&Path>,
    ) -> Result<Self> {
        let instance = unique(&format!("remote-{worker_id}-"));
        let mut cmd = Command::new(bin_dir()?.join("sim-worker"));
        cmd.arg("run");
        if robots == 1 {
            cmd.arg("--robot-id").arg(worker_id);
        } else {
            cmd.arg("--worker-id")
                .arg(worker_id)
                .arg("--robots")
                .arg(robots.to_string());
        }
        cmd.arg("--remote")
            .arg(endpoint)
            .arg("--keys")
            .arg(keys_dir.join(format!("{worker_id}.key")))
            .arg("--instance")
            .arg(&instance)
            .args(extra)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
            )
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(crate::stderr_to(stderr)?);
        let child = cmd.spawn().context("starting sim-worker --remote")?;
        Ok(Self {
            child: Some(child),
            worker_id: worker_id.to_string(),
            instance,
        })
    }

    /// Its process id.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// `kill -9`s it and reaps it.
    pub fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Whether it has exited (and how).
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }
}

impl Drop for RemoteWorker {
    fn drop(&mut self) {
        self.kill9();
        skimmer_proto::shm::remove_instance_files(&self.instance);
    }
}
