//! DDS Security for a node (SROS2 conventions): which keystore and enclave a participant uses,
//! and who the security plugins refused.
//!
//! * `--keystore DIR` on a node, or ROS 2's `ROS_SECURITY_ENABLE=true` with
//!   `ROS_SECURITY_KEYSTORE=DIR`, turns security on. The node's enclave is
//!   `<DIR>/enclaves/<enclave>`, the enclave `/dumpsim/<role>` unless `--enclave` or
//!   `ROS_SECURITY_ENCLAVE_OVERRIDE` names another. It must hold the six SROS2 files
//!   (`identity_ca.cert.pem`, `cert.pem`, `key.pem`, `permissions_ca.cert.pem`, `governance.p7s`,
//!   `permissions.p7s`); the participant is built with RustDDS's builtin plugins on them.
//! * A missing enclave stops the node (`--keystore`, or `ROS_SECURITY_STRATEGY=Enforce`); under
//!   ROS 2's default `Permissive` strategy the node warns and runs without security, as an rcl node
//!   does.
//! * Refusals: RustDDS does not report a participant it refused through its status events when the
//!   stranger has no security at all, only in its log. [`RefusalLayer`] is a `tracing` layer that
//!   reads the secure-discovery log and keeps, per refused participant (its GUID prefix), the first
//!   reason; it also counts the unprotected RTPS messages dropped. A stranger whose identity another
//!   CA signed is not refused by name either: its handshake never completes. A watcher thread
//!   (`AuthWatch`) reads the participant's status events and keeps each remote participant's last
//!   authentication status. [`refusals`] returns both for the node's report.
//! * Noise: [`NOISE`] lists the RustDDS log lines of a secured participant that are no failure;
//!   the command line leaves them out of the user's view ([`is_noise`]) unless `--log` is given.

use super::keystore;
use super::TransportError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// What to do when the enclave is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and run without security (ROS 2's default for the environment variables).
    Permissive,
}

/// A node's security settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Security {
    /// The keystore root.
    pub keystore: PathBuf,
    /// The enclave, when not the role's default.
    pub enclave: Option<String>,
    /// What a missing enclave does.
    pub strategy: Strategy,
}

fn env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}

