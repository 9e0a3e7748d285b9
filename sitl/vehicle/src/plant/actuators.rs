//! Actuator dynamics: the stern plane, the rudder and the propeller, each a position limit, an
//! optional rate limit and an optional first-order lag. Advanced once per physics sub-step; the
//! integrator sees the value at the start and the end of the sub-step and interpolates between
//! them, so a lagged fin moves smoothly inside a step and an instant fin (lag 0, no rate limit)
//! takes its commanded value for the whole step. Owns no forces and no clock.

/// Limits and dynamics of one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits {
    /// Smallest position (rad for fins, N for thrust).
    pub min: f64,
    /// Largest position.
    pub max: f64,
    /// Largest speed of travel (units/s); `None` for no rate limit.
    pub rate_limit: Option<f64>,
    /// First-order lag time constant (s); 0 acts at once.
    pub time_constant_s: f64,
}

impl ActuatorLimits {
    /// A fin with a symmetric ±`limit_rad` travel.
    pub fn fin(limit_rad: f64, rate_limit_rad_s: Option<f64>, time_constant_s: f64) -> Self {
        Self {
            min: -limit_rad,
            max: limit_rad,
            rate_limit: rate_limit_rad_s,
            time_constant_s,
        }
    }

    /// Why these limits are unusable, if they are.
    pub(crate) fn problem(&self) -> Option<&'static str> {
        if !(self.min.is_finite() && self.max.is_finite() && self.min <= self.max) {
            return Some("limits must be finite with min ≤ max");
        }
        if let Some(rate) = self.rate_limit
            && !(rate.is_finite() && rate > 0.0)
        {
            return Some("rate limit must be a positive number");
        }
        if !(self.time_constant_s.is_finite() && self.time_constant_s >= 0.0) {
            return Some("time constant must be 0 or a positive number");
        }
        None
    }

    pub(crate) fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.min, self.max)
    }

    /// True when the actuator follows its (clamped) command at once.
    fn is_instant(&self) -> bool {
        self.time_constant_s == 0.0 && self.rate_limit.is_none()
    }
}

/// One actuator's position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Actuator {
    pub limits: ActuatorLimits,
    pub position: f64,
}

/// Position of an actuator over one sub-step: at its start and at its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Travel {
    pub start: f64,
    pub end: f64,
}

impl Travel {
    /// Position at fraction `s` (0…1) of the sub-step.
    pub fn at(&self, s: f64) -> f64 {
        self.start + (self.end - self.start) * s
    }
}

impl Actuator {
    pub fn new(limits: ActuatorLimits, position: f64) -> Self {
        Self {
            limits,
            position: limits.clamp(position),
        }
    }

    /// Move toward `command` for `h` seconds and report the travel. The lag is discretised with
    /// the bilinear (Tustin) rule, α = (2T − h)/(2T + h), which needs no `exp` and so is the same
    /// on every machine; the rate limit then caps the move, and the position limit clamps it.
    pub fn advance(&mut self, command: f64, h: f64) -> Travel {
        let target = self.limits.clamp(command);
        if self.limits.is_instant() {
            self.position = target;
            return Travel {
                start: target,
                end: target,
            };
        }
        let start = self.position;
        let tau = self.limits.time_constant_s;
        let mut next = if tau > 0.0 {
            let alpha = (2.0 * tau - h) / (2.0 * tau + h);
            target + (start - target) * alpha.max(0.0)
        } else {
            target
        };
        if let Some(rate) = self.limits.rate_limit {
            let step = rate * h;
            next = start + (next - start).clamp(-step, step);
        }
        self.position = self.limits.clamp(next);
        Travel {
            start,
            end: self.position,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instant_fin_takes_the_clamped_command() {
        let mut fin = Actuator::new(ActuatorLimits::fin(0.26, None, 0.0), 0.0);
        let travel = fin.advance(1.0, 0.005);
        assert_eq!(
            travel,
            Travel {
                start: 0.26,
                end: 0.26
            }
        );
        assert_eq!(fin.advance(-0.1, 0.005).start, -0.1);
    }

    #[test]
    fn lag_reaches_63_percent_after_one_time_constant() {
        let mut fin = Actuator::new(ActuatorLimits::fin(1.0, None, 0.1), 0.0);
        for _ in 0..20 {
            fin.advance(0.2, 0.005);
        }
        let expected = 0.2 * (1.0 - (-1.0f64).exp());
        assert!((fin.position - expected).abs() < 1e-4, "{}", fin.position);
    }

    #[test]
    fn rate_limit_caps_the_travel() {
        let mut fin = Actuator::new(ActuatorLimits::fin(1.0, Some(1.0), 0.0), 0.0);
        for _ in 0..100 {
            fin.advance(0.5, 0.001);
        }
        assert!((fin.position - 0.1).abs() < 1e-12);
        for _ in 0..1000 {
            fin.advance(0.5, 0.001);
        }
        assert_eq!(fin.position, 0.5);
    }
}
