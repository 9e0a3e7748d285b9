//! The second plant form: Healey & Lienard's (1993) NPS AUV II model, non-dimensional
//! ("prime") derivatives scaled by ½ρL^k, strip-theory cross-flow drag, and the propeller
//! terms "…n" weighted by ε (docs/reference/auv-model.md §4; the arrangement of Fossen's MSS `npsauv.m`).
//! `sitl/models/nps-auv2.toml` holds the numbers. Owns the coefficient set of the form, its
//! mass matrix and its rigid-body and hydrodynamic forces; pure functions, no clock, no I/O.
//!
//! Conventions as the REMUS form's (`dynamics.rs`): x forward, y starboard, z down, origin at
//! the centre of buoyancy; hydrodynamic terms on ν_r = ν − ν_c, rigid-body terms on ν. Where
//! MSS folds the rigid-body Coriolis terms into its hydrodynamic sums (the "m" inside
//! (m + X_vr), and the inertia products), they are written out here as Fossen's C_RB(ν)ν with
//! the full inertia tensor, so each term is counted once. Three deliberate choices:
//! - the rigid-body terms are Fossen's textbook ones; MSS writes two of them with the opposite
//!   sign (heave's m(u q − v p + z_g(p² + q²)), pitch's (I_z − I_x) p r), which moves the
//!   longitudinal eigenvalues from −0.660 ± 0.564j to −0.676 ± 0.153j (README "Other vehicles");
//! - the cross-flow pitch moment integrates x · dZ of the same local heave velocity w − x q
//!   that gives the heave force (MSS's loop uses w + x q in the moment, which flips the sign of
//!   its w part; the two agree at w = 0, so the linearisation is the same);
//! - the bow planes are held at zero (the daemon drives the stern planes and rudder only), so
//!   their terms (X_qδb/2, X_wδb/2, Z_δb/2, K_δb/2, M_δb/2) are not in the set.

use super::coefficients::coefficient_set;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

