//! The sensor faults of the vehicle's telemetry, in simulated time: the water-pressure
//! sensor frozen at its last value, NaN or absent (SIM_BARO_FAULT for SIM_BARO_FAULT_S), and
//! ATTITUDE frozen (SIM_ATT_FREEZE: the same values, its time still running, as a hung
//! attitude estimator sends them). Applied to the stream messages once they are built; the
//! vehicle returns a fault's parameter to 0 when it is over. The depth glitch (a deeper
//! reading) is the telemetry builder's, since every pressure-derived message shows it. Pure.

use depthhold::link::dialect::{ATTITUDE_DATA, MavMessage};

/// What the water-pressure sensor does wrong (SIM_BARO_FAULT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaroFault {
    /// 1: SCALED_PRESSURE2 repeats the last value it sent.
    Frozen,
    /// 2: SCALED_PRESSURE2 reports NaN.
    Nan,
    /// 3: no SCALED_PRESSURE2 at all.
    Absent,
}

impl BaroFault {
    /// The fault of SIM_BARO_FAULT's value (0: none).
    pub fn of(value: f32) -> Option<Self> {
        match value as i32 {
            1 => Some(Self::Frozen),
            2 => Some(Self::Nan),
            3 => Some(Self::Absent),
            _ => None,
        }
    }
}

/// The sensor faults in progress, and what a frozen sensor repeats.
#[derive(Debug, Clone, Default)]
pub struct SensorFaults {
    /// The pressure fault and when it ends (`None`: until cleared).
    baro: Option<(BaroFault, Option<u64>)>,
    attitude_until_us: Option<u64>,
    last_pressure: Option<f32>,
    last_attitude: Option<ATTITUDE_DATA>,
}

/// Which faults ended at an instant (their parameters go back to 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ended {
    pub baro: bool,
    pub attitude: bool,
}

impl SensorFaults {
    /// SIM_BARO_FAULT set to `value` at `now_us`, lasting `seconds` (0: until cleared).
    pub fn set_baro(&mut self, now_us: u64, value: f32, seconds: f32) {
        self.baro = BaroFault::of(value).map(|f| {
            let end = (seconds > 0.0).then(|| now_us + (f64::from(seconds) * 1e6) as u64);
            (f, end)
        });
    }

    /// SIM_ATT_FREEZE set to `seconds` at `now_us` (0 or less ends one in progress).
    pub fn freeze_attitude(&mut self, now_us: u64, seconds: f32) {
        self.attitude_until_us =
            (seconds > 0.0).then(|| now_us + (f64::from(seconds) * 1e6) as u64);
    }

    /// Forget the faults that are over at `now_us` and say which.
    pub fn end_due(&mut self, now_us: u64) -> Ended {
        let mut ended = Ended::default();
        if let Some((_, Some(end))) = self.baro
            && now_us >= end
        {
            self.baro = None;
            ended.baro = true;
        }
        if self.attitude_until_us.is_some_and(|end| now_us >= end) {
            self.attitude_until_us = None;
            ended.attitude = true;
        }
        ended
    }

    /// Apply the faults in progress to the stream messages built at this instant.
    pub fn apply(&mut self, msgs: &mut Vec<MavMessage>) {
        let baro = self.baro.map(|(f, _)| f);
        let frozen_attitude = self.attitude_until_us.is_some();
        msgs.retain_mut(|m| match m {
            MavMessage::SCALED_PRESSURE2(p) => match baro {
                None => {
                    self.last_pressure = Some(p.press_abs);
                    true
                }
                Some(BaroFault::Frozen) => {
                    p.press_abs = *self.last_pressure.get_or_insert(p.press_abs);
                    true
                }
                Some(BaroFault::Nan) => {
                    p.press_abs = f32::NAN;
                    true
                }
                Some(BaroFault::Absent) => false,
            },
            MavMessage::ATTITUDE(a) => {
                match (&self.last_attitude, frozen_attitude) {
                    (Some(last), true) => {
                        *a = ATTITUDE_DATA {
                            time_boot_ms: a.time_boot_ms,
                            ..last.clone()
                        }
                    }
                    _ => self.last_attitude = Some(a.clone()),
                }
                true
            }
            _ => true,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold::link::dialect::SCALED_PRESSURE2_DATA;

    fn pressure(hpa: f32) -> MavMessage {
        MavMessage::SCALED_PRESSURE2(SCALED_PRESSURE2_DATA {
            press_abs: hpa,
            ..SCALED_PRESSURE2_DATA::DEFAULT
        })
    }

    fn attitude(ms: u32, pitch: f32) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            pitch,
            ..ATTITUDE_DATA::DEFAULT
        })
    }

    fn pressures(f: &mut SensorFaults, hpa: f32) -> Vec<f32> {
        let mut m = vec![pressure(hpa)];
        f.apply(&mut m);
        m.iter()
            .filter_map(|m| match m {
                MavMessage::SCALED_PRESSURE2(p) => Some(p.press_abs),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn the_pressure_freezes_turns_nan_or_goes_and_comes_back() {
        let mut f = SensorFaults::default();
        assert_eq!(pressures(&mut f, 1100.0), vec![1100.0]);
        f.set_baro(0, 1.0, 2.0);
        assert_eq!(pressures(&mut f, 1101.0), vec![1100.0]);
        assert_eq!(pressures(&mut f, 1102.0), vec![1100.0]);
        assert_eq!(f.end_due(1_999_999), Ended::default());
        assert!(f.end_due(2_000_000).baro);
        assert_eq!(pressures(&mut f, 1103.0), vec![1103.0]);
        f.set_baro(0, 2.0, 0.0);
        assert!(pressures(&mut f, 1104.0)[0].is_nan());
        assert_eq!(f.end_due(u64::MAX), Ended::default(), "0 s: until cleared");
        f.set_baro(0, 3.0, 0.0);
        assert!(pressures(&mut f, 1105.0).is_empty());
        f.set_baro(0, 0.0, 0.0);
        assert_eq!(pressures(&mut f, 1106.0), vec![1106.0]);
    }

    #[test]
    fn a_frozen_attitude_repeats_its_values_with_a_running_time() {
        let mut f = SensorFaults::default();
        let mut m = vec![attitude(1000, 0.1)];
        f.apply(&mut m);
        f.freeze_attitude(0, 1.0);
        let mut m = vec![attitude(1020, 0.2)];
        f.apply(&mut m);
        assert_eq!(m, vec![attitude(1020, 0.1)]);
        assert!(f.end_due(1_000_000).attitude);
        let mut m = vec![attitude(1040, 0.3)];
        f.apply(&mut m);
        assert_eq!(m, vec![attitude(1040, 0.3)]);
    }
}
