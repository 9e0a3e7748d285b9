//! The named coefficient sets of the plant forms: one `f64` field per coefficient, with the
//! ASCII key spelled from the source's table name (`|x|` → `abs` + x, a dot → `dot`, δs → `ds`,
//! δr → `dr`, e.g. `M_qabsq` for M_q|q|). This file holds Prestero's set (the REMUS form) and
//! the macro that declares a set; `healey_lienard.rs` declares the NPS AUV II form's. The key
//! lists are the contract that model files and scenario overrides use. Owns the names and the
//! per-key value rules; knows nothing of files.

/// What every coefficient set offers the model file parser and the overrides.
pub(crate) trait CoefficientSet: Copy + PartialEq + std::fmt::Debug {
    /// Every key, in declaration order.
    const KEYS: &'static [&'static str];
    /// All coefficients NaN: the starting point of a load that must fill every key.
    fn unset() -> Self;
    /// The value of `key`, or `None` for a key that does not exist.
    fn get(&self, key: &str) -> Option<f64>;
    fn slot(&mut self, key: &str) -> Option<&mut f64>;
    /// The rule a value of `key` must obey (`None` for an unknown key).
    fn rule(key: &str) -> Option<Rule>;
}

macro_rules! coefficient_set {
    ($(#[$sdoc:meta])* $name:ident { $( $(#[$doc:meta])* $field:ident : $rule:ident ),* $(,)? }) => {
        $(#[$sdoc])*
        #[allow(non_snake_case)]
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name {
            $( $(#[$doc])* pub $field: f64, )*
        }

        impl $crate::plant::coefficients::CoefficientSet for $name {
            const KEYS: &'static [&'static str] = &[$(stringify!($field)),*];

            fn unset() -> Self {
                Self { $( $field: f64::NAN, )* }
            }

            fn get(&self, key: &str) -> Option<f64> {
                match key {
                    $( stringify!($field) => Some(self.$field), )*
                    _ => None,
                }
            }

            fn slot(&mut self, key: &str) -> Option<&mut f64> {
                match key {
                    $( stringify!($field) => Some(&mut self.$field), )*
                    _ => None,
                }
            }

            fn rule(key: &str) -> Option<$crate::plant::coefficients::Rule> {
                use $crate::plant::coefficients::Rule;
                match key {
                    $( stringify!($field) => Some(Rule::$rule), )*
                    _ => None,
                }
            }
        }

        impl $name {
            /// Every key, in declaration order.
            pub const KEYS: &'static [&'static str] =
                <Self as $crate::plant::coefficients::CoefficientSet>::KEYS;

            /// The value of `key`, or `None` for a key that does not exist.
            pub fn get(&self, key: &str) -> Option<f64> {
                <Self as $crate::plant::coefficients::CoefficientSet>::get(self, key)
            }
        }
    };
}

pub(crate) use coefficient_set;

/// What a coefficient's value must satisfy beyond being finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Rule {
    /// Any finite number (hydrodynamic derivatives may take either sign in a variant).
    Finite,
    /// Strictly positive (weight, density, inertia, diameter, gravity).
    Positive,
    /// Zero or positive (buoyancy).
    NonNegative,
}

impl Rule {
    pub(crate) fn check(self, value: f64) -> Result<(), &'static str> {
        if !value.is_finite() {
            return Err("must be a finite number");
        }
        match self {
            Self::Finite => Ok(()),
            Self::Positive if value > 0.0 => Ok(()),
            Self::Positive => Err("must be greater than 0"),
            Self::NonNegative if value >= 0.0 => Ok(()),
            Self::NonNegative => Err("must be 0 or greater"),
        }
    }
}

coefficient_set! {
    /// Every coefficient of Prestero's REMUS form (Table B.1, docs/reference/auv-model.md §2.3), SI units
    /// (see `sitl/models/remus100.toml`).
    Coefficients {
    /// Weight (N).
    W: Positive,
    /// Buoyancy of the fully submerged hull (N).
    B: NonNegative,
    /// Gravitational acceleration used for the mass m = W/g (m/s²).
    g: Positive,
    /// Water density (kg/m³).
    rho: Positive,
    /// Hull diameter (m); the surface model treats the hull as a cylinder of this diameter.
    d: Positive,
    /// Hull length (m); the surface model's cylinder spans ±L/2 about the centre of buoyancy.
    L: Positive,
    /// Centre of gravity w.r.t. the body origin (the centre of buoyancy), m.
    xg: Finite,
    yg: Finite,
    zg: Finite,
    /// Centre of buoyancy w.r.t. the body origin, m.
    xb: Finite,
    yb: Finite,
    zb: Finite,
    /// Moments of inertia about the origin (kg m²); products of inertia are zero.
    Ixx: Positive,
    Iyy: Positive,
    Izz: Positive,
    // Surge.
    X_uabsu: Finite,
    X_udot: Finite,
    X_wq: Finite,
    X_qq: Finite,
    X_vr: Finite,
    X_rr: Finite,
    /// Nominal propeller thrust (N), Prestero's constant X_prop.
    X_prop: Finite,
    /// Thrust per shaft speed squared, T = X_nabsn n|n| (N s²/rad²).
    X_nabsn: Finite,
    // Sway.
    Y_vabsv: Finite,
    Y_rabsr: Finite,
    Y_uv: Finite,
    Y_vdot: Finite,
    Y_rdot: Finite,
    Y_ur: Finite,
    Y_wp: Finite,
    Y_pq: Finite,
    Y_uudr: Finite,
    // Heave.
    Z_wabsw: Finite,
    Z_qabsq: Finite,
    Z_uw: Finite,
    Z_wdot: Finite,
    Z_qdot: Finite,
    Z_uq: Finite,
    Z_vp: Finite,
    Z_rp: Finite,
    Z_uuds: Finite,
    // Roll.
    K_pabsp: Finite,
    K_pdot: Finite,
    /// Nominal propeller roll torque (N m), Prestero's constant K_prop.
    K_prop: Finite,
    /// Propeller torque per shaft speed squared, Q = K_nabsn n|n| (N m s²/rad²).
    K_nabsn: Finite,
    // Pitch.
    M_wabsw: Finite,
    M_qabsq: Finite,
    M_uw: Finite,
    M_wdot: Finite,
    M_qdot: Finite,
    M_uq: Finite,
    M_rp: Finite,
    M_vp: Finite,
    M_uuds: Finite,
    // Yaw.
    N_vabsv: Finite,
    N_rabsr: Finite,
    N_uv: Finite,
    N_vdot: Finite,
    N_rdot: Finite,
    N_ur: Finite,
    N_wp: Finite,
    N_pq: Finite,
    N_uudr: Finite,
}
}
