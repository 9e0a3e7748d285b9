//! The control tick: the supervisor stepped on the estimate, the pilot run, the commands
//! and the tick's log row; the supervisor's transitions turned into actions and texts; new
//! parameters applied at a tick.

use super::*;
use crate::params::{Key, key};

impl Core {
    pub(super) fn tick(&mut self, t: f64, wall: f64, out: &mut Out) {
        if std::mem::take(&mut self.ident_at_start) {
            self.note(
                Level::Warn,
                "DH_IDENT was 1 at start (a manoeuvre cut short): set to 0; set it to 1 to fly it",
                true,
                out,
            );
            out.params.push(ParamCmd::Ident(0.0));
        }
        self.apply_params(t, wall, out);
        if self.dive_rate.is_none() {
            // The parameters the daemon started with: said at its first tick, as a change is.
            let p = self.params.clone();
            self.report_dive_rate(&p, out);
        }
        self.poll_zero(Some(t), out);
        self.seq += 1;
        out.tick = Some(self.seq);
        let est = self.pilot.estimator();
        let state = est.state(t);
        let ages = est.ages(t);
        let timeout = self.settings.fs_timeout;
        let wall_fresh = self.wall_fresh(wall);
        let gap = self.gap.take();
        let frozen = self.frozen(t, out);
        let fresh = ages.attitude <= timeout
            && ages.depth <= timeout
            && wall_fresh
            && gap.is_none()
            && !frozen;
        let inputs = Inputs {
            armed: self.identity.armed(),
            enabled: self.settings.enabled,
            fresh,
            finite: state.is_some_and(|s| state_is_finite(&s)),
            depth: state.map_or(f64::NAN, |s| s.z),
            pitch: state.map_or(f64::NAN, |s| s.attitude.pitch),
            depth_error: self.last_z_err,
            fin_push: self.fin_push(),
            pitch_rate: state.map_or(f64::NAN, |s| s.attitude.q),
            pitch_model: state.and_then(|s| self.pitch_accel(t, &s)),
            range_lost: self.pilot.range_lost(t),
        };
        self.last_state = state;
        let step = self.supervisor.step(Some(t), &inputs);
        self.act_on_step(step, Some(t), wall, out);
        let mut output = step.output;
        if output == Output::Control && !self.pilot.is_engaged() {
            // The supervisor holds but the pilot lost its engagement (e.g. after a reboot):
            // restart it from the measured state.
            if self.pilot.engage(t).is_err() {
                let step = self.supervisor.command_fault();
                self.act_on_step(step, Some(t), wall, out);
                output = step.output;
            }
        }
        let tick = match output {
            Output::Surface => None,
            _ => Some(self.pilot.tick(t)),
        };
        if let Some(end) = tick.and_then(|k| k.ident_end) {
            self.end_identification(end, out);
        }
        if let Some(text) = self.pilot.take_floor_news() {
            self.note(Level::Warn, &text, true, out);
        }
        if let Some(short) = self.pilot.take_shortfall() {
            let u_max = self.params.get(key::DH_U_MAX);
            self.note(Level::Warn, &short.text(f64::from(u_max)), true, out);
        }
        let mut commands = match output {
            Output::Off => None,
            Output::Control => tick.map(|k| k.commands),
            Output::Neutral => Some(Commands::NEUTRAL),
            Output::Surface => Some(self.pilot.surfacing(t, fresh)),
        };
        if output == Output::Control && commands.is_some_and(|c| !commands_finite(&c)) {
            let step = self.supervisor.command_fault();
            self.act_on_step(step, Some(t), wall, out);
            commands = Some(Commands::NEUTRAL);
        }
        if self.drives(Role::Prop) {
            // What the propeller is told from now on (nothing sent: the neutral it was last
            // told), for the surge model of the speed.
            let thrust = commands.map_or(0.0, |c| c.thrust);
            self.pilot.estimator_mut().on_thrust(t, thrust);
        }
        let pwm = commands.map(|c| self.outputs.config().pwm(&c));
        if let Some(p) = pwm {
            self.drive(wall, p, false, true, out);
            self.ask_loop_delay(t, wall, out);
        }
        let (reference, depth) = match tick {
            Some(k) => (k.reference, Some(k.depth)),
            None => (self.pilot.reference_mut().step(t), None),
        };
        let c = commands.unwrap_or(Commands {
            stern: f64::NAN,
            rudder: f64::NAN,
            thrust: f64::NAN,
        });
        let s = state;
        let z_err = s.map_or(f64::NAN, |s| s.z - reference.z);
        // The identification manoeuvre moves the depth on purpose, within its own band, and
        // below the speed gate the fins have too little authority to hold one: the tracking
        // check (DH_FS_TRACK) judges neither (DH_DEPTH_MAX still does).
        let identifying = tick.is_some_and(|k| k.ident.is_some());
        let gated = tick.is_some_and(|k| k.speed_gated);
        self.last_z_err = if output == Output::Control && !identifying && !gated {
            z_err
        } else {
            f64::NAN
        };
        let row = TickRow {
            seq: self.seq,
            t,
            wall,
            state: self.state(),
            z: s.map_or(f64::NAN, |s| s.z),
            z_dot: s.map_or(f64::NAN, |s| s.z_dot),
            pitch: s.map_or(f64::NAN, |s| s.attitude.pitch),
            q: s.map_or(f64::NAN, |s| s.attitude.q),
            u: s.map_or(f64::NAN, |s| s.u),
            w: s.map_or(f64::NAN, |s| s.w),
            z_d: reference.z,
            z_d_dot: reference.z_dot,
            // x1 of the law when it ran, else the same quantity from the estimate.
            x1: match depth {
                Some(d) if d.fault.is_none() => d.x1,
                _ => z_err,
            },
            x2: depth.map_or(f64::NAN, |d| d.x2),
            x3: depth.map_or(f64::NAN, |d| d.x3),
            theta_cmd: depth.map_or(f64::NAN, |d| d.theta_cmd),
            stern: c.stern,
            rudder: c.rudder,
            thrust: c.thrust,
            pwm: pwm.unwrap_or([0; 3]),
            fault: depth.and_then(|d| d.fault),
            adaptation_frozen: self.pilot.depth_controller().adaptation_frozen(),
            glitches: self.pilot.estimator().glitches(),
            z_noise: self.pilot.estimator().depth_noise(),
            roll: s.map_or(f64::NAN, |s| s.attitude.roll),
            p: s.map_or(f64::NAN, |s| s.attitude.p),
            r: s.map_or(f64::NAN, |s| s.attitude.r),
            yaw: s.map_or(f64::NAN, |s| s.attitude.yaw),
            ident: tick.and_then(|k| k.ident).map_or(0, |p| p.number()),
            seafloor: self
                .pilot
                .estimator()
                .seafloor()
                .estimate()
                .map_or(f64::NAN, |(z, _)| z),
            altitude: tick.and_then(|k| k.altitude),
            d_hat: self.pilot.depth_controller().d_hat(),
            theta_dev: self.pilot.depth_controller().theta_deviation(),
        };
        self.last_row = Some(row);
        out.rows.push(row);
    }

