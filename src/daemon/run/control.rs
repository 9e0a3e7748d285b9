//! The control task: receives from the link, stamps and logs each message, feeds the core, sends a
//! tick's commands and reports at once, runs the core's timers, and stops with neutral fins.

use super::writer::{note_send_failure, record_latency};
use super::*;

/// Where the control task's results go.
pub(super) struct Wiring {
    pub(super) link: Arc<Link>,
    pub(super) write: mpsc::UnboundedSender<WriteItem>,
    pub(super) params: mpsc::UnboundedSender<ParamInput>,
    pub(super) log: std_mpsc::Sender<LogMsg>,
    pub(super) stats: Arc<Stats>,
    pub(super) tlog_on: Arc<AtomicBool>,
}

/// The one task on the hot path: receives from the link, stamps each message (Instant), copies
/// it to the .tlog, hands PARAM_* and FTP to the parameter task and the rest to the core, and
/// sends the core's commands itself, at once, where the link can do that without waiting
/// (UDP): ATTITUDE in → fins out without a hop between tasks.
pub(super) async fn control_task(
    mut core: Core,
    mut notifier: crate::daemon::notify::Notifier,
    w: Wiring,
    mut store_rx: mpsc::UnboundedReceiver<ParamStore>,
    mut stop: watch::Receiver<bool>,
) {
    let start = Instant::now();
    let wall = |at: Instant| at.saturating_duration_since(start).as_secs_f64();
    let at_wall =
        |w: f64| tokio::time::Instant::from_std(start + Duration::from_secs_f64(w.max(0.0)));
    let mut out = Out::default();
    // The timer sleeps until the core's next duty (Core::next_timer), not at a fixed rate.
    let mut next_timer = 0.0f64;
    let mut next_signing_save = 0.0f64;
    let timer = tokio::time::sleep_until(at_wall(next_timer));
    tokio::pin!(timer);
    // One stop future for the whole loop, not a new one (and a new waiter) per message.
    let stopped = stop.wait_for(|&s| s);
    tokio::pin!(stopped);
    loop {
        tokio::select! {
            biased;
            _ = &mut stopped => break,
            r = w.link.recv_signed() => {
                let Ok(frame) = r else { break };
                let at = Instant::now();
                if !w.take(&mut core, at, wall(at), frame, &mut out) {
                    break;
                }
                // A message may bring a duty forward (a request sent, data that will age).
                next_timer = next_timer.min(core.next_timer(wall(at)));
            }
            s = store_rx.recv() => {
                if let Some(s) = s {
                    core.queue_params(s);
                    // Applied by the next tick, or by the timer soon if no tick runs.
                    next_timer = next_timer.min(wall(Instant::now()) + 0.02);
                }
            }
            () = &mut timer => {
                let now = wall(Instant::now());
                for text in w.link.take_reports() {
                    core.announce(Level::Warn, &text, &mut out);
                }
                let stats = w.link.stats();
                core.on_line_counts(stats.rx_bytes, stats.tx_bytes, &mut out);
                if now >= next_signing_save {
                    w.save_signing_timestamp();
                    next_signing_save = now + signing_clock::SAVE_EVERY;
                }
                core.on_timer(now, &mut out);
                w.dispatch(&core, &mut out, None);
                next_timer = core.next_timer(now);
                // A fired timer stays ready until reset, even to the same deadline.
                timer.as_mut().reset(at_wall(next_timer));
            }
        }
        // The loop went round: systemd's watchdog (a no-op outside systemd, and between
        // pings); the timer wakes the loop at least once per ping period.
        let now = Instant::now();
        notifier.alive(now);
        if let Some(every) = notifier.watchdog() {
            next_timer = next_timer.min(wall(now) + every.as_secs_f64());
        }
        if timer.deadline() != at_wall(next_timer) {
            timer.as_mut().reset(at_wall(next_timer));
        }
    }
    notifier.stopping();
    // Stopping: neutral, and wait a little for the autopilot to acknowledge it.
    if core.shutdown(wall(Instant::now()), &mut out) {
        w.dispatch(&core, &mut out, None);
        for round in 0..3 {
            let deadline = tokio::time::Instant::now() + Duration::from_millis(150);
            while core.outputs_in_flight() > 0 {
                match tokio::time::timeout_at(deadline, w.link.recv_signed()).await {
                    Ok(Ok((h, msg, signed))) => {
                        if Core::wants(&msg) {
                            core.on_signed_message(
                                wall(Instant::now()),
                                &h,
                                &msg,
                                signed,
                                &mut out,
                            );
                            w.dispatch(&core, &mut out, None);
                        }
                    }
                    Ok(Err(_)) | Err(_) => break,
                }
            }
            if core.outputs_in_flight() == 0 && round > 0 {
                break;
            }
            core.resend_neutral(wall(Instant::now()), &mut out);
            w.dispatch(&core, &mut out, None);
        }
    }
    w.save_signing_timestamp();
    w.stats
        .state
        .store(State::Idle.param_value() as u8, Ordering::Relaxed);
}

