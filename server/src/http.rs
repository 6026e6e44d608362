//! Serving the router over TCP, with limits on slow and on many clients.
//!
//! `axum::serve` sets no timeout and no connection limit: a client that sends a request head
//! promising a body and then nothing holds its connection (and its task) for ever. This loop
//! serves HTTP/1.1 with hyper directly and bounds every way a client can hold a connection:
//!
//! - **header read timeout** (hyper's `header_read_timeout`): a request head must be complete
//!   within this long from when the server starts waiting for it (the connection accepted, or
//!   the previous response sent), however slowly it trickles in;
//! - **body read timeout** ([`crate::api::error::read_body`]): a handler reading a body gets
//!   it whole within this long, else the client gets a 408 and the connection is closed;
//! - **idle timeout**: a connection with no request in a handler and no byte moving either way
//!   for this long is closed (a keep-alive connection waiting for its next request, a half
//!   request head, a client that does not read its response);
//! - **connection limit**: at most this many open connections (WebSocket ones included: the
//!   slot goes with the socket). Past it a new connection is accepted and closed at once, after
//!   a best-effort `503` written without waiting, and the loop then waits for a free slot for
//!   at most 10 ms before it accepts again. Accepting and closing, rather than leaving new
//!   connections in the kernel's backlog, tells a client at once that the server is full
//!   instead of letting it wait for its own timeout; the pause caps what a reconnecting flood
//!   costs at 100 accepts a second (without it, 3000 clients reconnecting 100 ms after each 503
//!   made 17 700 a second and took 39 % of a core: BENCHMARKS.md).
//!
//! Graceful shutdown: when `shutdown` completes the listener is closed, idle connections are
//! closed, requests in flight finish (bounded by the timeouts above), then [`serve`] returns.
//! Upgraded WebSocket connections live on until their client loop ends.

use std::future::Future;
use std::io;
use std::pin::{Pin, pin};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};
use tokio::time::Instant;
use tower::ServiceExt;

use crate::api::metrics::Metrics;

/// Default [`HttpLimits::header_read_timeout`].
pub const DEFAULT_HEADER_READ_TIMEOUT: Duration = Duration::from_secs(10);
/// Default [`HttpLimits::body_read_timeout`].
pub const DEFAULT_BODY_READ_TIMEOUT: Duration = Duration::from_secs(30);
/// Default [`HttpLimits::idle_timeout`].
pub const DEFAULT_IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// Default [`HttpLimits::max_connections`].
pub const DEFAULT_MAX_CONNECTIONS: usize = 1024;
/// Default [`HttpLimits::max_ws_clients`].
pub const DEFAULT_MAX_WS_CLIENTS: usize = 64;

/// How long and how many clients may hold the server (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct HttpLimits {
    /// a request head is complete within this long of the server waiting for it (default 10 s)
    pub header_read_timeout: Duration,
    /// a body being read is complete within this long, else 408 (default 30 s)
    pub body_read_timeout: Duration,
    /// no request in a handler and no byte moving for this long: closed (default 5 s)
    pub idle_timeout: Duration,
    /// open connections at most, WebSockets included (default 1024)
    pub max_connections: usize,
    /// WebSocket telemetry clients at most; past it 503 before the upgrade (default 64)
    pub max_ws_clients: usize,
}

impl Default for HttpLimits {
    fn default() -> Self {
        HttpLimits {
            header_read_timeout: DEFAULT_HEADER_READ_TIMEOUT,
            body_read_timeout: DEFAULT_BODY_READ_TIMEOUT,
            idle_timeout: DEFAULT_IDLE_TIMEOUT,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            max_ws_clients: DEFAULT_MAX_WS_CLIENTS,
        }
    }
}

/// At the connection limit, the accept loop refuses at most one connection per this long.
const REFUSE_PAUSE: Duration = Duration::from_millis(10);