    /// Turn a supervisor step into actions and reports.
    pub(super) fn act_on_step(&mut self, step: Step, t: Option<f64>, wall: f64, out: &mut Out) {
        if let Some(tr) = step.transition {
            out.params.push(ParamCmd::State(tr.to.param_value()));
            let (level, text) = self.describe(tr.to, tr.cause);
            self.note(level, &text, true, out);
            match tr.to {
                State::Failsafe(_) | State::Idle => {
                    if self.pilot.is_identifying() {
                        self.note(
                            Level::Warn,
                            &format!("identification aborted: {}", tr.to.name()),
                            true,
                            out,
                        );
                        out.params.push(ParamCmd::Ident(0.0));
                    }
                    self.pilot.disengage();
                    self.pilot.freeze_adaptation(true);
                }
                State::Engaged => {}
            }
            if tr.neutralise() {
                self.burst = Some(Burst {
                    remaining: NEUTRAL_REPEATS - 1,
                    next: wall + NEUTRAL_SPACING,
                });
                self.drive_neutral(wall, true, out);
            } else if tr.to != State::Idle {
                self.burst = None;
            }
        }
        if step.engage
            && let Some(t) = t
        {
            match self.pilot.engage(t) {
                Ok(()) => self.pilot.freeze_adaptation(false),
                Err(e) => {
                    self.note(Level::Warn, &format!("cannot engage: {e}"), false, out);
                    let step = self.supervisor.command_fault();
                    self.act_on_step(step, None, wall, out);
                }
            }
        }
    }

    pub(super) fn describe(&self, to: State, cause: Cause) -> (Level, String) {
        let depth = self.params.get(key::DH_DEPTH);
        match (to, cause) {
            (State::Engaged, Cause::Recovered) => (
                Level::Info,
                format!(
                    "ENGAGED again: telemetry good for {} s",
                    self.supervisor.limits().recover
                ),
            ),
            (State::Engaged, _) => (Level::Info, format!("ENGAGED: holding {depth} m")),
            (State::Idle, Cause::Disabled) => (Level::Info, "IDLE: DH_ENABLE is 0".into()),
            (State::Idle, _) => (Level::Info, "IDLE: disarmed".into()),
            (State::Failsafe(f), _) => (Level::Critical, self.failsafe_text(f)),
        }
    }