coefficient_set! {
    /// Every coefficient of the Healey–Lienard form: dimensional mass properties and geometry,
    /// then the prime derivatives of Healey & Lienard (1993) as MSS `npsauv.m` carries them
    /// (dimensionless; scaled by ½ρL², ½ρL³, ½ρL⁴ or ½ρL⁵ as in docs/reference/auv-model.md §4).
    HealeyLienard {
    /// Weight (N).
    W: Positive,
    /// Buoyancy of the fully submerged hull (N).
    B: NonNegative,
    /// Gravitational acceleration used for the mass m = W/g (m/s²).
    g: Positive,
    /// Water density (kg/m³).
    rho: Positive,
    /// Hull depth (m) the free-surface model treats as a cylinder's diameter.
    d: Positive,
    /// Length (m), the scale of every prime coefficient.
    L: Positive,
    /// Centre of gravity and of buoyancy w.r.t. the body origin (m).
    xg: Finite,
    yg: Finite,
    zg: Finite,
    xb: Finite,
    yb: Finite,
    zb: Finite,
    /// Moments of inertia (kg m²).
    Ixx: Positive,
    Iyy: Positive,
    Izz: Positive,
    /// Products of inertia (kg m²), in the tensor as [Ixx −Ixy −Ixz; −Ixy Iyy −Iyz; −Ixz −Iyz Izz].
    Ixy: Finite,
    Iyz: Finite,
    Ixz: Finite,
    /// Cross-flow drag coefficients in sway and heave, and the section's height and width (m)
    /// of the strip-theory integral (ten strips over the length).
    Cdy: NonNegative,
    Cdz: NonNegative,
    Hx: Positive,
    Bx: Positive,
    /// Axial drag coefficient: X = ½ρL² C_d0 (|η|η − 1) u², η = eta_n n / u.
    Cd0: Positive,
    /// Propeller advance ratio scale (m/rad): η = eta_n n / u, n in rad/s.
    eta_n: Positive,
    /// Thrust coefficient of the ε weighting: C_t = Ct_eta L² |η|η / 2.
    Ct_eta: Positive,
    // Surge (prime).
    X_pp: Finite,
    X_qq: Finite,
    X_rr: Finite,
    X_pr: Finite,
    X_udot: Finite,
    X_wq: Finite,
    X_vp: Finite,
    X_vr: Finite,
    X_qds: Finite,
    X_rdr: Finite,
    X_vv: Finite,
    X_ww: Finite,
    X_vdr: Finite,
    X_wds: Finite,
    X_dsds: Finite,
    X_drdr: Finite,
    X_qdsn: Finite,
    X_wdsn: Finite,
    X_dsdsn: Finite,
    // Sway.
    Y_pdot: Finite,
    Y_rdot: Finite,
    Y_pq: Finite,
    Y_qr: Finite,
    Y_vdot: Finite,
    Y_p: Finite,
    Y_r: Finite,
    Y_vq: Finite,
    Y_wp: Finite,
    Y_wr: Finite,
    Y_v: Finite,
    Y_vw: Finite,
    Y_dr: Finite,
    // Heave.
    Z_qdot: Finite,
    Z_pp: Finite,
    Z_pr: Finite,
    Z_rr: Finite,
    Z_wdot: Finite,
    Z_q: Finite,
    Z_vp: Finite,
    Z_vr: Finite,
    Z_w: Finite,
    Z_vv: Finite,
    Z_ds: Finite,
    Z_qn: Finite,
    Z_wn: Finite,
    Z_dsn: Finite,
    // Roll.
    K_pdot: Finite,
    K_rdot: Finite,
    K_pq: Finite,
    K_qr: Finite,
    K_vdot: Finite,
    K_p: Finite,
    K_r: Finite,
    K_vq: Finite,
    K_wp: Finite,
    K_wr: Finite,
    K_v: Finite,
    K_vw: Finite,
    K_pn: Finite,
    // Pitch.
    M_qdot: Finite,
    M_pp: Finite,
    M_pr: Finite,
    M_rr: Finite,
    M_wdot: Finite,
    M_uq: Finite,
    M_vp: Finite,
    M_vr: Finite,
    M_uw: Finite,
    M_vv: Finite,
    M_ds: Finite,
    M_qn: Finite,
    M_wn: Finite,
    M_dsn: Finite,
    // Yaw.
    N_pdot: Finite,
    N_rdot: Finite,
    N_pq: Finite,
    N_qr: Finite,
    N_vdot: Finite,
    N_p: Finite,
    N_r: Finite,
    N_vq: Finite,
    N_wp: Finite,
    N_wr: Finite,
    N_v: Finite,
    N_vw: Finite,
    N_dr: Finite,
    }
}

/// Strips of the cross-flow integral: stations at −L/2, −L/2 + L/10, …, +L/2 (MSS's).
const CROSS_FLOW_STRIPS: usize = 10;

/// Below this speed (m/s) the advance ratio η is evaluated at it, so that ε stays finite at
/// rest (every ε term is multiplied by u, so it vanishes there anyway).
const ETA_MIN_SPEED: f64 = 0.1;

/// ½ρL^k for k = 2 … 5.
#[derive(Debug, Clone, Copy)]
struct Scale {
    r2: f64,
    r3: f64,
    r4: f64,
    r5: f64,
}

impl HealeyLienard {
    fn scale(&self) -> Scale {
        let half_rho = 0.5 * self.rho;
        let l = self.L;
        Scale {
            r2: half_rho * l * l,
            r3: half_rho * l * l * l,
            r4: half_rho * l * l * l * l,
            r5: half_rho * l * l * l * l * l,
        }
    }

    /// Rigid-body mass m = W/g (kg).
    pub fn mass(&self) -> f64 {
        self.W / self.g
    }