impl Wiring {
    fn save_signing_timestamp(&self) {
        if let Some(ts) = self.link.signing_timestamp() {
            let _ = self.log.send(LogMsg::SigningTimestamp(ts));
        }
    }

    /// One received message, to the tlog and to its handler; false when the parameter task
    /// is gone (the daemon is stopping).
    fn take(
        &self,
        core: &mut Core,
        at: Instant,
        now: f64,
        (h, msg, signed): (MavHeader, MavMessage, bool),
        out: &mut Out,
    ) -> bool {
        let h = &h;
        if self.tlog_on.load(Ordering::Relaxed) {
            let _ = self.log.send(LogMsg::Tlog {
                unix_us: unix_micros(SystemTime::now()),
                header: *h,
                msg: Box::new(msg.clone()),
            });
        }
        match route(&msg) {
            Route::Params => {
                if !core.admits(h, &msg, signed, out) {
                    self.dispatch(core, out, None);
                    return true;
                }
                return self.params.send(ParamInput::Msg(*h, Box::new(msg))).is_ok();
            }
            Route::Core => {
                let m = msg;
                core.on_signed_message(now, h, &m, signed, out);
                if out.tick.is_some() {
                    // The tick's reports share its batch.
                    core.reports(now, out);
                }
                self.dispatch(core, out, Some(at));
            }
            Route::Dropped => {
                core.on_dropped(now, h, msg.message_id(), signed, out);
                if !out.send.is_empty() {
                    self.dispatch(core, out, None);
                }
            }
        }
        true
    }

    /// Send everything in `out` (at once where the link can, else through the writer) and
    /// hand the rest to the parameter task and the logger.
    fn dispatch(&self, core: &Core, out: &mut Out, received: Option<Instant>) {
        let tick = match (received, out.tick, out.send.iter().any(|o| o.from_tick)) {
            (Some(received), Some(seq), true) => Some(TickStamp {
                seq,
                t: out.rows.last().map_or(f64::NAN, |r| r.t),
                received,
            }),
            _ => None,
        };
        if !out.send.is_empty() {
            let msgs: Vec<(MavHeader, MavMessage)> = out
                .send
                .drain(..)
                .map(|Outgoing { header, msg, .. }| (header, msg))
                .collect();
            let handed = Instant::now();
            match self.link.try_send_now(&msgs) {
                Some(Ok(_)) => {
                    if let Some(s) = &tick {
                        record_latency(&self.log, s, handed, Instant::now());
                    }
                }
                Some(Err(e)) => {
                    note_send_failure(&self.stats, &e);
                }
                None => {
                    let _ = self.write.send(WriteItem { msgs, tick });
                }
            }
        }
        for n in out.notices.drain(..) {
            log_notice(&n);
        }
        for c in out.params.drain(..) {
            let _ = self.params.send(ParamInput::Cmd(c));
        }
        for r in out.rows.drain(..) {
            let _ = self.log.send(LogMsg::Row(Box::new(r)));
        }
        if out.tick.take().is_some() {
            self.stats.ticks.store(core.ticks(), Ordering::Relaxed);
        }
        self.stats
            .state
            .store(core.state().param_value() as u8, Ordering::Relaxed);
    }
}
