//! The equations of motion: Prestero's explicit REMUS force equations (docs/reference/auv-model.md §2.3) with
//! the rigid-body terms written out in full (Fossen's 6-DOF rigid body about an origin at the
//! CB with the CG at r_g), or the Healey–Lienard form's forces (`healey_lienard.rs`); the
//! restoring forces, currents, propeller and external moments common to both; M ν̇ = F solved
//! with the constant mass matrix factored once, and the quaternion kinematics. Pure functions
//! of the state vector and the loads; no clock, no I/O.
//!
//! Conventions: hydrodynamic terms see ν_r = ν − ν_c (a constant NED current ν_c expressed in
//! body axes), rigid-body terms see ν; the added-mass inertia acts on ν̇_r, which adds
//! M_A [ν̇_c; 0] with ν̇_c = −ω × ν_c to the right-hand side. Near the surface the buoyancy and
//! every hydrodynamic term (drag, lift, fins, added-mass Coriolis) scale with the submerged
//! fraction of the hull, and the buoyancy acts where the part under water is (a pitched hull
//! at the surface: `surface.rs`); the mass matrix (with its added mass) stays constant. Propeller
//! thrust and torque and external moments are not scaled.

use super::coefficients::Coefficients;
use super::hull::Hull;
use super::model::Model;
use super::state::rotation_matrix;
use super::surface::{Submersion, submersion};
use nalgebra::{Matrix6, Quaternion, SVector, Vector3, Vector6};

/// Integrated state: NED position (0..3), quaternion w, x, y, z (3..7), ν (7..13).
pub(crate) type StateVector = SVector<f64, 13>;

pub(crate) const POSITION: usize = 0;
pub(crate) const QUATERNION: usize = 3;
pub(crate) const NU: usize = 7;

/// Inputs held (or interpolated) over one integrator stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Loads {
    pub stern_rad: f64,
    pub rudder_rad: f64,
    pub thrust_n: f64,
    pub prop_torque_nm: f64,
    /// Buoyancy of the fully submerged hull (N): the model's B plus the environment's offset.
    pub buoyancy_n: f64,
    pub current_ned_m_s: Vector3<f64>,
    /// External plus noise moments [K, M, N] (N m).
    pub moment_nm: Vector3<f64>,
}

/// What one evaluation of the equations gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Evaluation {
    pub x_dot: StateVector,
    pub nu_dot: Vector6<f64>,
    pub submerged_fraction: f64,
}

/// The model's numbers arranged for fast evaluation.
#[derive(Debug, Clone)]
pub(crate) struct Dynamics {
    hull: Hull,
    /// Weight (N), centres of gravity and buoyancy (m), and the surface model's hull radius
    /// and half-length (m).
    weight: f64,
    r_g: Vector3<f64>,
    r_b: Vector3<f64>,
    radius: f64,
    half_length: f64,
    mass: f64,
    mass_matrix: Matrix6<f64>,
    mass_inverse: Matrix6<f64>,
    /// M⁻¹ couples the longitudinal (u, w, q) and lateral (v, p, r) motions not at all (a hull
    /// symmetric port–starboard with its CG on the centre plane, like REMUS): ν̇ is then two
    /// 3 × 3 products, bit for bit the full one's sums without their zero terms.
    decoupled: bool,
    added_mass: Matrix6<f64>,
}

/// The longitudinal and the lateral degrees of freedom, in ν's order.
const LONGITUDINAL: [usize; 3] = [0, 2, 4];
const LATERAL: [usize; 3] = [1, 3, 5];

fn quaternion_of(x: &StateVector) -> Quaternion<f64> {
    Quaternion::new(
        x[QUATERNION],
        x[QUATERNION + 1],
        x[QUATERNION + 2],
        x[QUATERNION + 3],
    )
}

impl Dynamics {
    /// `None` if the mass matrix cannot be inverted (a validated `Model` always can).
    pub fn new(model: &Model) -> Option<Self> {
        let mass_matrix = model.mass_matrix();
        let mass_inverse = mass_matrix.lu().try_inverse()?;
        let decoupled = LONGITUDINAL.iter().all(|&i| {
            LATERAL
                .iter()
                .all(|&j| mass_inverse[(i, j)] == 0.0 && mass_inverse[(j, i)] == 0.0)
        });
        let at = |key| {
            model
                .get(key)
                .unwrap_or_else(|_| unreachable!("every form has {key}"))
        };
        Some(Self {
            hull: *model.hull(),
            weight: model.weight(),
            r_g: Vector3::new(at("xg"), at("yg"), at("zg")),
            r_b: Vector3::new(at("xb"), at("yb"), at("zb")),
            radius: 0.5 * model.diameter(),
            half_length: 0.5 * model.length(),
            mass: model.mass(),
            mass_matrix,
            mass_inverse,
            decoupled,
            added_mass: model.added_mass_matrix(),
        })
    }

    pub fn mass_matrix(&self) -> &Matrix6<f64> {
        &self.mass_matrix
    }

