//! The core's telemetry input: samples stamped in vehicle time, gaps, rates, reboots, the
//! autopilot's adoption and what is asked of it then (streams, the GCS check, its depth
//! zero).

use super::*;

impl Core {
    pub(super) fn on_sample(&mut self, wall: f64, sample: Sample, out: &mut Out) {
        match sample {
            Sample::Attitude { ms, attitude } => {
                let Some(t) = self.stamp(wall, Source::Attitude, ms, out) else {
                    return;
                };
                let prev_wall = self.attitude.wall.replace(wall);
                self.note_gap(self.attitude.t, t);
                self.attitude.t = Some(t);
                self.attitude.repeats.sample(t, attitude);
                self.pilot.estimator_mut().on_attitude(t, attitude);
                if let Some(rate) = self.attitude.rate.sample(t) {
                    self.check_rate(wall, 0, "ATTITUDE", rate, out);
                }
                let closes = self.ticks.closes(t);
                let stale = self.backlog_age(t, wall, prev_wall);
                // The pace is measured on samples as they come, not on a backlog's (its first
                // sample would read slow, the rest fast, for a window each), whether or not
                // they close a tick (a stream faster than DH_RATE_HZ).
                if stale.is_none() && self.backlog.is_none() {
                    self.pace.sample(wall, t);
                }
                match stale.filter(|_| closes) {
                    Some((age, fast)) => {
                        let b = self.backlog.get_or_insert(Backlog {
                            skipped: 0,
                            oldest: 0.0,
                            first: (t, wall),
                            slow: false,
                        });
                        b.skipped += 1;
                        b.oldest = b.oldest.max(age);
                        b.slow = !fast;
                    }
                    None if closes => {
                        self.end_backlog(t, wall, out);
                        self.tick(t, wall, out);
                        self.tick_anchor = Some((t, wall, self.pace.get()));
                    }
                    None => {}
                }
            }
            Sample::Pressure { ms, hpa } => {
                let Some(t) = self.stamp(wall, Source::Depth, ms, out) else {
                    return;
                };
                self.depth.wall = Some(wall);
                self.count_depth(wall, t, out);
                self.depth.repeats.sample(t, hpa);
                if self.pilot.estimator().surface_hpa().is_none() {
                    if !self.may_calibrate(out) {
                        return;
                    }
                    self.pilot.estimator_mut().on_pressure(t, hpa);
                    if let Some(p) = self.pilot.estimator().surface_hpa() {
                        self.note(
                            Level::Info,
                            &format!("surface pressure calibrated: {p:.2} hPa"),
                            true,
                            out,
                        );
                    }
                    return;
                }
                self.pilot.estimator_mut().on_pressure(t, hpa);
            }
            Sample::Depth { ms, z } => {
                let t = match ms {
                    Some(ms) => match self.stamp(wall, Source::Depth, ms, out) {
                        Some(t) => t,
                        None => return,
                    },
                    None => match self.clock.latest() {
                        Some(t) => t,
                        None => return,
                    },
                };
                self.depth.wall = Some(wall);
                self.count_depth(wall, t, out);
                self.depth.repeats.sample(t, z);
                self.pilot.estimator_mut().on_depth(t, z);
            }
            Sample::Range { ms, m } => {
                if let Some(t) = self.stamp(wall, Source::Range, ms, out) {
                    self.pilot.estimator_mut().on_range(t, m);
                }
            }
            Sample::VelocityNed { ms, v } => {
                if let Some(t) = self.stamp(wall, Source::Velocity, ms, out) {
                    self.pilot.estimator_mut().on_velocity_ned(t, v);
                }
            }
            Sample::AutopilotDepth { ms, z } => {
                if let Some(t) = self.stamp(wall, Source::Position, ms, out) {
                    self.pilot.estimator_mut().on_autopilot_depth(t, z);
                    let (offset, samples) = self.pilot.estimator().alignment();
                    if samples == ALIGN_REPORT_AFTER {
                        self.note(
                            Level::Info,
                            &format!(
                                "depth aligned to the autopilot's own (GLOBAL_POSITION_INT): {:+.1} cm from its barometer's zero",
                                100.0 * offset
                            ),
                            false,
                            out,
                        );
                    }
                }
            }
        }
    }

    /// A stream's sample at `t` after one at `prev`: a gap longer than DH_FS_TIMEOUT means
    /// the data was stale in between, even if nobody looked.
    pub(super) fn note_gap(&mut self, prev: Option<f64>, t: f64) {
        if let Some(p) = prev {
            let gap = t - p;
            if gap > self.settings.fs_timeout {
                self.gap = Some(self.gap.map_or(gap, |g| g.max(gap)));
            }
        }
    }

    pub(super) fn count_depth(&mut self, wall: f64, t: f64, out: &mut Out) {
        self.note_gap(self.depth.t, t);
        self.depth.t = Some(t);
        if let Some(rate) = self.depth.rate.sample(t) {
            let name = self.settings.depth_src.name();
            self.check_rate(wall, 1, name, rate, out);
        }
    }

