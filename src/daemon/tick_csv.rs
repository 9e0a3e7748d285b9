//! The daemon's tick CSV (`logs/depthhold-*.csv`), its columns defined once: [`Col`] names each
//! column, in order, with the header name and the format its writer uses beside it, and
//! [`Columns`] finds them again in a header read back — so a reader names a column by a
//! variant (a typo does not compile) and a log written before a column existed reads it as
//! absent. Pure formatting and parsing: no files.

use super::report::TickRow;
use crate::control::Fault;
use crate::control::altitude::AltitudeGoal;
use std::fmt::Write as _;
use std::sync::LazyLock;

/// One column of the tick CSV, in the file's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Col {
    Seq,
    T,
    Wall,
    State,
    Z,
    ZDot,
    PitchDeg,
    QDps,
    U,
    W,
    ZD,
    ZDDot,
    X1,
    X2Deg,
    X3Dps,
    ThetaCmdDeg,
    SternDeg,
    RudderDeg,
    ThrustN,
    PwmS,
    PwmR,
    PwmT,
    Fault,
    Frozen,
    Glitches,
    ZNoise,
    RollDeg,
    PDps,
    RDps,
    YawDeg,
    Ident,
    SeafloorM,
    AltGoal,
    AltGoalM,
    DHat,
    ThetaDev,
}

impl Col {
    /// Every column, in the file's order.
    pub const ALL: [Self; 36] = [
        Self::Seq,
        Self::T,
        Self::Wall,
        Self::State,
        Self::Z,
        Self::ZDot,
        Self::PitchDeg,
        Self::QDps,
        Self::U,
        Self::W,
        Self::ZD,
        Self::ZDDot,
        Self::X1,
        Self::X2Deg,
        Self::X3Dps,
        Self::ThetaCmdDeg,
        Self::SternDeg,
        Self::RudderDeg,
        Self::ThrustN,
        Self::PwmS,
        Self::PwmR,
        Self::PwmT,
        Self::Fault,
        Self::Frozen,
        Self::Glitches,
        Self::ZNoise,
        Self::RollDeg,
        Self::PDps,
        Self::RDps,
        Self::YawDeg,
        Self::Ident,
        Self::SeafloorM,
        Self::AltGoal,
        Self::AltGoalM,
        Self::DHat,
        Self::ThetaDev,
    ];