    pub(super) fn failsafe_text(&self, f: Failsafe) -> String {
        let s = self.last_state;
        match f {
            Failsafe::Stale => format!(
                "FAILSAFE: telemetry older than {} s: fins neutral",
                self.settings.fs_timeout
            ),
            Failsafe::NonFinite => "FAILSAFE: estimate not finite: fins neutral".into(),
            Failsafe::RangeLost => format!(
                "FAILSAFE: no range for {} s: fins neutral",
                self.settings.fs_timeout
            ),
            Failsafe::DepthLimit => format!(
                "FAILSAFE latched: depth {:.1} m beyond DH_DEPTH_MAX {} m: surfacing until DH_ENABLE is toggled",
                s.map_or(f64::NAN, |s| s.z),
                self.supervisor.limits().depth_max
            ),
            Failsafe::Tracking => format!(
                "FAILSAFE latched: depth off its reference by {:.1} m for {} s (DH_FS_TRACK): surfacing until DH_ENABLE is toggled",
                self.last_z_err.abs(),
                self.supervisor.limits().track_s
            ),
            Failsafe::FinResponse => format!(
                "FAILSAFE latched: stern plane at its limit for {} s and the pitch turning against it{} (DH_FS_FIN_S: jammed?): fins neutral, propeller stopped, rising on buoyancy until DH_ENABLE is toggled",
                self.supervisor.limits().fin_s,
                self.supervisor
                    .fin_missing()
                    .map_or(String::new(), |m| format!(
                        ", {:.0} % of its moment missing",
                        100.0 * m
                    ))
            ),
            Failsafe::PitchLimit => format!(
                "FAILSAFE latched: pitch {:.0} deg beyond DH_FS_PITCH {:.0} deg: surfacing until DH_ENABLE is toggled",
                s.map_or(f64::NAN, |s| s.attitude.pitch.to_degrees()),
                self.supervisor.limits().pitch_max.to_degrees()
            ),
        }
    }

    /// The law's pitch model at the state `s` (sampled at `t`) with the stern command acting
    /// then, for the fin check: `(ΦᵀΘ̂ + F_s u² δs) / m_q` with the speed the law counts the
    /// plane at — its u0, in whose frame Θ̂ adapts (flown at another speed, Θ̂ takes up
    /// `F_s (u² − u0²) δs` of the trim), or while the vehicle is still changing to a new u0
    /// the speed measured (a plane counted at a DH_SPD_AUTO speed not yet flown would look
    /// half jammed).
    fn pitch_accel(&self, t: f64, s: &VehicleState) -> Option<PitchAccel> {
        let model = self.pilot.pitch_model();
        let u0 = self.pilot.depth_controller().fin_speed();
        if model.mq <= 0.0 {
            return None;
        }
        let fin = model.fs * u0 * u0 * self.pilot.stern_acting(t) / model.mq;
        let expected = model.moment(&s.measurement())? / model.mq + fin;
        (fin.is_finite() && expected.is_finite()).then_some(PitchAccel { expected, fin })
    }

    /// The stern-plane command in effect (the last tick's) as the supervisor's `fin_push`: the
    /// sign of the pitch acceleration it asks for, sign(F_s·δs), when within 5 % of DH_FIN_MAX.
    fn fin_push(&self) -> f64 {
        // The identification's relays hold fins hard over by design while a slow vehicle
        // turns, and the laws that hold the other channels meanwhile may be tuned for another
        // vehicle: its own band and pitch limit judge it (and the check resumes after it).
        if self.last_row.is_some_and(|r| r.ident != 0) {
            return 0.0;
        }
        // Measured below the speed gate the fins have too little authority (u²) to turn the
        // pitch in DH_FS_FIN_S: a vehicle getting up to speed from rest (after a surfacing
        // failsafe, say) is not a jammed plane.
        let gate = f64::from(self.params.get(key::DH_SPD_GATE) * self.params.get(key::DH_U0));
        // So is a vehicle the speed gate holds (it reopens 5 % of DH_U0 faster), where a DVL
        // measured it slow; without one the surge model's speed is the thrust's guess, and a
        // jammed plane must still latch.
        let measured = self.last_state.is_some_and(|s| s.speed_measured);
        if (measured && self.pilot.speed_gated())
            || self
                .last_state
                .is_some_and(|s| s.speed_measured && s.u < gate)
        {
            return 0.0;
        }
        let stern = self.last_row.map_or(f64::NAN, |r| r.stern);
        // The law's own limit and F_s, as it applies them.
        let law = self.pilot.depth_controller().backstepping_config();
        let (limit, push) = (law.fin_max, law.fs * stern);
        if stern.abs() >= 0.95 * limit && push != 0.0 {
            push.signum()
        } else {
            0.0
        }
    }