/// What a connection past the limit is sent before it is closed.
const BUSY: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\n\
retry-after: 1\r\nconnection: close\r\ncontent-length: 73\r\n\r\n\
{\"error\":{\"code\":\"unavailable\",\"message\":\"too many open connections\"}}";

/// Serves `router` on `listener` with `limits` until `shutdown` completes (see the module doc).
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: HttpLimits,
    metrics: Arc<Metrics>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> io::Result<()> {
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let (stop_tx, stop_rx) = watch::channel(false);
    // every connection task holds a receiver; all dropped = all finished
    let (done_tx, done_rx) = watch::channel(());
    let mut shutdown = pin!(shutdown);
    loop {
        let stream = tokio::select! {
            r = listener.accept() => match r {
                Ok((s, _)) => s,
                Err(e) => {
                    // out of file descriptors and the like: wait instead of spinning
                    tracing::warn!("accept: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let Ok(permit) = Arc::clone(&slots).try_acquire_owned() else {
            metrics
                .http_connections_refused
                .fetch_add(1, Ordering::Relaxed);
            let _ = stream.try_write(BUSY);
            drop(stream);
            // at most one refusal per REFUSE_PAUSE: the rest of a flood waits in the kernel's
            // backlog (then its SYNs are dropped and retried) instead of costing an accept each
            tokio::select! {
                _ = slots.acquire() => {}
                () = tokio::time::sleep(REFUSE_PAUSE) => {}
                () = &mut shutdown => break,
            }
            continue;
        };
        let _ = stream.set_nodelay(true);
        let slot = Slot::new(permit, Arc::clone(&metrics));
        tokio::spawn(connection(
            stream,
            slot,
            router.clone(),
            limits.clone(),
            Arc::clone(&metrics),
            stop_rx.clone(),
            done_rx.clone(),
        ));
    }
    drop(listener);
    let _ = stop_tx.send(true);
    drop(done_rx);
    done_tx.closed().await;
    Ok(())
}

/// One connection's slot under the limit, and its place in the open-connections gauge.
struct Slot {
    _permit: OwnedSemaphorePermit,
    metrics: Arc<Metrics>,
}

impl Slot {
    fn new(permit: OwnedSemaphorePermit, metrics: Arc<Metrics>) -> Slot {
        metrics.http_connections.fetch_add(1, Ordering::Relaxed);
        Slot {
            _permit: permit,
            metrics,
        }
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.metrics
            .http_connections
            .fetch_sub(1, Ordering::Relaxed);
    }
}

/// When a connection last moved a byte or finished a request, and how many requests it has in
/// handlers.
struct Activity {
    start: Instant,
    last_ms: AtomicU64,
    busy: AtomicUsize,
}

impl Activity {
    fn new() -> Activity {
        Activity {
            start: Instant::now(),
            last_ms: AtomicU64::new(0),
            busy: AtomicUsize::new(0),
        }
    }

    fn touch(&self) {
        let ms = u64::try_from(self.start.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.last_ms.store(ms, Ordering::Relaxed);
    }

    fn last(&self) -> Instant {
        self.start + Duration::from_millis(self.last_ms.load(Ordering::Relaxed))
    }
}

/// A request in a handler: the connection is not idle meanwhile.
struct Busy(Arc<Activity>);

impl Busy {
    fn enter(a: &Arc<Activity>) -> Busy {
        a.busy.fetch_add(1, Ordering::Relaxed);
        Busy(Arc::clone(a))
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.touch();
        self.0.busy.fetch_sub(1, Ordering::Relaxed);
    }
}

/// The socket, recording progress; it carries the connection's slot (into a WebSocket too).
struct Tracked {
    inner: TcpStream,
    activity: Arc<Activity>,
    _slot: Slot,
}

impl AsyncRead for Tracked {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let me = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut me.inner).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            me.activity.touch();
        }
        r
    }
}

impl AsyncWrite for Tracked {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let r = Pin::new(&mut me.inner).poll_write(cx, buf);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            me.activity.touch();
        }
        r
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let r = Pin::new(&mut me.inner).poll_write_vectored(cx, bufs);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            me.activity.touch();
        }
        r
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

async fn connection(
    stream: TcpStream,
    slot: Slot,
    router: Router,
    limits: HttpLimits,
    metrics: Arc<Metrics>,
    mut stop: watch::Receiver<bool>,
    _done: watch::Receiver<()>,
) {
    let activity = Arc::new(Activity::new());
    let io = TokioIo::new(Tracked {
        inner: stream,
        activity: Arc::clone(&activity),
        _slot: slot,
    });
    let in_handler = Arc::clone(&activity);
    let service = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
        let busy = Busy::enter(&in_handler);
        let router = router.clone();
        async move {
            let res = router.oneshot(req.map(Body::new)).await;
            drop(busy);
            res
        }
    });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout);
    let mut conn = pin!(builder.serve_connection(io, service).with_upgrades());
    let mut stopping = *stop.borrow();
    if stopping {
        conn.as_mut().graceful_shutdown();
    }
    loop {
        let idle_at = activity.last() + limits.idle_timeout;
        tokio::select! {
            r = conn.as_mut() => {
                if let Err(e) = r {
                    if e.is_timeout() {
                        metrics.http_connections_timed_out.fetch_add(1, Ordering::Relaxed);
                    }
                    tracing::debug!("connection: {e}");
                }
                break;
            }
            r = stop.changed(), if !stopping => {
                stopping = true;
                if r.is_ok() {
                    conn.as_mut().graceful_shutdown();
                }
            }
            () = tokio::time::sleep_until(idle_at) => {
                let idle = activity.busy.load(Ordering::Relaxed) == 0
                    && activity.last() + limits.idle_timeout <= Instant::now();
                if idle {
                    metrics.http_connections_timed_out.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(timeout = ?limits.idle_timeout, "idle connection closed");
                    break;
                }
                if activity.busy.load(Ordering::Relaxed) > 0 {
                    // a handler is running: look again one timeout later
                    activity.touch();
                }
            }
        }
    }
}