    /// The column's name in the header.
    pub fn name(self) -> &'static str {
        match self {
            Self::Seq => "seq",
            Self::T => "t",
            Self::Wall => "wall",
            Self::State => "state",
            Self::Z => "z",
            Self::ZDot => "z_dot",
            Self::PitchDeg => "pitch_deg",
            Self::QDps => "q_dps",
            Self::U => "u",
            Self::W => "w",
            Self::ZD => "z_d",
            Self::ZDDot => "z_d_dot",
            Self::X1 => "x1",
            Self::X2Deg => "x2_deg",
            Self::X3Dps => "x3_dps",
            Self::ThetaCmdDeg => "theta_cmd_deg",
            Self::SternDeg => "stern_deg",
            Self::RudderDeg => "rudder_deg",
            Self::ThrustN => "thrust_n",
            Self::PwmS => "pwm_s",
            Self::PwmR => "pwm_r",
            Self::PwmT => "pwm_t",
            Self::Fault => "fault",
            Self::Frozen => "frozen",
            Self::Glitches => "glitches",
            Self::ZNoise => "z_noise",
            Self::RollDeg => "roll_deg",
            Self::PDps => "p_dps",
            Self::RDps => "r_dps",
            Self::YawDeg => "yaw_deg",
            Self::Ident => "ident",
            Self::SeafloorM => "seafloor_m",
            Self::AltGoal => "alt_goal",
            Self::AltGoalM => "alt_goal_m",
            Self::DHat => "d_hat",
            Self::ThetaDev => "theta_dev",
        }
    }

    /// Append this column's field of `r` (no separator).
    fn write(self, r: &TickRow, out: &mut String) {
        let d = f64::to_degrees;
        let _ = match self {
            Self::Seq => write!(out, "{}", r.seq),
            Self::T => write!(out, "{:.3}", r.t),
            Self::Wall => write!(out, "{:.4}", r.wall),
            Self::State => write!(out, "{}", r.state.name()),
            Self::Z => write!(out, "{:.4}", r.z),
            Self::ZDot => write!(out, "{:.4}", r.z_dot),
            Self::PitchDeg => write!(out, "{:.3}", d(r.pitch)),
            Self::QDps => write!(out, "{:.3}", d(r.q)),
            Self::U => write!(out, "{:.3}", r.u),
            Self::W => write!(out, "{:.4}", r.w),
            Self::ZD => write!(out, "{:.4}", r.z_d),
            Self::ZDDot => write!(out, "{:.4}", r.z_d_dot),
            Self::X1 => write!(out, "{:.4}", r.x1),
            Self::X2Deg => write!(out, "{:.3}", d(r.x2)),
            Self::X3Dps => write!(out, "{:.3}", d(r.x3)),
            Self::ThetaCmdDeg => write!(out, "{:.3}", d(r.theta_cmd)),
            Self::SternDeg => write!(out, "{:.3}", d(r.stern)),
            Self::RudderDeg => write!(out, "{:.3}", d(r.rudder)),
            Self::ThrustN => write!(out, "{:.3}", r.thrust),
            Self::PwmS => write!(out, "{}", r.pwm[0]),
            Self::PwmR => write!(out, "{}", r.pwm[1]),
            Self::PwmT => write!(out, "{}", r.pwm[2]),
            Self::Fault => write!(out, "{}", r.fault.map_or("", fault_code)),
            Self::Frozen => write!(out, "{}", u8::from(r.adaptation_frozen)),
            Self::Glitches => write!(out, "{}", r.glitches),
            Self::ZNoise => write!(out, "{:.4}", r.z_noise),
            Self::RollDeg => write!(out, "{:.3}", d(r.roll)),
            Self::PDps => write!(out, "{:.3}", d(r.p)),
            Self::RDps => write!(out, "{:.3}", d(r.r)),
            Self::YawDeg => write!(out, "{:.3}", d(r.yaw)),
            Self::Ident => write!(out, "{}", r.ident),
            Self::SeafloorM => write!(out, "{:.3}", r.seafloor),
            Self::AltGoal => write!(out, "{}", altitude_fields(r.altitude).0),
            Self::AltGoalM => write!(out, "{:.3}", altitude_fields(r.altitude).1),
            Self::DHat => write!(out, "{:.5}", r.d_hat),
            Self::ThetaDev => write!(out, "{:.4}", r.theta_dev),
        };
    }
}

/// The header line (without newline): the columns' names joined by commas.
pub fn header() -> &'static str {
    static HEADER: LazyLock<String> = LazyLock::new(|| {
        Col::ALL
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>()
            .join(",")
    });
    &HEADER
}

/// One CSV line (with newline) for a tick, appended to `out`.
pub fn csv_row(r: &TickRow, out: &mut String) {
    for (i, c) in Col::ALL.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        c.write(r, out);
    }
    out.push('\n');
}

/// The altitude hold's goal as the CSV writes it: its name and depth.
fn altitude_fields(g: Option<AltitudeGoal>) -> (&'static str, f64) {
    match g {
        None => ("", f64::NAN),
        Some(AltitudeGoal::Track { depth }) => ("track", depth),
        Some(AltitudeGoal::PullUp { depth }) => ("pull_up", depth),
        Some(AltitudeGoal::Lost) => ("lost", f64::NAN),
    }
}

/// A short, comma-free name of a fault for the CSV.
pub fn fault_code(f: Fault) -> &'static str {
    match f {
        Fault::NonFiniteTime => "non_finite_time",
        Fault::NonFiniteMeasurement(_) => "non_finite_measurement",
        Fault::NonFiniteReference(_) => "non_finite_reference",
        Fault::TooSlow { .. } => "too_slow",
        Fault::AttitudeSingular { .. } => "attitude_singular",
        Fault::NoFinAuthority { .. } => "no_fin_authority",
        Fault::NotEngaged => "not_engaged",
        Fault::NoState => "no_state",
    }
}