    /// The inertia tensor about the origin (kg m²).
    fn inertia(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.Ixx, -self.Ixy, -self.Ixz, //
            -self.Ixy, self.Iyy, -self.Iyz, //
            -self.Ixz, -self.Iyz, self.Izz,
        )
    }

    /// The rigid-body mass matrix M_RB about the origin with the CG at r_g.
    fn rigid_mass_matrix(&self) -> Matrix6<f64> {
        let m = self.mass();
        let s = skew(&Vector3::new(self.xg, self.yg, self.zg)) * m;
        let mut mass = Matrix6::zeros();
        mass.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * m));
        mass.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s));
        mass.fixed_view_mut::<3, 3>(3, 0).copy_from(&s);
        mass.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.inertia());
        mass
    }

    /// The added-mass matrix M_A = ½ρL³ T M_A′ T, T = diag(1, 1, 1, L, L, L).
    pub fn added_mass_matrix(&self) -> Matrix6<f64> {
        #[rustfmt::skip]
        let prime = Matrix6::new(
            self.X_udot, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, self.Y_vdot, 0.0, self.Y_pdot, 0.0, self.Y_rdot,
            0.0, 0.0, self.Z_wdot, 0.0, self.Z_qdot, 0.0,
            0.0, self.K_vdot, 0.0, self.K_pdot, 0.0, self.K_rdot,
            0.0, 0.0, self.M_wdot, 0.0, self.M_qdot, 0.0,
            0.0, self.N_vdot, 0.0, self.N_pdot, 0.0, self.N_rdot,
        );
        let l = self.L;
        let t = Matrix6::from_diagonal(&Vector6::new(1.0, 1.0, 1.0, l, l, l));
        -(t * prime * t) * self.scale().r3
    }

    /// M = M_RB + M_A.
    pub fn mass_matrix(&self) -> Matrix6<f64> {
        self.rigid_mass_matrix() + self.added_mass_matrix()
    }

    /// Thrust (N) at shaft speed `n` (rad/s) in steady advance (η = 1 at the speed it drives):
    /// T = ½ρL² C_d0 eta_n² n|n|.
    pub fn shaft_thrust(&self, n: f64) -> f64 {
        self.scale().r2 * self.Cd0 * self.eta_n * self.eta_n * n * n.abs()
    }

    /// The axial drag coefficient in X = X_uabsu u|u| (kg/m): −½ρL² C_d0.
    pub fn axial_drag(&self) -> f64 {
        -self.scale().r2 * self.Cd0
    }

    /// −C_RB(ν)ν: the rigid body's Coriolis and centripetal forces on ν (Fossen), with the
    /// CG at r_g and the full inertia tensor.
    pub(crate) fn rigid_forces(&self, nu: &Vector6<f64>) -> Vector6<f64> {
        let m = self.mass();
        let v = Vector3::new(nu[0], nu[1], nu[2]);
        let omega = Vector3::new(nu[3], nu[4], nu[5]);
        let r_g = Vector3::new(self.xg, self.yg, self.zg);
        let omega_v = omega.cross(&v);
        let force = -(omega_v + omega.cross(&omega.cross(&r_g))) * m;
        let moment = -(r_g.cross(&omega_v) * m + omega.cross(&(self.inertia() * omega)));
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// The hydrodynamic forces and moments on ν_r = (u, v, w) relative to the water and the
    /// rates (p, q, r), with the stern plane `ds`, rudder `dr` and propeller thrust `thrust_n`
    /// (which sets ε): the prime derivatives, the axial drag, and the cross-flow.
    pub(crate) fn hydro_forces(
        &self,
        relative: &Vector3<f64>,
        rates: &Vector3<f64>,
        ds: f64,
        dr: f64,
        thrust_n: f64,
    ) -> Vector6<f64> {
        let Scale { r2, r3, r4, r5 } = self.scale();
        let (u, v, w) = (relative.x, relative.y, relative.z);
        let (p, q, r) = (rates.x, rates.y, rates.z);
        let eu = self.epsilon(u, thrust_n) * u;
        let uu = u * u;

        let x = r2 * (self.X_vv * v * v + self.X_ww * w * w)
            + r3 * (self.X_vr * v * r + self.X_wq * w * q + self.X_vp * v * p)
            + r4 * (self.X_qq * q * q + self.X_rr * r * r + self.X_pr * p * r + self.X_pp * p * p)
            + r3 * (self.X_rdr * u * r * dr + self.X_qds * u * q * ds)
            + r2 * (self.X_vdr * u * v * dr
                + self.X_wds * u * w * ds
                + (self.X_dsds * ds * ds + self.X_drdr * dr * dr) * uu)
            + r3 * self.X_qdsn * eu * q * ds
            + r2 * (self.X_wdsn * eu * w * ds + self.X_dsdsn * eu * u * ds * ds)
            - r2 * self.Cd0 * u * u.abs();
        let y = r2 * (self.Y_v * u * v + self.Y_vw * v * w)
            + r3 * (self.Y_p * u * p
                + self.Y_r * u * r
                + self.Y_vq * v * q
                + self.Y_wp * w * p
                + self.Y_wr * w * r)
            + r4 * (self.Y_pq * p * q + self.Y_qr * q * r)
            + r2 * self.Y_dr * uu * dr;
        let z = r2 * (self.Z_w * u * w + self.Z_vv * v * v)
            + r3 * (self.Z_q * u * q + self.Z_vp * v * p + self.Z_vr * v * r)
            + r4 * (self.Z_pp * p * p + self.Z_pr * p * r + self.Z_rr * r * r)
            + r2 * self.Z_ds * uu * ds
            + r3 * self.Z_qn * eu * q
            + r2 * (self.Z_wn * eu * w + self.Z_dsn * eu * u * ds);
        let k = r3 * (self.K_v * u * v + self.K_vw * v * w)
            + r4 * (self.K_p * u * p
                + self.K_r * u * r
                + self.K_vq * v * q
                + self.K_wp * w * p
                + self.K_wr * w * r)
            + r5 * (self.K_pq * p * q + self.K_qr * q * r)
            + r4 * self.K_pn * eu * p;
        let m = r3 * (self.M_uw * u * w + self.M_vv * v * v)
            + r4 * (self.M_uq * u * q + self.M_vp * v * p + self.M_vr * v * r)
            + r5 * (self.M_pp * p * p + self.M_pr * p * r + self.M_rr * r * r)
            + r3 * self.M_ds * uu * ds
            + r4 * self.M_qn * eu * q
            + r3 * (self.M_wn * eu * w + self.M_dsn * eu * u * ds);
        let n = r3 * (self.N_v * u * v + self.N_vw * v * w)
            + r4 * (self.N_p * u * p
                + self.N_r * u * r
                + self.N_vq * v * q
                + self.N_wp * w * p
                + self.N_wr * w * r)
            + r5 * (self.N_pq * p * q + self.N_qr * q * r)
            + r3 * self.N_dr * uu * dr;
        Vector6::new(x, y, z, k, m, n) + self.cross_flow(v, w, q, r)
    }

    /// ε of the "…n" terms: 0 when the propeller drives the speed it is at (η = 1), −1 with
    /// the propeller stopped. η|η| follows from the thrust: T = ½ρL² C_d0 η|η| u|u|.
    fn epsilon(&self, u: f64, thrust_n: f64) -> f64 {
        let r2 = self.scale().r2;
        let sign_u = if u < 0.0 { -1.0 } else { 1.0 };
        let u_eta = sign_u * u.abs().max(ETA_MIN_SPEED);
        let eta_abs_eta = thrust_n / (r2 * self.Cd0 * u_eta * u_eta.abs());
        let half_ct = 0.5 * self.Ct_eta * self.L * self.L;
        let ct = half_ct * eta_abs_eta;
        let sign_n = if thrust_n > 0.0 {
            1.0
        } else if thrust_n < 0.0 {
            -1.0
        } else {
            0.0
        };
        -1.0 + sign_n / sign_u * ((ct + 1.0).max(0.0).sqrt() - 1.0) / ((half_ct + 1.0).sqrt() - 1.0)
    }

    /// Strip-theory cross-flow drag of a block-shaped hull: at each station x the local sway
    /// v + x r and heave w − x q meet a drag ½ρ (C_dy H v_l² + C_dz B w_l²) along the local
    /// cross-flow direction; Y, Z and the moments N = Σ x dY, M = −Σ x dZ.
    fn cross_flow(&self, v: f64, w: f64, q: f64, r: f64) -> Vector6<f64> {
        let dx = self.L / CROSS_FLOW_STRIPS as f64;
        let (mut y, mut z, mut m, mut n) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..=CROSS_FLOW_STRIPS {
            let x = -0.5 * self.L + i as f64 * dx;
            let (vl, wl) = (v + x * r, w - x * q);
            let speed = (vl * vl + wl * wl).sqrt() + 1e-6;
            let drag = self.Cdy * self.Hx * vl * vl + self.Cdz * self.Bx * wl * wl;
            let dy = -dx * drag * vl / speed;
            let dz = -dx * drag * wl / speed;
            y += dy;
            z += dz;
            n += x * dy;
            m -= x * dz;
        }
        let half_rho = 0.5 * self.rho;
        Vector6::new(0.0, y, z, 0.0, m, n) * half_rho
    }
}

