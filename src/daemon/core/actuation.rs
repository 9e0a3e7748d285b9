//! What reaches the fins: the watchdog that acts when no tick runs, the repeated neutral,
//! the servo commands themselves and the autopilot's refusals of them.

use super::tick::state_is_finite;
use super::*;

impl Core {
    /// When no tick runs (attitude not received within the watchdog's timeout), or the
    /// vehicle is disarmed or disabled, the supervisor is evaluated here.
    pub(super) fn watchdog(&mut self, wall: f64, out: &mut Out) {
        let ticking = self.ticking(wall);
        if !ticking && self.pending_params.is_some() {
            let t = self.clock.latest().unwrap_or(0.0);
            self.apply_params(t, wall, out);
        }
        let fresh = self.wall_fresh(wall);
        let armed = self.identity.armed();
        let enabled = self.settings.enabled;
        if fresh && armed && enabled {
            return;
        }
        if self.state() == State::Idle && !(armed && enabled) {
            return;
        }
        let s = self.last_state;
        let inputs = Inputs {
            armed,
            enabled,
            fresh,
            finite: s.is_some_and(|s| state_is_finite(&s)),
            depth: s.map_or(f64::NAN, |s| s.z),
            pitch: s.map_or(f64::NAN, |s| s.attitude.pitch),
            depth_error: self.last_z_err,
            fin_push: 0.0,
            pitch_rate: f64::NAN,
            pitch_model: None,
            range_lost: false,
        };
        let step = self.supervisor.step(None, &inputs);
        self.act_on_step(step, None, wall, out);
        if ticking || self.burst_active() {
            return;
        }
        // No ticks: keep the failsafe's command alive from here.
        let commands = match step.output {
            Output::Neutral => Commands::NEUTRAL,
            Output::Surface => self.pilot.surfacing_config().command(None),
            Output::Off | Output::Control => return,
        };
        let pwm = self.outputs.config().pwm(&commands);
        self.drive(wall, pwm, false, false, out);
    }

    pub(super) fn burst_active(&self) -> bool {
        self.burst.is_some() && self.state() == State::Idle
    }

    pub(super) fn neutral_repeats(&mut self, wall: f64, out: &mut Out) {
        let Some(b) = self.burst else {
            return;
        };
        if self.state() != State::Idle {
            self.burst = None;
            return;
        }
        if wall < b.next {
            return;
        }
        self.drive_neutral(wall, true, out);
        self.burst = (b.remaining > 1).then(|| Burst {
            remaining: b.remaining - 1,
            next: wall + NEUTRAL_SPACING,
        });
    }

    pub(super) fn drive_neutral(&mut self, wall: f64, force: bool, out: &mut Out) {
        let pwm = self.outputs.config().neutral();
        self.drive(wall, pwm, force, false, out);
    }

    pub(super) fn drive(
        &mut self,
        wall: f64,
        pwm: [u16; 3],
        force: bool,
        from_tick: bool,
        out: &mut Out,
    ) {
        if self.stopping && !force {
            return;
        }
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        let mut msgs = Vec::with_capacity(3);
        self.outputs.set_pace(self.pace.get());
        self.outputs
            .drive(wall, (ap.sysid, ap.compid), pwm, force, &mut msgs);
        let h = self.header();
        out.send.extend(msgs.into_iter().map(|msg| Outgoing {
            header: h,
            msg,
            from_tick,
        }));
    }

    /// Does the daemon command this actuator (a channel, not refused)?
    pub(super) fn drives(&self, role: Role) -> bool {
        self.outputs.config().channels[role.index()] != 0 && !self.outputs.is_refused(role)
    }

    pub(super) fn report_refusal(&mut self, r: Refusal, out: &mut Out) {
        let text = match r.by {
            RefusedBy::Ack(result) => format!(
                "servo {} ({}) refused by the autopilot ({result:?}); no longer commanded. Set SERVO{}_FUNCTION to 0, 1 or RCINn",
                r.channel,
                r.role.name(),
                r.channel
            ),
            RefusedBy::Text => format!(
                "servo {} ({}) is in use by the autopilot; no longer commanded",
                r.channel,
                r.role.name()
            ),
        };
        self.note(Level::Warn, &text, true, out);
    }
}
