//! The network link's pieces both ends share (feature `remote`): the Zenoh configurations of the
//! mothership's hub and of a remote worker, the key files, and the reliable stream that carries
//! events up and commands down ([`Outbox`], [`Inbox`]). The frames are [`crate::wire`].
//!
//! Zenoh 1.x, TCP only, peer mode, no scouting (no multicast, no gossip): a remote worker
//! connects to the endpoint it is given and nowhere else, and keeps trying every
//! [`RETRY_PERIOD_MS`] while the link is down. It authenticates with Zenoh's user/password
//! handshake (an HMAC over a nonce: the password never crosses the wire; the traffic itself is
//! not encrypted — see the README). On the hub, access control lets user `W` put only on
//! `skimmer/fleet/W/up` and hear only `skimmer/fleet/W/down`, and nothing else.

use std::collections::VecDeque;
use std::path::Path;

/// Tracing directives that quiet Zenoh's warnings, at every start, that gossip is off and that
/// its scouting delay ran out before a peer was found (both by design: the endpoints are
/// explicit, and the link says itself when it is up or down).
pub const QUIET_ZENOH: [&str; 2] = [
    "zenoh::net::routing::hat::peer=error",
    "zenoh::net::runtime::orchestrator=error",
];

/// What a reliable stream's sender has not had acknowledged it sends again this often (and with
/// every new item): both ends, events up and commands down.
pub const RESEND_PERIOD: std::time::Duration = std::time::Duration::from_millis(250);

/// While the link is down, a worker tries to connect again this often [ms].
pub const RETRY_PERIOD_MS: u64 = 250;
/// A Zenoh session with no traffic from its peer for this long is closed (and retried) [ms]: a
/// stalled but open connection is given up after it.
pub const LEASE_MS: u64 = 3000;

/// A key-file problem.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// the file cannot be read
    #[error("cannot read key file {path}: {why}")]
    Read {
        /// the file
        path: String,
        /// the I/O error
        why: String,
    },
    /// a line is not `user:password`
    #[error("{path}:{line}: expected `user:password` (both non-empty)")]
    Syntax {
        /// the file
        path: String,
        /// 1-based line
        line: usize,
    },
    /// what the caller needs is not in it
    #[error("{0}")]
    Missing(String),
}

/// The `user:password` lines of a key file (Zenoh's dictionary format; blank lines and lines
/// starting with `#` are skipped).
pub fn read_keys(path: &Path) -> Result<Vec<(String, String)>, KeyError> {
    let text = std::fs::read_to_string(path).map_err(|e| KeyError::Read {
        path: path.display().to_string(),
        why: e.to_string(),
    })?;
    let mut keys = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        match line.split_once(':') {
            Some((u, p)) if !u.trim().is_empty() && !p.trim().is_empty() => {
                keys.push((u.trim().to_string(), p.trim().to_string()));
            }
            _ => {
                return Err(KeyError::Syntax {
                    path: path.display().to_string(),
                    line: i + 1,
                });
            }
        }
    }
    Ok(keys)
}

fn json_str(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

fn insert(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), String> {
    c.insert_json5(key, value)
        .map_err(|e| format!("zenoh config {key} = {value}: {e}"))
}

/// Peer mode, no scouting, no listener, TCP only, endless connect retries.
fn base() -> Result<zenoh::Config, String> {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""peer""#),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
        ("listen/endpoints", "[]"),
        ("connect/timeout_ms", "-1"),
        ("connect/exit_on_failure", "false"),
        ("transport/link/tx/lease", &LEASE_MS.to_string()),
    ] {
        insert(&mut c, k, v)?;
    }
    insert(
        &mut c,
        "connect/retry",
        &format!(
            "{{ period_init_ms: {RETRY_PERIOD_MS}, period_max_ms: {RETRY_PERIOD_MS}, \
             period_increase_factor: 1 }}"
        ),
    )?;
    Ok(c)
}