    /// ẋ, ν̇ and the submerged fraction at state `x` under `loads`.
    pub fn evaluate(&self, x: &StateVector, loads: &Loads) -> Evaluation {
        let q = quaternion_of(x);
        let rot = rotation_matrix(&q);
        let nu = x.fixed_rows::<6>(NU).into_owned();
        // The body x axis's NED down component is −sin θ.
        let wet = submersion(x[POSITION + 2], rot[(2, 0)], self.radius, self.half_length);
        let forces = self.forces(&nu, &rot.transpose(), wet, loads);
        let nu_dot = self.solve(&forces);

        let mut x_dot = StateVector::zeros();
        let velocity_ned = rot * Vector3::new(nu[0], nu[1], nu[2]);
        x_dot.fixed_rows_mut::<3>(POSITION).copy_from(&velocity_ned);
        // q̇ = ½ q ⊗ (0, ω) on the normalised quaternion.
        let n = q.norm();
        let (w, i, j, kq) = (q.w / n, q.i / n, q.j / n, q.k / n);
        let (p, qr, r) = (nu[3], nu[4], nu[5]);
        x_dot[QUATERNION] = -0.5 * (i * p + j * qr + kq * r);
        x_dot[QUATERNION + 1] = 0.5 * (w * p + j * r - kq * qr);
        x_dot[QUATERNION + 2] = 0.5 * (w * qr + kq * p - i * r);
        x_dot[QUATERNION + 3] = 0.5 * (w * r + i * qr - j * p);
        x_dot.fixed_rows_mut::<6>(NU).copy_from(&nu_dot);
        Evaluation {
            x_dot,
            nu_dot,
            submerged_fraction: wet.fraction,
        }
    }

    /// How much of the hull is under water at state `x` (its depth and pitch), as `evaluate`
    /// takes it.
    pub fn submersion(&self, x: &StateVector) -> Submersion {
        let rot = rotation_matrix(&quaternion_of(x));
        submersion(x[POSITION + 2], rot[(2, 0)], self.radius, self.half_length)
    }

    /// ν̇ = M⁻¹ F. Summed in the full product's order (column by column), so that leaving out
    /// the zero terms of a decoupled M⁻¹ changes no bit.
    #[inline]
    fn solve(&self, forces: &Vector6<f64>) -> Vector6<f64> {
        if !self.decoupled {
            return self.mass_inverse * forces;
        }
        let a = &self.mass_inverse;
        let mut nu_dot = Vector6::zeros();
        for block in [LONGITUDINAL, LATERAL] {
            for &i in &block {
                let [j0, j1, j2] = block;
                nu_dot[i] =
                    a[(i, j0)] * forces[j0] + a[(i, j1)] * forces[j1] + a[(i, j2)] * forces[j2];
            }
        }
        nu_dot
    }

    /// The right-hand side F of M ν̇ = F (forces N, moments N m, body axes, about the CB).
    /// `ned_to_body` is Rᵀ; its third column is the unit "down" vector in body axes,
    /// [−sθ, cθ sφ, cθ cφ].
    fn forces(
        &self,
        nu: &Vector6<f64>,
        ned_to_body: &nalgebra::Matrix3<f64>,
        wet: Submersion,
        loads: &Loads,
    ) -> Vector6<f64> {
        let fraction = wet.fraction;
        let (p, q, r) = (nu[3], nu[4], nu[5]);
        let down = ned_to_body.column(2).into_owned();

        // Weight at r_g and buoyancy at r_b along "down"; the buoyancy falls with the
        // submerged fraction and, pitched at the surface, acts where the part under water is
        // (`surface.rs`). F = (W − B) d̂, moment r_g × W d̂ − r_b × B d̂.
        let weight = self.weight;
        let buoyancy = loads.buoyancy_n * fraction;
        let restoring_force = down * (weight - buoyancy);
        let r_b = self.r_b + Vector3::new(wet.centroid_x, 0.0, 0.0);
        let restoring_moment = self.r_g.cross(&(down * weight)) - r_b.cross(&(down * buoyancy));

        // In still water (the common case) the current's terms are exactly zero: skip them.
        let still_water = loads.current_ned_m_s == Vector3::zeros();
        let current_body = if still_water {
            Vector3::zeros()
        } else {
            ned_to_body * loads.current_ned_m_s
        };
        let (rigid, hydro) = match &self.hull {
            Hull::Prestero(k) => prestero_forces(k, self.mass, nu, &current_body, loads),
            Hull::HealeyLienard(h) => {
                let relative = Vector3::new(nu[0], nu[1], nu[2]) - current_body;
                let rates = Vector3::new(p, q, r);
                let hydro = h.hydro_forces(
                    &relative,
                    &rates,
                    loads.stern_rad,
                    loads.rudder_rad,
                    loads.thrust_n,
                );
                (h.rigid_forces(nu), hydro)
            }
        };
        // Added-mass inertia on ν̇_r: + M_A [ν̇_c; 0], ν̇_c = −ω × ν_c (constant in NED).
        let mut forces = if still_water {
            rigid + hydro * fraction
        } else {
            let current_dot = -Vector3::new(p, q, r).cross(&current_body);
            let current_inertia = self.added_mass.fixed_columns::<3>(0) * current_dot;
            rigid + (hydro + current_inertia) * fraction
        };
        for axis in 0..3 {
            forces[axis] += restoring_force[axis];
            forces[axis + 3] += restoring_moment[axis] + loads.moment_nm[axis];
        }
        forces[0] += loads.thrust_n;
        forces[3] += loads.prop_torque_nm;
        forces
    }
}