    /// Have attitude and depth been received within the watchdog's timeout?
    /// Whether depth or attitude has repeated the very same value for longer than
    /// DH_FS_FROZEN (a hung sensor: its data is stale however new its stamps); said once per
    /// episode.
    fn frozen(&mut self, t: f64, out: &mut Out) -> bool {
        let limit = self.settings.fs_frozen;
        if limit <= 0.0 {
            return false;
        }
        let depth = self.depth.repeats.unchanged_for(t);
        let attitude = self.attitude.repeats.unchanged_for(t);
        let frozen = depth > limit || attitude > limit;
        if frozen && !self.frozen_said {
            self.frozen_said = true;
            let (what, s) = if depth > limit {
                ("depth", depth)
            } else {
                ("attitude", attitude)
            };
            self.note(
                Level::Warn,
                &format!("{what} has not changed for {s:.1} s (a hung sensor?): stale"),
                true,
                out,
            );
        } else if !frozen {
            self.frozen_said = false;
        }
        frozen
    }

    pub(super) fn wall_fresh(&self, wall: f64) -> bool {
        let timeout = self.wall_timeout();
        let fresh = |w: Option<f64>| w.is_some_and(|w| wall - w <= timeout);
        fresh(self.attitude.wall) && fresh(self.depth.wall)
    }

    /// Say when the dive rate in force is not the operator's DH_DZ_MAX — Lemma 1 lowered it
    /// for the speed (`LemmaLimits`) — or is again: a STATUSTEXT naming the numbers, and the
    /// rate in force as NAMED_VALUE_FLOAT `DH_DZEFF` (m/s), once per change.
    pub(super) fn report_dive_rate(&mut self, p: &ParamStore, out: &mut Out) {
        let lemma = crate::control::LemmaLimits::from_params(p);
        let ceiling = f64::from(p.get(key::DH_DZ_MAX));
        let rate = lemma.dz_max;
        let lowered = rate < ceiling;
        let previous = self.dive_rate.replace(rate);
        if previous.is_none_or(|r| (r - rate).abs() > 1e-6) && (lowered || previous.is_some()) {
            let u0 = p.get(key::DH_U0);
            let text = if lowered {
                format!(
                    "at {u0} m/s the reference dives at most {rate:.3} m/s, not DH_DZ_MAX {ceiling}: \
                     DH_U0 sin(DH_PITCH_MAX) = {:.3} m/s, less d_hat's bound {:.3}",
                    lemma.room(),
                    lemma.bias_max,
                )
            } else {
                format!("at {u0} m/s the reference dives at DH_DZ_MAX {ceiling} m/s again")
            };
            self.note(Level::Info, &text, true, out);
            let ms = self.clock.latest().map_or(0, |t| (t * 1000.0) as u32);
            if let Ok(m) = named_value_float(ms, "DH_DZEFF", rate as f32) {
                self.send(m, false, out);
            }
        }
    }