/// S(a) with S(a) b = a × b.
fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Model;

    fn nps() -> HealeyLienard {
        match *Model::builtin("nps-auv2").expect("built in").hull() {
            crate::plant::Hull::HealeyLienard(h) => h,
            other => panic!("nps-auv2 is not the Healey-Lienard form: {other:?}"),
        }
    }

    #[test]
    fn the_rigid_body_forces_are_fossens_written_out() {
        // Fossen's 6-DOF rigid-body equations written out (Fossen 2011, (3.19)–(3.20), the
        // terms other than ν̇ moved to the right). MSS npsauv.m writes the same terms with
        // the sign of two flipped: heave's m(u q − v p + z_g(p² + q²)) and pitch's
        // (I_z − I_x) p r. Everything else agrees with it.
        let h = nps();
        let m = h.mass();
        let nu = Vector6::new(1.8, 0.1, -0.05, 0.02, 0.03, -0.04);
        let (u, v, w, p, q, r) = (nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]);
        let (xg, yg, zg) = (h.xg, h.yg, h.zg);
        let (ix, iy, iz, ixy, iyz, ixz) = (h.Ixx, h.Iyy, h.Izz, h.Ixy, h.Iyz, h.Ixz);
        let expected = Vector6::new(
            m * (v * r - w * q + xg * (q * q + r * r) - yg * p * q - zg * p * r),
            -m * (u * r - w * p + xg * p * q - yg * (p * p + r * r) + zg * q * r),
            -m * (v * p - u * q + xg * p * r + yg * q * r - zg * (p * p + q * q)),
            (iy - iz) * q * r - ixy * p * r - (r * r - q * q) * iyz + ixz * p * q
                - m * (yg * (v * p - u * q) - zg * (u * r - w * p)),
            (iz - ix) * p * r + ixy * q * r - iyz * p * q - (p * p - r * r) * ixz
                + m * (xg * (v * p - u * q) - zg * (w * q - v * r)),
            (ix - iy) * p * q + (p * p - q * q) * ixy + iyz * p * r
                - ixz * q * r
                - m * (xg * (u * r - w * p) - yg * (w * q - v * r)),
        );
        let got = h.rigid_forces(&nu);
        for i in 0..6 {
            assert!(
                (got[i] - expected[i]).abs() < 1e-9 * (1.0 + expected[i].abs()),
                "row {i}: {} vs {}",
                got[i],
                expected[i]
            );
        }
    }

    #[test]
    fn epsilon_is_zero_at_the_speed_the_propeller_drives_and_minus_one_stopped() {
        let h = nps();
        let u = 1.8;
        let steady = -h.axial_drag() * u * u;
        assert!(h.epsilon(u, steady).abs() < 1e-12);
        assert_eq!(h.epsilon(u, 0.0), -1.0);
        assert!(h.epsilon(u, 2.0 * steady) > 0.0);
        assert!(h.epsilon(0.0, steady).is_finite());
        // The shaft speed that drives u in steady advance: eta_n n = u.
        let n = u / h.eta_n;
        assert!((h.shaft_thrust(n) - steady).abs() < 1e-9 * steady);
    }

    #[test]
    fn cross_flow_opposes_the_local_motion_and_damps_pitch() {
        let h = nps();
        let heave = h.cross_flow(0.0, 0.3, 0.0, 0.0);
        assert!(
            heave[2] < 0.0,
            "a downward heave meets an upward drag: {heave}"
        );
        assert!(
            heave[4].abs() < 1e-9 * heave[2].abs(),
            "symmetric stations: no moment"
        );
        let pitch = h.cross_flow(0.0, 0.0, 0.1, 0.0);
        assert!(
            pitch[4] < 0.0,
            "a nose-up rate meets a nose-down moment: {pitch}"
        );
        let yaw = h.cross_flow(0.0, 0.0, 0.0, 0.1);
        assert!(yaw[5] < 0.0, "a yaw rate meets an opposing moment: {yaw}");
        // The same local heave at the bow and at the stern: heave + pitch as the sum.
        let both = h.cross_flow(0.0, 0.2, 0.05, 0.0);
        assert!(both.iter().all(|f| f.is_finite()));
    }
}