/// Prestero's REMUS form: the rigid-body terms on ν and the hydrodynamic terms on ν_r
/// (Table B.1 coefficients, docs/reference/auv-model.md §2.3), the current `current_body` in body axes.
fn prestero_forces(
    k: &Coefficients,
    m: f64,
    nu: &Vector6<f64>,
    current_body: &Vector3<f64>,
    loads: &Loads,
) -> (Vector6<f64>, Vector6<f64>) {
    let (u, v, w, p, q, r) = (nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]);
    // Rigid body on ν (Fossen; Prestero's "± m" parts of §2.3), CG at r_g.
    let (xg, yg, zg) = (k.xg, k.yg, k.zg);
    let rigid = Vector6::new(
        m * (v * r - w * q + xg * (q * q + r * r) - yg * p * q - zg * p * r),
        m * (w * p - u * r + yg * (r * r + p * p) - zg * q * r - xg * p * q),
        m * (u * q - v * p + zg * (p * p + q * q) - xg * r * p - yg * r * q),
        -(k.Izz - k.Iyy) * q * r - m * (yg * (v * p - u * q) - zg * (u * r - w * p)),
        -(k.Ixx - k.Izz) * r * p - m * (zg * (w * q - v * r) - xg * (v * p - u * q)),
        -(k.Iyy - k.Ixx) * p * q - m * (xg * (u * r - w * p) - yg * (w * q - v * r)),
    );

    // Hydrodynamics on ν_r (Table B.1 coefficients, §2.3).
    let (ur, vr, wr) = (u - current_body.x, v - current_body.y, w - current_body.z);
    let (ds, dr) = (loads.stern_rad, loads.rudder_rad);
    let uu = ur * ur;
    let hydro = Vector6::new(
        k.X_uabsu * ur * ur.abs()
            + k.X_wq * wr * q
            + k.X_qq * q * q
            + k.X_vr * vr * r
            + k.X_rr * r * r,
        k.Y_vabsv * vr * vr.abs()
            + k.Y_rabsr * r * r.abs()
            + k.Y_uv * ur * vr
            + k.Y_wp * wr * p
            + k.Y_ur * ur * r
            + k.Y_pq * p * q
            + k.Y_uudr * uu * dr,
        k.Z_wabsw * wr * wr.abs()
            + k.Z_qabsq * q * q.abs()
            + k.Z_uw * ur * wr
            + k.Z_uq * ur * q
            + k.Z_vp * vr * p
            + k.Z_rp * r * p
            + k.Z_uuds * uu * ds,
        k.K_pabsp * p * p.abs(),
        k.M_wabsw * wr * wr.abs()
            + k.M_qabsq * q * q.abs()
            + k.M_rp * r * p
            + k.M_uq * ur * q
            + k.M_uw * ur * wr
            + k.M_vp * vr * p
            + k.M_uuds * uu * ds,
        k.N_vabsv * vr * vr.abs()
            + k.N_rabsr * r * r.abs()
            + k.N_uv * ur * vr
            + k.N_pq * p * q
            + k.N_wp * wr * p
            + k.N_ur * ur * r
            + k.N_uudr * uu * dr,
    );
    (rigid, hydro)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ν̇ for a spread of force vectors, by `solve` and by the full product.
    fn both(d: &Dynamics) -> Vec<(Vector6<f64>, Vector6<f64>)> {
        (0..50)
            .map(|n| {
                let f = Vector6::from_fn(|i, _| {
                    ((n * 7 + i * 13) as f64).sin() * 10f64.powi(i as i32 - 2)
                });
                (d.solve(&f), d.mass_inverse * f)
            })
            .collect()
    }

    #[test]
    fn remus_is_decoupled_and_its_block_solve_is_the_full_product_bit_for_bit() {
        let d = Dynamics::new(&Model::remus100()).expect("invertible");
        assert!(d.decoupled);
        for (block, full) in both(&d) {
            assert_eq!(block, full);
        }
    }

    #[test]
    fn a_cg_off_the_centre_plane_couples_and_takes_the_full_product() {
        let mut model = Model::remus100();
        model.set("yg", 0.01).expect("yg");
        let d = Dynamics::new(&model).expect("invertible");
        assert!(!d.decoupled);
        for (solved, full) in both(&d) {
            assert_eq!(solved, full);
        }
    }
}
