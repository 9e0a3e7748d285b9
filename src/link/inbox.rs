//! What a connection has decoded and not yet handed out, with the signing verdict applied:
//! shared by the daemon's UDP socket and its byte streams (serial, TCP), so every link signs
//! and checks alike. With a key, forged and replayed frames are dropped (and reported), the
//! rest are delivered marked signed or unsigned, for the daemon to decide (`signing.rs`).
//! The reports the connection has for the ground station (the pin's, the verifier's, a
//! stream's damaged frames) wait here too, for [`Inbox::take_reports`].

use super::frame::{Decoded, FrameEncoder, Signer};
use super::signing::{Checked, SigningKey, Verifier, timestamp_at};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::collections::VecDeque;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Instant, SystemTime};

/// A message ready for `recv`, and whether it was validly signed.
pub type Delivered = (MavHeader, MavMessage, bool);

#[derive(Debug)]
pub struct Inbox {
    frames: Mutex<VecDeque<Delivered>>,
    verifier: Option<Mutex<Verifier>>,
    reports: Mutex<Vec<String>>,
    started: Instant,
}

pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Default for Inbox {
    fn default() -> Self {
        Self {
            frames: Mutex::new(VecDeque::new()),
            verifier: None,
            reports: Mutex::new(Vec::new()),
            started: Instant::now(),
        }
    }
}

impl Inbox {
    /// Check every frame received against `key` (`now`: our signing timestamp at start).
    pub fn with_verifier(mut self, key: SigningKey, now: u64) -> Self {
        self.verifier = Some(Mutex::new(Verifier::new(key, now)));
        self
    }

    /// Queue the frames of `decoded` (spans into `bytes`), each checked against the key if
    /// there is one; returns how many were queued. Leaves `decoded` empty.
    pub fn deliver(&self, bytes: &[u8], decoded: &mut Vec<Decoded>) -> usize {
        let mut frames = lock(&self.frames);
        let Some(verifier) = &self.verifier else {
            let n = decoded.len();
            frames.extend(decoded.drain(..).map(|d| (d.header, d.msg, false)));
            return n;
        };
        let mut verifier = lock(verifier);
        let mut delivered = 0;
        for d in decoded.drain(..) {
            let (checked, report) = verifier.check(
                &bytes[d.span.clone()],
                d.header.system_id,
                d.header.component_id,
                self.started.elapsed(),
            );
            if let Some(text) = report {
                self.report(text);
            }
            if checked != Checked::Dropped {
                frames.push_back((d.header, d.msg, checked == Checked::Signed));
                delivered += 1;
            }
        }
        delivered
    }

    pub fn pop(&self) -> Option<Delivered> {
        lock(&self.frames).pop_front()
    }

    /// Something for the ground station.
    pub fn report(&self, text: String) {
        lock(&self.reports).push(text);
    }

    /// The reports since the last call, with the verifier's pending one once it is due (a
    /// burst said once [`super::signing::REPORT_EVERY`] has passed even if no further frame
    /// is dropped).
    pub fn take_reports(&self) -> Vec<String> {
        let mut reports = std::mem::take(&mut *lock(&self.reports));
        if let Some(verifier) = &self.verifier {
            reports.extend(lock(verifier).flush(self.started.elapsed()));
        }
        reports
    }

    /// Seconds since the connection opened (the clock of its reports).
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

/// Both sides of a connection's framing: the encoder (our sequence counter, the signer) and
/// the inbox (the verifier), set up for signing together.
#[derive(Debug, Default)]
pub struct Framing {
    pub encoder: Mutex<FrameEncoder>,
    pub inbox: Inbox,
}

impl Framing {
    /// Sign what is sent with `key` as link `link_id`, timestamps from `floor` up (and the
    /// clock), and check what is received.
    pub fn with_signing(mut self, key: SigningKey, link_id: u8, floor: u64) -> Self {
        let now = timestamp_at(SystemTime::now());
        lock(&self.encoder).set_signer(Some(Signer::new(key.clone(), link_id, floor.max(now))));
        self.inbox = self.inbox.with_verifier(key, now);
        self
    }

    /// The next signing timestamp, to persist (`None` without a key).
    pub fn signing_timestamp(&self) -> Option<u64> {
        lock(&self.encoder).signer_mut().map(|s| s.next_timestamp())
    }

    /// The encoder, its signer's clock brought up to now: ready to number and sign a batch.
    pub fn encoder(&self) -> MutexGuard<'_, FrameEncoder> {
        let mut encoder = lock(&self.encoder);
        if let Some(s) = encoder.signer_mut() {
            s.advance_to(timestamp_at(SystemTime::now()));
        }
        encoder
    }
}
