//! COMMAND_ACK matching for DO_SET_SERVO and the refusals it learns, from the ACKs or from the
//! autopilot's own words (module comment of `outputs`).

use super::*;

impl Outputs {
    /// A COMMAND_ACK for MAV_CMD_DO_SET_SERVO.
    pub fn on_ack(&mut self, wall: f64, result: MavResult) -> Option<Refusal> {
        self.expire(wall);
        let p = self.pending.pop_front()?;
        let rtt = (wall - p.sent_at).max(0.0);
        self.srtt = Some(self.srtt.map_or(rtt, |s| 0.875 * s + 0.125 * rtt));
        let i = p.role.index();
        if self.cfg.channels[i] != p.channel || self.refused[i] {
            return None;
        }
        if matches!(
            result,
            MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
        ) {
            self.streak[i] = 0;
            return None;
        }
        self.streak[i] = self.streak[i].saturating_add(1);
        (self.streak[i] >= REFUSALS_TO_STOP).then(|| self.refuse(p.role, RefusedBy::Ack(result)))
    }

    /// A STATUSTEXT from the autopilot: ArduPilot names a channel it will not move.
    pub fn on_autopilot_text(&mut self, text: &str) -> Option<Refusal> {
        if self.cfg.mode != OutMode::Servo {
            return None;
        }
        let ch = channel_in_use(text)?;
        let role = ROLES
            .into_iter()
            .find(|r| self.cfg.channels[r.index()] == ch && !self.refused[r.index()])?;
        Some(self.refuse(role, RefusedBy::Text))
    }

    pub(super) fn refuse(&mut self, role: Role, by: RefusedBy) -> Refusal {
        let i = role.index();
        self.refused[i] = true;
        self.pending.retain(|p| p.role != role);
        Refusal {
            role,
            channel: self.cfg.channels[i],
            by,
        }
    }

    pub(super) fn track(&mut self, role: Role, channel: u8, wall: f64) {
        if self.pending.len() >= MAX_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back(Pending {
            role,
            channel,
            sent_at: wall,
        });
    }

    /// Give up commands whose ACK is overdue: 4 smoothed round trips, 50 ms .. 1 s.
    pub(super) fn expire(&mut self, wall: f64) {
        let limit = self.srtt.map_or(0.25, |s| (4.0 * s).clamp(0.05, 1.0));
        while self
            .pending
            .front()
            .is_some_and(|p| wall - p.sent_at > limit)
        {
            self.pending.pop_front();
        }
    }
}

/// The channel number in ArduPilot's "ServoRelayEvent: Channel N is already in use".
pub fn channel_in_use(text: &str) -> Option<u8> {
    let lower = text.to_ascii_lowercase();
    if !lower.contains("in use") {
        return None;
    }
    let at = lower.find("channel")? + "channel".len();
    let digits: String = lower[at..]
        .trim_start()
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}