/// The mothership's hub: listens on `endpoint` (e.g. `tcp/0.0.0.0:7447`), admits the users of
/// the key file `keys`, and lets each of `workers` (its user name) put on its own uplink and
/// hear its own downlink only.
pub fn hub_config(
    endpoint: &str,
    keys: &Path,
    workers: &[String],
) -> Result<zenoh::Config, String> {
    let mut c = base()?;
    insert(
        &mut c,
        "listen/endpoints",
        &format!("[{}]", json_str(endpoint)),
    )?;
    insert(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        &json_str(&keys.display().to_string()),
    )?;
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for (i, w) in workers.iter().enumerate() {
        let (up, down) = (crate::wire::up_key(w), crate::wire::down_key(w));
        // each direction needs two rules: the message, and the subscriber declaration that
        // lets the publisher's side know someone listens
        let mine = [
            ("up_in", "ingress", "put", &up),
            ("up_out", "egress", "declare_subscriber", &up),
            ("down_in", "ingress", "declare_subscriber", &down),
            ("down_out", "egress", "put", &down),
        ];
        let mut ids = Vec::new();
        for (name, flow, msg, key) in mine {
            let id = format!("{name}_{i}");
            rules.push(serde_json::json!({
                "id": id, "permission": "allow", "flows": [flow], "messages": [msg],
                "key_exprs": [key],
            }));
            ids.push(id);
        }
        subjects.push(serde_json::json!({ "id": format!("user_{i}"), "usernames": [w] }));
        policies.push(serde_json::json!({ "rules": ids, "subjects": [format!("user_{i}")] }));
    }
    let acl = serde_json::json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    });
    insert(&mut c, "access_control", &acl.to_string())?;
    Ok(c)
}

/// A remote worker: connects to `endpoint` as `user` with `password`.
pub fn worker_config(endpoint: &str, user: &str, password: &str) -> Result<zenoh::Config, String> {
    let mut c = base()?;
    insert(
        &mut c,
        "connect/endpoints",
        &format!("[{}]", json_str(endpoint)),
    )?;
    insert(&mut c, "transport/auth/usrpwd/user", &json_str(user))?;
    insert(
        &mut c,
        "transport/auth/usrpwd/password",
        &json_str(password),
    )?;
    Ok(c)
}

/// A session id for a process's link: new at every start, so that the other end knows a
/// restart (its sequence numbers start again) from a reconnection.
pub fn new_session() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(crate::shm::unix_ns());
    h.write_u32(std::process::id());
    h.finish().max(1)
}

/// The sending end of a reliable stream: what was sent and not yet acknowledged, in `seq`
/// order. Whenever it sends, it sends all of it again first (the receiver takes only what is
/// newer than what it has), so a frame lost in a cut is made good by the next one, in order.
#[derive(Debug)]
pub struct Outbox<T> {
    items: VecDeque<(u64, T)>,
    /// most items kept (past it the oldest go, counted in `dropped`)
    cap: usize,
    /// items given up for lack of room
    pub dropped: u64,
}

impl<T> Outbox<T> {
    /// An empty outbox that keeps at most `cap` items.
    pub fn new(cap: usize) -> Self {
        Self {
            items: VecDeque::new(),
            cap: cap.max(1),
            dropped: 0,
        }
    }

    /// Queues `item` numbered `seq` (which must grow; an item not newer than the last is
    /// ignored: a replay of what is already queued or acknowledged).
    pub fn push(&mut self, seq: u64, item: T) {
        if self.items.back().is_some_and(|(s, _)| *s >= seq) {
            return;
        }
        if self.items.len() == self.cap {
            self.items.pop_front();
            self.dropped += 1;
        }
        self.items.push_back((seq, item));
    }

    /// The other end has everything up to and including `seq`.
    pub fn ack(&mut self, seq: u64) {
        while self.items.front().is_some_and(|(s, _)| *s <= seq) {
            self.items.pop_front();
        }
    }

