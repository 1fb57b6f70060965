//! Contact wrench cones as linear inequalities `A w <= b` on the world-frame wrench of
//! one contact (eq. 2). The friction pyramid is the inner one, mu' = mu / sqrt(2).

use super::contact::{Contact, ContactKind};
use nalgebra::{DMatrix, DVector, Matrix3};

/// `a * w <= b` for one contact's wrench `w` (force, then torque about the contact
/// centre for surfaces), world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearCone {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
}

impl LinearCone {
    /// Largest violation `max(a w - b)` (negative inside the cone).
    pub fn violation(&self, w: &[f64]) -> f64 {
        let w = DVector::from_column_slice(w);
        (&self.a * w - &self.b).max()
    }
}

/// Inner linear friction coefficient used by every cone.
pub fn inner_friction(mu: f64) -> f64 {
    mu / std::f64::consts::SQRT_2
}

/// The contact wrench cone of a contact, in the world frame.
///
/// SURFACE: the closed form of Caron, Pham & Nakamura 2015 (their eqs. 15-20) for a
/// rectangle of half sides X, Y with friction pyramids at the corners, written in the
/// contact frame and rotated into the world. POINT: the friction pyramid about the normal.
/// A positive `max_normal_force` adds the row `f.n <= max`.
pub fn contact_wrench_cone(contact: &Contact) -> LinearCone {
    let mu = inner_friction(contact.friction_coefficient);
    let local: Vec<[f64; 6]> = match contact.kind {
        ContactKind::Point => vec![
            [1.0, 0.0, -mu, 0.0, 0.0, 0.0],
            [-1.0, 0.0, -mu, 0.0, 0.0, 0.0],
            [0.0, 1.0, -mu, 0.0, 0.0, 0.0],
            [0.0, -1.0, -mu, 0.0, 0.0, 0.0],
        ],
        ContactKind::Surface => surface_rows(mu, contact.half_length_x, contact.half_length_y),
    };
    let dim = contact.wrench_dim();
    let extra = contact.max_normal_force.is_some() as usize;
    let rot = contact.rotation();
    let mut a = DMatrix::zeros(local.len() + extra, dim);
    let mut b = DVector::zeros(local.len() + extra);
    // Local row [af, at] acts on (R^T f, R^T t): in the world it is [R af, R at].
    for (i, row) in local.iter().enumerate() {
        write_world_row(&mut a, i, row, &rot, dim);
    }
    if let Some(fmax) = contact.max_normal_force {
        write_world_row(
            &mut a,
            local.len(),
            &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            &rot,
            dim,
        );
        b[local.len()] = fmax;
    }
    LinearCone { a, b }
}

fn write_world_row(a: &mut DMatrix<f64>, i: usize, row: &[f64; 6], rot: &Matrix3<f64>, dim: usize) {
    let f = rot * nalgebra::Vector3::new(row[0], row[1], row[2]);
    let t = rot * nalgebra::Vector3::new(row[3], row[4], row[5]);
    for k in 0..3 {
        a[(i, k)] = f[k];
        if dim == 6 {
            a[(i, 3 + k)] = t[k];
        }
    }
}

/// The 16 rows of the rectangular CWC on (fx, fy, fz, tx, ty, tz), contact frame.
fn surface_rows(mu: f64, x: f64, y: f64) -> Vec<[f64; 6]> {
    let mut rows = vec![
        // Coulomb pyramid on the resultant force.
        [1.0, 0.0, -mu, 0.0, 0.0, 0.0],
        [-1.0, 0.0, -mu, 0.0, 0.0, 0.0],
        [0.0, 1.0, -mu, 0.0, 0.0, 0.0],
        [0.0, -1.0, -mu, 0.0, 0.0, 0.0],
        // Centre of pressure inside the rectangle: |tx| <= Y fz, |ty| <= X fz.
        [0.0, 0.0, -y, 1.0, 0.0, 0.0],
        [0.0, 0.0, -y, -1.0, 0.0, 0.0],
        [0.0, 0.0, -x, 0.0, 1.0, 0.0],
        [0.0, 0.0, -x, 0.0, -1.0, 0.0],
    ];
    // Yaw torque between tau_min and tau_max (Caron et al. eq. 20):
    //   tau_min = -mu (X+Y) fz + |Y fx - mu tx| + |X fy - mu ty|
    //   tau_max =  mu (X+Y) fz - |Y fx + mu tx| - |X fy + mu ty|
    // each absolute value split into its two signs.
    for s1 in [1.0, -1.0] {
        for s2 in [1.0, -1.0] {
            // tz <= tau_max
            rows.push([s1 * y, s2 * x, -mu * (x + y), s1 * mu, s2 * mu, 1.0]);
            // tz >= tau_min
            rows.push([s1 * y, s2 * x, -mu * (x + y), -s1 * mu, -s2 * mu, -1.0]);
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn surface() -> Contact {
        Contact {
            name: "foot".into(),
            kind: ContactKind::Surface,
            position: Vector3::new(0.3, -0.1, 0.05),
            orientation: UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
            half_length_x: 0.11,
            half_length_y: 0.05,
            friction_coefficient: 0.8,
            max_normal_force: None,
        }
    }

    #[test]
    fn surface_cone_has_sixteen_rows_and_holds_a_centred_normal_force() {
        let c = surface();
        let cone = contact_wrench_cone(&c);
        assert_eq!(cone.a.nrows(), 16);
        let n = c.normal() * 100.0;
        assert!(cone.violation(&[n.x, n.y, n.z, 0.0, 0.0, 0.0]) < 0.0);
        // Pulling on the surface is outside.
        assert!(cone.violation(&[-n.x, -n.y, -n.z, 0.0, 0.0, 0.0]) > 0.0);
    }

    #[test]
    fn max_normal_force_row() {
        let mut c = surface();
        c.max_normal_force = Some(50.0);
        let cone = contact_wrench_cone(&c);
        assert_eq!(cone.a.nrows(), 17);
        let n = c.normal();
        assert!(cone.violation(&[n.x * 49.0, n.y * 49.0, n.z * 49.0, 0.0, 0.0, 0.0]) < 0.0);
        assert!(cone.violation(&[n.x * 51.0, n.y * 51.0, n.z * 51.0, 0.0, 0.0, 0.0]) > 0.0);
    }
}
