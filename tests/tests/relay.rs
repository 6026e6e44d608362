//! The fault-injecting relay of the remote-robot tests (`skimmer_tests::relay`): bytes pass
//! unchanged, and each fault does what it says. Loopback only; every wait is bounded.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use skimmer_tests::relay::{Faults, Relay, echo_server};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::timeout;

const BOUND: Duration = Duration::from_secs(10);

/// Sends `msg` and reads as many bytes back, within `within`; None if they did not all come.
async fn round_trip(s: &mut TcpStream, msg: &[u8], within: Duration) -> Option<Vec<u8>> {
    s.write_all(msg).await.ok()?;
    let mut back = vec![0u8; msg.len()];
    match timeout(within, s.read_exact(&mut back)).await {
        Ok(Ok(_)) => Some(back),
        _ => None,
    }
}

/// Whether the peer has closed `s` within `within` (a read returns 0 or fails).
async fn closed(s: &mut TcpStream, within: Duration) -> bool {
    let mut b = [0u8; 1];
    matches!(timeout(within, s.read(&mut b)).await, Ok(Ok(0) | Err(_)))
}

/// An echo server behind a relay and a connection through it that has echoed once.
async fn connected() -> (Relay, TcpStream, tokio::task::JoinHandle<()>) {
    let (echo, task) = echo_server().await.unwrap();
    let relay = Relay::start(echo).await.unwrap();
    let mut s = TcpStream::connect(relay.addr()).await.unwrap();
    assert!(round_trip(&mut s, b"a", BOUND).await.is_some());
    (relay, s, task)
}

#[tokio::test]
async fn bytes_pass_unchanged_and_delay_adds_to_each_direction() {
    let (echo, _e) = echo_server().await.unwrap();
    let relay = Relay::start(echo).await.unwrap();
    let mut s = TcpStream::connect(relay.addr()).await.unwrap();
    let msg: Vec<u8> = (0..=255u8).cycle().take(5000).collect();
    assert_eq!(round_trip(&mut s, &msg, BOUND).await.unwrap(), msg);
    relay.set(Faults {
        delay: Duration::from_millis(150),
        ..Faults::default()
    });
    let t = Instant::now();
    assert_eq!(round_trip(&mut s, b"ping", BOUND).await.unwrap(), b"ping");
    let rtt = t.elapsed();
    assert!(rtt >= Duration::from_millis(300), "{rtt:?}");
    assert!(rtt < Duration::from_secs(3), "{rtt:?}");
}

#[tokio::test]
async fn a_cut_drops_connections_and_refuses_new_ones_until_it_ends() {
    let (relay, mut s, _e) = connected().await;
    relay.set(Faults {
        cut: true,
        ..Faults::default()
    });
    assert!(
        closed(&mut s, BOUND).await,
        "the open connection survived the cut"
    );
    let mut again = TcpStream::connect(relay.addr()).await.unwrap();
    assert!(
        closed(&mut again, BOUND).await,
        "a new connection was let through"
    );
    relay.set(Faults::default());
    let mut after = TcpStream::connect(relay.addr()).await.unwrap();
    assert_eq!(round_trip(&mut after, b"b", BOUND).await.unwrap(), b"b");
}

#[tokio::test]
async fn a_stall_holds_the_bytes_on_an_open_connection_until_it_ends() {
    let (relay, mut s, _e) = connected().await;
    relay.set(Faults {
        stall: true,
        ..Faults::default()
    });
    s.write_all(b"held").await.unwrap();
    let mut back = [0u8; 4];
    assert!(
        timeout(Duration::from_millis(400), s.read_exact(&mut back))
            .await
            .is_err(),
        "bytes passed a stall"
    );
    relay.set(Faults::default());
    timeout(BOUND, s.read_exact(&mut back))
        .await
        .expect("the stall ended")
        .unwrap();
    assert_eq!(&back, b"held");
}

#[tokio::test]
async fn the_bandwidth_cap_paces_each_direction() {
    let (echo, _e) = echo_server().await.unwrap();
    let relay = Relay::start(echo).await.unwrap();
    relay.set(Faults {
        bytes_per_s: Some(100_000),
        ..Faults::default()
    });
    let mut s = TcpStream::connect(relay.addr()).await.unwrap();
    // 60 kB up at 100 kB/s, then back at 100 kB/s, pipelined: about 0.6 s and a chunk
    let msg = vec![7u8; 60_000];
    let t = Instant::now();
    assert_eq!(round_trip(&mut s, &msg, BOUND).await.unwrap(), msg);
    let took = t.elapsed();
    assert!(took >= Duration::from_millis(550), "{took:?}");
    assert!(took < Duration::from_secs(5), "{took:?}");
}