    /// Keeps only the items for which `keep` holds (e.g. drops commands too old to act on).
    pub fn retain(&mut self, mut keep: impl FnMut(&T) -> bool) {
        self.items.retain(|(_, t)| keep(t));
    }

    /// What is not acknowledged yet, oldest first.
    pub fn pending(&self) -> impl Iterator<Item = &T> {
        self.items.iter().map(|(_, t)| t)
    }

    /// Items not acknowledged.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Nothing waits for an acknowledgement.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// The receiving end of a reliable stream: takes each item once, in order, and says how far it
/// has got (the `ack` of the frames it sends back).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Inbox {
    /// the sender's session (0: none yet)
    pub session: u64,
    /// the newest seq taken
    pub last: u64,
}

impl Inbox {
    /// Whether to take item `seq` of sender session `session`: a new session starts the count
    /// again; an item not newer than the last taken is a replay, not taken.
    pub fn accept(&mut self, session: u64, seq: u64) -> bool {
        self.saw(session);
        if seq > self.last {
            self.last = seq;
            true
        } else {
            false
        }
    }

    /// Notes sender session `session` (any frame of the sender's): a new one starts the count
    /// again. Returns whether it was new.
    pub fn saw(&mut self, session: u64) -> bool {
        let new = session != self.session;
        if new {
            self.session = session;
            self.last = 0;
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_outbox_keeps_what_is_not_acknowledged_in_order() {
        let mut o = Outbox::new(3);
        for s in 1..=3 {
            o.push(s, s * 10);
        }
        o.push(2, 99); // a replay: ignored
        assert_eq!(o.pending().copied().collect::<Vec<_>>(), [10, 20, 30]);
        o.ack(2);
        assert_eq!(o.pending().copied().collect::<Vec<_>>(), [30]);
        o.push(4, 40);
        o.push(5, 50);
        o.push(6, 60); // past the cap: the oldest goes, counted
        assert_eq!(o.pending().copied().collect::<Vec<_>>(), [40, 50, 60]);
        assert_eq!(o.dropped, 1);
        o.retain(|v| *v != 50);
        assert_eq!(o.len(), 2);
        o.ack(100);
        assert!(o.is_empty());
    }

    #[test]
    fn an_inbox_takes_each_once_and_starts_again_for_a_new_session() {
        let mut i = Inbox::default();
        assert!(i.accept(7, 1));
        assert!(i.accept(7, 2));
        assert!(!i.accept(7, 2));
        assert!(!i.accept(7, 1));
        assert!(i.accept(7, 5));
        assert_eq!(i.last, 5);
        // the sender restarted: its numbers start again
        assert!(i.accept(8, 1));
        assert!(i.saw(9));
        assert!(!i.saw(9));
        assert_eq!((i.session, i.last), (9, 0));
    }

    #[test]
    fn key_files_are_read_and_checked() {
        let dir = std::env::temp_dir().join(format!("skimmer-keys-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("ok");
        std::fs::write(&ok, "# fleet keys\nr2: secret\n\nr3:pa:ss\n").unwrap();
        assert_eq!(
            read_keys(&ok).unwrap(),
            [
                ("r2".to_string(), "secret".to_string()),
                ("r3".to_string(), "pa:ss".to_string())
            ]
        );
        let bad = dir.join("bad");
        std::fs::write(&bad, "r2:secret\nr3\n").unwrap();
        assert!(matches!(
            read_keys(&bad),
            Err(KeyError::Syntax { line: 2, .. })
        ));
        assert!(matches!(
            read_keys(&dir.join("none")),
            Err(KeyError::Read { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn configs_are_accepted_by_zenoh() {
        let keys = std::path::Path::new("/nonexistent/keys");
        hub_config("tcp/127.0.0.1:7447", keys, &["r2".into(), "w1".into()]).unwrap();
        worker_config("tcp/127.0.0.1:7447", "r2", "se\"cret").unwrap();
    }
}