impl Security {
    /// Security from a `--keystore` flag (enforced), else from `ROS_SECURITY_ENABLE`,
    /// `ROS_SECURITY_KEYSTORE`, `ROS_SECURITY_STRATEGY`; the enclave from `--enclave`, else
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`. `None`: security off.
    pub fn resolve(
        keystore: Option<&Path>,
        enclave: Option<&str>,
    ) -> Result<Option<Self>, TransportError> {
        let enclave = enclave
            .map(str::to_string)
            .or_else(|| env("ROS_SECURITY_ENCLAVE_OVERRIDE"));
        if let Some(e) = &enclave {
            keystore::check_enclave(e).map_err(|err| TransportError::Security(err.to_string()))?;
        }
        if let Some(k) = keystore {
            return Ok(Some(Self {
                keystore: k.to_path_buf(),
                enclave,
                strategy: Strategy::Enforce,
            }));
        }
        let enabled = match env("ROS_SECURITY_ENABLE").as_deref().map(str::trim) {
            None | Some("false") => false,
            Some("true") => true,
            Some(other) => {
                return Err(TransportError::Env {
                    name: "ROS_SECURITY_ENABLE",
                    value: other.to_string(),
                    allowed: "must be true or false",
                })
            }
        };
        if !enabled {
            return Ok(None);
        }
        let strategy = match env("ROS_SECURITY_STRATEGY").as_deref().map(str::trim) {
            None | Some("Permissive") => Strategy::Permissive,
            Some("Enforce") => Strategy::Enforce,
            Some(other) => {
                return Err(TransportError::Env {
                    name: "ROS_SECURITY_STRATEGY",
                    value: other.to_string(),
                    allowed: "must be Enforce or Permissive",
                })
            }
        };
        let Some(root) = env("ROS_SECURITY_KEYSTORE") else {
            return Err(TransportError::Security(
                "ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set (the keystore folder, e.g. one made by `dumpsim keystore create DIR`)".into(),
            ));
        };
        Ok(Some(Self {
            keystore: PathBuf::from(root),
            enclave,
            strategy,
        }))
    }

    /// The enclave of a node named `dumpsim_<role>`: the override, else `/dumpsim/<role>`.
    pub fn enclave_for(&self, node: &str) -> String {
        self.enclave
            .clone()
            .unwrap_or_else(|| format!("/dumpsim/{}", node.trim_start_matches("dumpsim_")))
    }

    /// The security files of `node`'s enclave; `None` when the enclave is missing and the strategy
    /// is permissive (with a warning).
    pub(super) fn files(
        &self,
        node: &str,
    ) -> Result<Option<rustdds::DomainParticipantSecurityConfigFiles>, TransportError> {
        let enclave = self.enclave_for(node);
        let dir = keystore::enclave_dir(&self.keystore, &enclave);
        let missing: Vec<&str> = ENCLAVE_FILES
            .iter()
            .copied()
            .filter(|f| !dir.join(f).is_file())
            .collect();
        if !missing.is_empty() {
            let what = format!(
                "enclave {enclave} of keystore {}: {} missing from {} (make one with `dumpsim keystore create {}`)",
                self.keystore.display(),
                missing.join(", "),
                dir.display(),
                self.keystore.display()
            );
            return match self.strategy {
                Strategy::Enforce => Err(TransportError::Security(what)),
                Strategy::Permissive => {
                    tracing::warn!("{what}; running WITHOUT DDS security (ROS_SECURITY_STRATEGY=Permissive; set Enforce to refuse)");
                    Ok(None)
                }
            };
        }
        let dir = dir
            .canonicalize()
            .map_err(|e| TransportError::Security(format!("{}: {e}", dir.display())))?;
        tracing::info!(enclave = %enclave, keystore = %self.keystore.display(), "DDS security on");
        Ok(Some(
            rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                dir,
                String::new(),
            ),
        ))
    }
}

/// The files an SROS2 enclave holds.
pub const ENCLAVE_FILES: &[&str] = &[
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// A participant the security plugins refused.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Refusal {
    /// Its GUID prefix (24 hex digits).
    pub participant: String,
    /// Why, as the plugins said it first.
    pub reason: String,
}

static REFUSED: Mutex<BTreeMap<String, String>> = Mutex::new(BTreeMap::new());
/// The last authentication status RustDDS reported per remote participant.
static AUTH: Mutex<BTreeMap<String, String>> = Mutex::new(BTreeMap::new());
static UNPROTECTED: AtomicU64 = AtomicU64::new(0);

/// Participants refused so far in this process, by GUID prefix: the final refusals
/// ([`definite_refusals`]) and those whose authentication began and never completed (their
/// identity was not accepted, e.g. a certificate of another CA): for a node's report at its end.
pub fn refusals() -> Vec<Refusal> {
    refused(true)
}

/// The refusals that are already final while a node runs: those RustDDS logged and the rejected
/// authentications (a handshake still pending is not counted; [`refusals`] names it at the end,
/// when it has never completed).
pub fn definite_refusals() -> Vec<Refusal> {
    refused(false)
}

fn refused(with_pending: bool) -> Vec<Refusal> {
    let mut all = REFUSED.lock().map(|m| m.clone()).unwrap_or_default();
    if let Ok(auth) = AUTH.lock() {
        for (p, status) in auth.iter() {
            let reason = match status.as_str() {
                "Authenticated" | "Unauthenticated" => continue,
                "Rejected" => "authentication rejected",
                _ if !with_pending => continue,
                _ => "authentication never completed (an identity this keystore's CA did not sign)",
            };
            all.entry(p.clone()).or_insert_with(|| reason.to_string());
        }
    }
    all.into_iter()
        .map(|(participant, reason)| Refusal {
            participant,
            reason,
        })
        .collect()
}

/// Reads a participant's authentication events in the background (RustDDS reports them on its
/// status channel, which nothing else here reads) until dropped.
pub(super) struct AuthWatch {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl AuthWatch {
    pub(super) fn start(listener: rustdds::DomainParticipantStatusListener) -> Self {
        use rustdds::{DomainParticipantStatusEvent as E, StatusEvented};
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("dds-auth-watch".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    while let Some(ev) = listener.try_recv_status() {
                        if let E::Authentication {
                            participant,
                            status,
                        } = ev
                        {
                            if let Ok(mut m) = AUTH.lock() {
                                m.insert(format!("{participant:?}"), format!("{status:?}"));
                            }
                        }
                    }
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
            })
            .ok();
        Self { stop, thread }
    }
}

impl Drop for AuthWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Unprotected RTPS messages dropped so far (a participant without security talking into a
/// protected domain).
pub fn unprotected_dropped() -> u64 {
    UNPROTECTED.load(Ordering::Relaxed)
}

/// The first run of 24 hexadecimal digits in `text` (how RustDDS prints a GUID prefix).
fn guid_prefix(text: &str) -> Option<&str> {
    let b = text.as_bytes();
    let mut start = 0;
    for (i, c) in b.iter().enumerate() {
        if !c.is_ascii_hexdigit() {
            start = i + 1;
        } else if i + 1 - start == 24 && b.get(i + 1).is_none_or(|n| !n.is_ascii_hexdigit()) {
            return Some(&text[start..=i]);
        }
    }
    None
}

/// Reads one secure-discovery log line: a refusal gives `(participant, reason)`.
pub fn refusal_in(message: &str) -> Option<(String, String)> {
    let refused = message.contains("not matching with it")
        || message.contains("Rejecting")
        || message.contains("Failed to validate the identity")
        || message.contains("did not pass")
        || (message.contains("handshake") && message.contains("failed"));
    if !refused {
        return None;
    }
    let p = guid_prefix(message)?;
    let reason = if message.contains("incompatible Security") {
        "no DDS security, or security of another kind (no identity certificate of this run)"
            .to_string()
    } else if message.contains("Failed to validate the identity") {
        format!("identity not valid for this keystore's CA: {message}")
    } else if message.contains("Certificate signature verification failure") {
        "its identity certificate is not signed by this keystore's CA".to_string()
    } else {
        message.to_string()
    };
    Some((p.to_string(), reason))
}

/// A `tracing` layer that keeps the refusals RustDDS logs (see the module docs). Give it the
/// targets `rustdds::discovery::secure_discovery` and `rustdds::rtps::message_receiver` at info.
pub struct RefusalLayer;

struct Message(String);

impl tracing::field::Visit for Message {
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        if field.name() == "message" {
            self.0 = value.to_string();
        }
    }
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLayer {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        let mut m = Message(String::new());
        event.record(&mut m);
        if m.0.contains("Received an unprotected message") {
            UNPROTECTED.fetch_add(1, Ordering::Relaxed);
        } else if let Some((p, reason)) = refusal_in(&m.0) {
            if let Ok(mut map) = REFUSED.lock() {
                map.entry(p).or_insert(reason);
            }
        }
    }
}

/// RustDDS log lines that are no failure of the run, kept out of the user's view ([`is_noise`])
/// (`--log` shows everything):
/// * a stranger's packets in a protected domain (one "unprotected message" each; counted instead);
/// * the first messages between two secured endpoints before their keys are exchanged (sending
///   and reading fail until the crypto handles exist; reliability resends them);
/// * readers and writers removed at shutdown when the event loop's queue is full.
pub const NOISE: &[&str] = &[
    "Received an unprotected message",
    "Could not find a remote EndpointCryptoHandle",
    "Encoding failed: SecurityError",
    "Could not find EndpointSecurityAttributes",
    "TrySendError::Full",
];

/// Whether a formatted log line is one of the [`NOISE`] lines of RustDDS.
pub fn is_noise(line: &str) -> bool {
    line.contains("rustdds") && NOISE.iter().any(|n| line.contains(n))
}

/// The refusals as lines for a report; empty when nobody was refused.
pub fn refusal_report() -> Vec<String> {
    let r = refusals();
    let mut lines = Vec::new();
    if !r.is_empty() {
        lines.push(format!("DDS security refused {} participant(s):", r.len()));
        for x in &r {
            lines.push(format!("  {}: {}", x.participant, x.reason));
        }
    }
    let n = unprotected_dropped();
    if n > 0 {
        lines.push(format!(
            "DDS security dropped {n} unprotected message(s) (a participant without security on this domain)"
        ));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_read_from_the_secure_discovery_log() {
        let m = "Remote participant has incompatible Security, not matching with it. Remote guid: GUID {010f1a2b3c4d5e6f70819203 EntityId::PARTICIPANT}";
        let (p, reason) = refusal_in(m).unwrap();
        assert_eq!(p, "010f1a2b3c4d5e6f70819203");
        assert!(reason.contains("no DDS security"));
        let m = "Failed to validate the identity of the remote participant 0a0b0c0d0e0f101112131415. Info: bad signature";
        assert_eq!(refusal_in(m).unwrap().0, "0a0b0c0d0e0f101112131415");
        assert!(
            refusal_in("Authenticated successfully Participant 0a0b0c0d0e0f101112131415").is_none()
        );
        let m = "Replying to a handshake request failed: Security exception: Certificate signature verification failure: CertificateSignatureVerificationFailed. Remote guid prefix: abcdf268dc50e834c44445be";
        let (p, reason) = refusal_in(m).unwrap();
        assert_eq!(p, "abcdf268dc50e834c44445be");
        assert!(reason.contains("not signed by this keystore's CA"));
        // 25 hex digits is not a prefix.
        assert!(refusal_in("Rejecting 0a0b0c0d0e0f1011121314151").is_none());
    }
}