/// Where each column is in a header read back (a log of another version may lack some).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    at: [Option<usize>; 36],
    width: usize,
}

impl Columns {
    /// The columns of a header line.
    pub fn parse(header: &str) -> Self {
        let names: Vec<&str> = header.trim_end().split(',').map(str::trim).collect();
        let mut at = [None; 36];
        for (slot, c) in at.iter_mut().zip(Col::ALL) {
            *slot = names.iter().position(|n| *n == c.name());
        }
        Self {
            at,
            width: names.len(),
        }
    }

    /// How many fields a row of this header has.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Whether the header has `c`.
    pub fn has(&self, c: Col) -> bool {
        self.at[c as usize].is_some()
    }

    /// The first of `cols` the header lacks.
    pub fn missing(&self, cols: &[Col]) -> Option<Col> {
        cols.iter().copied().find(|c| !self.has(*c))
    }

    /// Field `c` of a row split at commas (`None`: the header lacks it or the row is short).
    pub fn field<'a>(&self, fields: &[&'a str], c: Col) -> Option<&'a str> {
        self.at[c as usize].and_then(|i| fields.get(i).copied())
    }

    /// Field `c` as a number (NaN when absent, empty or not a number).
    pub fn num(&self, fields: &[&str], c: Col) -> f64 {
        self.field(fields, c)
            .and_then(|f| f.parse().ok())
            .unwrap_or(f64::NAN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::report::tests::row;

    #[test]
    fn the_header_is_the_one_logs_have_always_had() {
        assert_eq!(
            header(),
            "seq,t,wall,state,z,z_dot,pitch_deg,q_dps,u,w,z_d,z_d_dot,x1,x2_deg,x3_dps,\
             theta_cmd_deg,stern_deg,rudder_deg,thrust_n,pwm_s,pwm_r,pwm_t,fault,frozen,\
             glitches,z_noise,roll_deg,p_dps,r_dps,yaw_deg,ident,seafloor_m,alt_goal,\
             alt_goal_m,d_hat,theta_dev"
        );
    }

    #[test]
    fn a_row_has_a_field_per_column_and_reads_back_by_column() {
        let mut s = String::new();
        csv_row(&row(), &mut s);
        assert_eq!(
            s,
            "7,12.340,1.0000,ENGAGED,10.0500,0.0100,1.146,0.000,1.540,0.0000,10.0000,0.0000,\
             0.0500,0.000,0.000,0.573,-5.730,0.000,3.800,1347,1500,1627,too_slow,0,2,0.0200,\
             0.573,0.000,-1.146,57.296,2,20.000,track,15.000,-0.01200,0.2500\n"
        );
        let cols = Columns::parse(header());
        let fields: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(fields.len(), cols.width());
        assert_eq!(cols.field(&fields, Col::State), Some("ENGAGED"));
        assert_eq!(cols.field(&fields, Col::Fault), Some("too_slow"));
        assert_eq!(cols.num(&fields, Col::PwmS), 1347.0);
        assert_eq!(cols.num(&fields, Col::DHat), -0.012);
    }

    #[test]
    fn the_list_is_in_the_enums_order() {
        // `Columns` indexes by `c as usize`: the list and the enum must agree.
        for (i, c) in Col::ALL.iter().enumerate() {
            assert_eq!(*c as usize, i, "{c:?}");
        }
    }

    #[test]
    fn an_older_header_lacks_the_newer_columns() {
        let cols = Columns::parse("seq,t,wall,state,z,z_d,x1");
        assert!(cols.has(Col::X1));
        assert_eq!(
            cols.missing(&[Col::T, Col::RollDeg, Col::DHat]),
            Some(Col::RollDeg)
        );
        assert!(cols.num(&["1", "2"], Col::Z).is_nan(), "a short row");
    }
}
