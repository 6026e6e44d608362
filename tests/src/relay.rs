//! A fault-injecting TCP relay for the tests of robots on other hosts (issue 14): it listens on
//! 127.0.0.1 (a port the OS picks) and forwards every connection to an upstream address, both
//! ways, through faults a radio link has, switched at run time from the test:
//! - **delay**: every chunk is held this long before it is passed on (each direction);
//! - **cut**: open connections are dropped and new ones refused (accepted and closed at once)
//!   until the cut ends;
//! - **stall**: connections stay open but nothing passes (a link that hangs without closing);
//!   what was read is held and passed on when the stall ends;
//! - **bandwidth cap**: each direction of each connection passes at most this many bytes a
//!   second.
//!
//! It is the test's own code, not a protocol: bytes in, the same bytes out, later or never.

use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// The faults in force.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    /// added to every chunk's passage, each direction
    pub delay: Duration,
    /// connections dropped and refused
    pub cut: bool,
    /// connections open, nothing passes
    pub stall: bool,
    /// bytes a second, each direction of each connection (None: no cap)
    pub bytes_per_s: Option<u64>,
}

/// A running relay; dropping it stops it and drops its connections.
#[derive(Debug)]
pub struct Relay {
    addr: SocketAddr,
    faults: watch::Sender<Faults>,
    task: JoinHandle<()>,
}

impl Relay {
    /// Starts a relay to `upstream` on 127.0.0.1, a port the OS picks.
    pub async fn start(upstream: SocketAddr) -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        let (faults, rx) = watch::channel(Faults::default());
        let task = tokio::spawn(accept(listener, upstream, rx));
        Ok(Relay { addr, faults, task })
    }

    /// Where to connect instead of the upstream.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Puts `faults` in force (for open connections and new ones).
    pub fn set(&self, faults: Faults) {
        self.faults.send_replace(faults);
    }

    /// The faults in force.
    pub fn faults(&self) -> Faults {
        *self.faults.borrow()
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.task.abort();
    }
}

async fn accept(listener: TcpListener, upstream: SocketAddr, faults: watch::Receiver<Faults>) {
    let mut conns = tokio::task::JoinSet::new();
    loop {
        let Ok((down, _)) = listener.accept().await else {
            // out of descriptors, say: try again shortly rather than spin
            tokio::time::sleep(Duration::from_millis(10)).await;
            continue;
        };
        if faults.borrow().cut {
            drop(down); // refused: closed at once
            continue;
        }
        let faults = faults.clone();
        conns.spawn(async move {
            let Ok(up) = TcpStream::connect(upstream).await else {
                return;
            };
            let _ = down.set_nodelay(true);
            let _ = up.set_nodelay(true);
            let (dr, dw) = down.into_split();
            let (ur, uw) = up.into_split();
            // either direction ending (or a cut) ends both
            tokio::select! {
                _ = pipe(dr, uw, faults.clone()) => {}
                _ = pipe(ur, dw, faults.clone()) => {}
                _ = until_cut(faults) => {}
            }
        });
        // reap finished connections so the set does not grow
        while conns.try_join_next().is_some() {}
    }
}

/// Returns when a cut is put in force.
async fn until_cut(mut faults: watch::Receiver<Faults>) {
    while !faults.borrow_and_update().cut {
        if faults.changed().await.is_err() {
            std::future::pending::<()>().await;
        }
    }
}

/// Forwards `from` to `to` under the faults in force, until either side closes.
async fn pipe(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    mut faults: watch::Receiver<Faults>,
) {
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        let f = *faults.borrow_and_update();
        // read no more than the cap lets pass in a tenth of a second, so that the pacing is even
        let max = f
            .bytes_per_s
            .map_or(buf.len(), |b| ((b / 10).max(1) as usize).min(buf.len()));
        let n = match from.read(&mut buf[..max]).await {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        // a stall holds what was read until it ends (a cut ends the connection elsewhere)
        while faults.borrow_and_update().stall {
            if faults.changed().await.is_err() {
                return;
            }
        }
        let f = *faults.borrow();
        if !f.delay.is_zero() {
            tokio::time::sleep(f.delay).await;
        }
        if let Some(b) = f.bytes_per_s {
            tokio::time::sleep(Duration::from_secs_f64(n as f64 / b.max(1) as f64)).await;
        }
        if to.write_all(&buf[..n]).await.is_err() {
            return;
        }
    }
}

/// An echo server on 127.0.0.1 for the relay's own tests: every connection gets back what it
/// sends.
pub async fn echo_server() -> std::io::Result<(SocketAddr, JoinHandle<()>)> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?;
    let task = tokio::spawn(async move {
        while let Ok((mut s, _)) = listener.accept().await {
            tokio::spawn(async move {
                let (mut r, mut w) = s.split();
                let _ = tokio::io::copy(&mut r, &mut w).await;
            });
        }
    });
    Ok((addr, task))
}