    /// Vehicle time of a sample; handles a reboot first.
    pub(super) fn stamp(
        &mut self,
        wall: f64,
        source: Source,
        ms: u32,
        out: &mut Out,
    ) -> Option<f64> {
        match self.clock.observe(source, ms) {
            Stamp::Time(t) => Some(t),
            Stamp::Reboot(t) => {
                self.vehicle_restarted(wall, "autopilot rebooted (time_boot_ms went back)", out);
                Some(t)
            }
            Stamp::Late | Stamp::Repeat => {
                self.dropped_samples += 1;
                None
            }
        }
    }

    /// How old (vehicle s) a sample closing a tick is, when it comes out of a backlog, and
    /// whether it came fast (after the stall's gap, or back to back): the daemon or its link
    /// stalled, and the samples buffered meanwhile arrive older than DH_FS_TIMEOUT by the
    /// vehicle time the wall clock says has passed since the last tick — the first after the
    /// stall's gap, the rest back to back (within a quarter of a tick's wall time). A reader
    /// preempted mid-backlog (a loaded machine) makes one pair of them come slower: one such
    /// sample is bridged while the backlog as a whole still covers vehicle time faster than
    /// twice the pace; a second in a row ends it. No command is made on those: the tick waits
    /// for the newest. Samples that come at their usual spacing are never skipped, however
    /// late, but for that one (the vehicle's clock slowed or paused: the next tick
    /// re-anchors). A backlog lasts at most DH_FS_TIMEOUT of wall time (a queue drains in
    /// milliseconds; samples still "late" by then are a vehicle clock that slowed by more
    /// than the pace anchored before, each after a "gap": the hold must not stop ticking).
    fn backlog_age(&self, t: f64, wall: f64, prev_wall: Option<f64>) -> Option<(f64, bool)> {
        let (t0, w0, pace) = self.tick_anchor?;
        let pace = pace.max(1e-3);
        let timeout = self.settings.fs_timeout;
        let age = t0 + (wall - w0) * pace - t;
        let overlong = self
            .backlog
            .as_ref()
            .is_some_and(|b| wall - b.first.1 > timeout);
        if age <= timeout || overlong {
            return None;
        }
        let since = prev_wall.map_or(f64::INFINITY, |p| wall - p);
        let burst = since < 0.25 * self.ticks.period() / pace;
        let after_gap = since > timeout / pace;
        let fast = burst || after_gap;
        let bridged = self.backlog.as_ref().is_some_and(|b| {
            let (t1, w1) = b.first;
            !b.slow && t - t1 > 2.0 * pace * (wall - w1)
        });
        (fast || bridged).then_some((age, fast))
    }

    /// A backlog ended at the sample of `t` received at `wall`: say how many ticks it
    /// skipped, once. One that lasted beyond DH_FS_TIMEOUT of wall time was no queue but a
    /// vehicle clock slower than the pace anchored (`backlog_age`): its samples measure the
    /// pace there is.
    fn end_backlog(&mut self, t: f64, wall: f64, out: &mut Out) {
        if let Some(Backlog {
            skipped,
            oldest,
            first,
            ..
        }) = self.backlog.take()
        {
            let (t1, w1) = first;
            let text = if wall - w1 > self.settings.fs_timeout {
                let before = self.pace.get();
                self.pace.measure(w1, t1, wall, t);
                format!(
                    "vehicle clock slower than measured (x{before:.1} -> x{:.1}): {skipped} control tick(s) skipped as late meanwhile",
                    self.pace.get()
                )
            } else {
                self.pace.restart_window();
                format!(
                    "telemetry backlog after a stall: {skipped} control tick(s) skipped on samples up to {oldest:.1} s old; commanding from the newest"
                )
            };
            self.note(Level::Warn, &text, true, out);
        }
    }

    /// Vehicle time restarted (reboot, or another autopilot): estimator and reference start
    /// again, Θ̂ is kept; an engaged hold becomes a telemetry failsafe until data is good.
    pub(super) fn vehicle_restarted(&mut self, wall: f64, why: &str, out: &mut Out) {
        self.tick_anchor = None;
        self.backlog = None;
        self.pilot.reboot();
        self.loop_delay.reset();
        self.attitude.t = None;
        self.depth.t = None;
        self.gap = None;
        self.ticks.reset();
        self.supervisor.reset_clock();
        self.attitude.rate.reset();
        self.depth.repeats.reset();
        self.attitude.repeats.reset();
        self.depth.rate.reset();
        self.note(
            Level::Warn,
            &format!("{why}: estimator and reference restarted, adaptation kept"),
            true,
            out,
        );
        if self.state() == State::Engaged {
            let inputs = Inputs {
                armed: self.identity.armed(),
                enabled: self.settings.enabled,
                fresh: false,
                finite: true,
                depth: f64::NAN,
                pitch: f64::NAN,
                depth_error: f64::NAN,
                fin_push: 0.0,
                pitch_rate: f64::NAN,
                pitch_model: None,
                range_lost: false,
            };
            let step = self.supervisor.step(None, &inputs);
            self.act_on_step(step, None, wall, out);
        }
        self.request_streams(wall, out);
    }