    /// Apply parameters the parameter task queued (at a tick, or by the watchdog).
    pub(super) fn apply_params(&mut self, t: f64, wall: f64, out: &mut Out) {
        let Some(p) = self.pending_params.take() else {
            return;
        };
        if let Err(e) = self.pilot.set_params(t, &p) {
            self.note(
                Level::Warn,
                &format!("parameters not applied: {e}"),
                true,
                out,
            );
            return;
        }
        self.supervisor.set_limits(Limits::from_params(&p));
        self.report_dive_rate(&p, out);
        let target = self
            .identity
            .autopilot()
            .map_or((0, 0), |a| (a.sysid, a.compid));
        let mut msgs = Vec::new();
        let old_mode = self.outputs.config().mode;
        self.outputs
            .set_config(OutputConfig::from_params(&p), wall, target, &mut msgs);
        if self.identity.autopilot().is_some() {
            self.send_all(msgs, out);
        }
        let old = self.settings;
        self.settings = Settings::from_params(&p);
        if old.rate_hz != self.settings.rate_hz {
            self.ticks.set_rate(self.settings.rate_hz);
        }
        if old.rate_hz != self.settings.rate_hz || old.depth_src != self.settings.depth_src {
            self.attitude.rate.reset();
            self.depth.rate.reset();
            self.request_streams(wall, out);
        } else if self.settings.ranges && !old.ranges && self.identity.autopilot().is_some() {
            let mut msgs = Vec::new();
            self.streams
                .ask_at(wall, telemetry::RANGE_ID, telemetry::RANGE_HZ, &mut msgs);
            self.send_all(msgs, out);
        }
        if old.baro_ap != self.settings.baro_ap || old.depth_src != self.settings.depth_src {
            self.restart_zero(out);
        }
        if self.trim_under(&old) && !self.trim_on() {
            self.restore_trimmed(wall, out);
        }
        if old.nv_period != self.settings.nv_period {
            self.next_nv = wall;
        }
        if old.nv_period != self.settings.nv_period || old_mode != self.outputs.config().mode {
            // What a serial line must carry changed.
            self.fit_line(out);
        }
        if old_mode != self.outputs.config().mode {
            self.start_gcs_check(wall, out);
        }
        let ident = (self.params.get(key::DH_IDENT), p.get(key::DH_IDENT));
        self.params = p;
        match ident {
            (0.0, 1.0) => self.start_identification(t, out),
            (1.0, 0.0) if self.pilot.is_identifying() => {
                self.pilot.stop_identification(t);
                self.note(
                    Level::Info,
                    "identification stopped (DH_IDENT 0)",
                    true,
                    out,
                );
            }
            _ => {}
        }
    }

    /// DH_IDENT 1: the manoeuvre starts, or is refused with the reason and DH_IDENT back at 0.
    fn start_identification(&mut self, t: f64, out: &mut Out) {
        match self.pilot.start_identification(t) {
            Ok(()) => {
                let g = |n: Key| self.params.get(n);
                let text = format!(
                    "identification: stern, rudder, thrust relays, {} s each, within {} m",
                    g(key::DH_IDENT_S),
                    g(key::DH_IDENT_BAND)
                );
                self.note(Level::Info, &text, true, out);
            }
            Err(e) => {
                self.note(
                    Level::Warn,
                    &format!("identification refused: {e}"),
                    true,
                    out,
                );
                out.params.push(ParamCmd::Ident(0.0));
            }
        }
    }

    /// The manoeuvre ended by itself: said, and DH_IDENT back at 0.
    fn end_identification(&mut self, end: IdentEnd, out: &mut Out) {
        let (level, text) = match end {
            IdentEnd::Done => (
                Level::Info,
                "identification done: holding again; fit the log with depthhold identify".into(),
            ),
            IdentEnd::Aborted(a) => (Level::Warn, format!("identification aborted: {a}")),
        };
        self.note(level, &text, true, out);
        out.params.push(ParamCmd::Ident(0.0));
    }
}

pub(super) fn state_is_finite(s: &VehicleState) -> bool {
    let a = s.attitude;
    [s.z, s.z_dot, a.roll, a.pitch, a.yaw, a.q, s.u, s.w]
        .iter()
        .all(|v| v.is_finite())
}

fn commands_finite(c: &Commands) -> bool {
    c.stern.is_finite() && c.rudder.is_finite() && c.thrust.is_finite()
}

impl Core {
    /// DH_LAG_S −1: a TIMESYNC request with this tick's commands (one in flight at a time).
    fn ask_loop_delay(&mut self, t: f64, wall: f64, out: &mut Out) {
        if !self.settings.lag_measured {
            return;
        }
        let Some(&Autopilot { sysid, compid, .. }) = self.identity.autopilot() else {
            return;
        };
        if let Some(ts1) = self.loop_delay.request(wall, t) {
            let msg = MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: 0,
                ts1,
                target_system: sysid,
                target_component: compid,
            });
            self.send(msg, false, out);
        }
    }

    /// The autopilot's answer to a TIMESYNC request: a new loop-delay measurement for the
    /// predictor (DH_LAG_S −1), logged when it first comes and when it moves by 20 ms.
    pub(super) fn on_timesync(&mut self, tc1: i64, ts1: i64, out: &mut Out) {
        let Some(lag) = self.loop_delay.on_reply(tc1, ts1) else {
            return;
        };
        if !self.settings.lag_measured {
            return;
        }
        self.pilot.set_measured_lag(Some(lag));
        if self.lag_said.is_none_or(|said| (said - lag).abs() >= 0.02) {
            self.lag_said = Some(lag);
            // One STATUSTEXT chunk (50 characters with the "DH: " prefix).
            let text = format!("loop delay {:.0} ms measured (DH_LAG_S -1)", 1000.0 * lag);
            self.note(Level::Info, &text, true, out);
        }
    }
}
