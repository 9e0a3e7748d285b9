//! The writer task: what cannot leave at once from the control task (a stream link, a full socket
//! buffer) and the parameter task's replies, packed into batches; the latency log of each tick's
//! batch.

use super::*;

/// What the writer sends: messages in order, one batch (one datagram on UDP) per item; `tick`
/// when they are a control tick's, for the latency log.
pub(super) struct WriteItem {
    pub(super) msgs: Vec<(MavHeader, MavMessage)>,
    pub(super) tick: Option<TickStamp>,
}

/// A control tick's batch: which tick, and when its closing ATTITUDE was received.
#[derive(Debug, Clone, Copy)]
pub(super) struct TickStamp {
    pub(super) seq: u64,
    pub(super) t: f64,
    pub(super) received: Instant,
}

/// Messages the writer packs into one batch at most (a list burst, a tick and its reports).
pub(super) const WRITE_BATCH: usize = 16;

pub(super) async fn writer_task(
    link: Arc<Link>,
    mut rx: mpsc::UnboundedReceiver<WriteItem>,
    log: std_mpsc::Sender<LogMsg>,
    stats: Arc<Stats>,
) {
    while let Some(mut item) = rx.recv().await {
        // What else is already queued goes in the same batch (a tick's batch stays its own).
        let mut ticks: Vec<TickStamp> = item.tick.into_iter().collect();
        while item.msgs.len() < WRITE_BATCH
            && let Ok(more) = rx.try_recv()
        {
            item.msgs.extend(more.msgs);
            ticks.extend(more.tick);
        }
        let handed = Instant::now();
        match link.send_batch(&item.msgs).await {
            Ok(_) => {
                let sent = Instant::now();
                for s in &ticks {
                    record_latency(&log, s, handed, sent);
                }
            }
            Err(e) => {
                if note_send_failure(&stats, &e) {
                    break;
                }
            }
        }
    }
}

/// A tick's batch went out: receipt of its ATTITUDE → handed to the socket, → the call returned.
pub(super) fn record_latency(
    log: &std_mpsc::Sender<LogMsg>,
    s: &TickStamp,
    handed: Instant,
    sent: Instant,
) {
    let ns = |at: Instant| {
        u64::try_from(at.saturating_duration_since(s.received).as_nanos()).unwrap_or(u64::MAX)
    };
    let (call_ns, sent_ns) = (ns(handed), ns(sent));
    let _ = log.send(LogMsg::Latency {
        seq: s.seq,
        t: s.t,
        handed_ns: call_ns,
        sent_ns,
    });
}

/// Count and log a failed send; true when the link is shut down (the writer stops).
pub(super) fn note_send_failure(stats: &Stats, e: &SendError) -> bool {
    stats.send_failures.fetch_add(1, Ordering::Relaxed);
    match e {
        SendError::NotConnected { .. } | SendError::NoPeer { .. } => {
            debug!(error = %e, "not sent");
        }
        SendError::Closed { .. } => return true,
        SendError::Encode { .. } | SendError::Io { .. } => {
            warn!(error = %e, "send failed");
        }
    }
    false
}