    pub(super) fn check_rate(
        &mut self,
        wall: f64,
        which: usize,
        name: &str,
        rate: f64,
        out: &mut Out,
    ) {
        let want = self.control_rate();
        let low = rate < RATE_WARN_FRACTION * want;
        if low && !self.rate_low[which] {
            self.rate_low[which] = true;
            self.note(
                Level::Warn,
                &format!(
                    "{name} arrives at {rate:.1} Hz (vehicle time), far below the {want} Hz asked for; asking again"
                ),
                false,
                out,
            );
            if self.streams.is_done() {
                self.request_streams(wall, out);
            }
        } else if !low && self.rate_low[which] {
            self.rate_low[which] = false;
            self.note(
                Level::Info,
                &format!("{name} now at {rate:.1} Hz"),
                false,
                out,
            );
        }
    }

    pub(super) fn adopted(&mut self, wall: f64, sysid: u8, compid: u8, out: &mut Out) {
        self.note(
            Level::Info,
            &format!(
                "autopilot {sysid}/{compid} adopted: depthhold is {sysid}/{}",
                self.identity.compid()
            ),
            false,
            out,
        );
        out.params.push(ParamCmd::Sysid(sysid));
        self.clock.reset();
        self.tick_anchor = None;
        self.provenance.reset();
        if self.had_autopilot {
            self.vehicle_restarted(wall, "a new autopilot", out);
        } else {
            self.request_streams(wall, out);
        }
        self.had_autopilot = true;
        self.start_gcs_check(wall, out);
        self.start_zero(out);
    }

    pub(super) fn request_streams(&mut self, wall: f64, out: &mut Out) {
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        self.fit_line(out);
        let mut msgs = Vec::new();
        let mut wanted = telemetry::wanted_messages(self.settings.depth_src);
        let slow = self.slow_rate();
        if slow.is_some() {
            wanted.retain(|&id| id != telemetry::SPEED_ID);
        }
        self.streams.start(
            wall,
            (ap.sysid, ap.compid),
            wanted,
            self.control_rate(),
            &mut msgs,
        );
        if let Some(hz) = slow {
            self.streams
                .ask_at(wall, telemetry::SPEED_ID, hz, &mut msgs);
        }
        if self.settings.ranges {
            self.streams
                .ask_at(wall, telemetry::RANGE_ID, telemetry::RANGE_HZ, &mut msgs);
        }
        // A new request (a new autopilot, a reboot: intervals back at their defaults) asks
        // again for the stops too.
        if self.trim_on() {
            for &id in &self.trimmed {
                self.streams.stop(wall, id, &mut msgs);
            }
        }
        self.send_all(msgs, out);
    }

    /// A message of a kind the daemon does not read ([`Core::wants`] false) arrived: under
    /// DH_TLM_TRIM, the autopilot's own is asked stopped on this link, once per kind. With
    /// signing on, only a signed frame (or any, with DH_SIGN_TLM) is taken as the autopilot's.
    pub fn on_dropped(
        &mut self,
        wall: f64,
        h: &MavHeader,
        message_id: u32,
        signed: bool,
        out: &mut Out,
    ) {
        if !self.trim_on()
            || self.trimmed.len() >= TRIM_MAX
            || (self.signing && !signed && !self.settings.sign_tlm)
        {
            return;
        }
        let Some(ap) = self.identity.autopilot() else {
            return;
        };
        if h.system_id != u32::from(ap.sysid)
            || h.component_id != ap.compid
            || self.trimmed.contains(&message_id)
        {
            return;
        }
        self.trimmed.push(message_id);
        let mut msgs = Vec::new();
        self.streams.stop(wall, message_id, &mut msgs);
        self.send_all(msgs, out);
    }

    /// DH_TLM_TRIM turned off: every stopped message back at the autopilot's default rate.
    pub(super) fn restore_trimmed(&mut self, wall: f64, out: &mut Out) {
        let mut msgs = Vec::new();
        for id in std::mem::take(&mut self.trimmed) {
            self.streams.restore(wall, id, &mut msgs);
        }
        self.send_all(msgs, out);
    }

    pub(super) fn start_gcs_check(&mut self, wall: f64, out: &mut Out) {
        if self.outputs.config().mode != OutMode::RcOverride {
            self.gcs_check = None;
            return;
        }
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        let (check, reqs) = GcsCheck::start(wall, (ap.sysid, ap.compid));
        self.gcs_check = Some(check);
        self.send_all(reqs, out);
    }
}
