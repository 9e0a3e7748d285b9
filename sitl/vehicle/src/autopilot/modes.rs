//! ArduSub's flight modes and arming as the HEARTBEAT shows them (docs/reference/ardusub-mavlink.md §1.1,
//! §1.2): the `custom_mode` numbers, the `base_mode` flags and `system_status`. Bookkeeping
//! only: the simulated vehicle has no thrusters to fly a mode with, and the SITL never moves
//! a fin or the propeller by itself. Owns no I/O.

use depthhold::link::dialect::{MavModeFlag, MavState};

/// ArduSub's `Mode::Number`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Stabilize,
    Acro,
    AltHold,
    Auto,
    Guided,
    Circle,
    Surface,
    PosHold,
    Manual,
    MotorDetect,
    SurfTrak,
}

impl Mode {
    /// Every mode ArduSub has, in number order.
    pub const ALL: [Self; 11] = [
        Self::Stabilize,
        Self::Acro,
        Self::AltHold,
        Self::Auto,
        Self::Guided,
        Self::Circle,
        Self::Surface,
        Self::PosHold,
        Self::Manual,
        Self::MotorDetect,
        Self::SurfTrak,
    ];

    /// The `custom_mode` number.
    pub fn number(self) -> u32 {
        match self {
            Self::Stabilize => 0,
            Self::Acro => 1,
            Self::AltHold => 2,
            Self::Auto => 3,
            Self::Guided => 4,
            Self::Circle => 7,
            Self::Surface => 9,
            Self::PosHold => 16,
            Self::Manual => 19,
            Self::MotorDetect => 20,
            Self::SurfTrak => 21,
        }
    }

    pub fn from_number(n: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.number() == n)
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Stabilize => "STABILIZE",
            Self::Acro => "ACRO",
            Self::AltHold => "ALT_HOLD",
            Self::Auto => "AUTO",
            Self::Guided => "GUIDED",
            Self::Circle => "CIRCLE",
            Self::Surface => "SURFACE",
            Self::PosHold => "POSHOLD",
            Self::Manual => "MANUAL",
            Self::MotorDetect => "MOTOR_DETECT",
            Self::SurfTrak => "SURFTRAK",
        }
    }

    /// Whether the simulated vehicle can enter the mode: SURFTRAK holds a range above the
    /// seafloor and needs a rangefinder, which the SITL does not fit (ArduSub refuses it then).
    /// The position modes are allowed: the DVL gives the position estimate they need.
    pub fn available(self) -> bool {
        self != Self::SurfTrak
    }

    /// ArduSub sets GUIDED_ENABLED in the modes that follow a position target.
    fn guided(self) -> bool {
        matches!(
            self,
            Self::Auto | Self::Guided | Self::Circle | Self::PosHold
        )
    }
}

/// Mode, arming and failsafe state of the simulated autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Autopilot {
    pub mode: Mode,
    pub armed: bool,
    /// A failsafe has triggered (none is simulated yet; kept so `system_status` is complete).
    pub failsafe: bool,
}

impl Default for Autopilot {
    /// ArduSub boots disarmed in MANUAL.
    fn default() -> Self {
        Self {
            mode: Mode::Manual,
            armed: false,
            failsafe: false,
        }
    }
}

impl Autopilot {
    /// HEARTBEAT `base_mode`: CUSTOM_MODE_ENABLED, STABILIZE_ENABLED and MANUAL_INPUT_ENABLED
    /// always; GUIDED_ENABLED in AUTO, GUIDED, CIRCLE, POSHOLD; SAFETY_ARMED when armed.
    pub fn base_mode(&self) -> MavModeFlag {
        let mut flags = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
        if self.mode.guided() {
            flags |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        if self.armed {
            flags |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        flags
    }

    /// HEARTBEAT `system_status`: CRITICAL after a failsafe, ACTIVE armed, STANDBY otherwise
    /// (the SITL is initialised from its first instant, so never BOOT).
    pub fn system_status(&self) -> MavState {
        if self.failsafe {
            MavState::MAV_STATE_CRITICAL
        } else if self.armed {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_gaps_are_not_modes() {
        for m in Mode::ALL {
            assert_eq!(Mode::from_number(m.number()), Some(m));
        }
        for n in [5, 6, 8, 10, 17, 18, 22, 30] {
            assert_eq!(Mode::from_number(n), None, "{n}");
        }
    }

    #[test]
    fn heartbeat_flags_as_ardusub() {
        let mut a = Autopilot::default();
        assert_eq!(a.mode, Mode::Manual);
        assert_eq!(a.base_mode().bits(), 1 | 16 | 64);
        assert_eq!(a.system_status(), MavState::MAV_STATE_STANDBY);
        a.armed = true;
        a.mode = Mode::PosHold;
        assert_eq!(a.base_mode().bits(), 1 | 8 | 16 | 64 | 128);
        assert_eq!(a.system_status(), MavState::MAV_STATE_ACTIVE);
        a.failsafe = true;
        assert_eq!(a.system_status(), MavState::MAV_STATE_CRITICAL);
    }
}
