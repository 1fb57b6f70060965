use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// How a contact transmits wrenches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum ContactKind {
    /// Force only, inside a friction pyramid about the normal.
    Point,
    /// A rectangle: force and torque about its centre inside the contact wrench cone.
    Surface,
}

/// One contact of a plan, already validated.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Contact {
    pub name: String,
    pub kind: ContactKind,
    /// Contact centre in the world; wrenches are taken about it.
    pub position: Vector3<f64>,
    /// Rotation contact -> world; its z axis is the surface normal into the robot.
    pub orientation: UnitQuaternion<f64>,
    pub half_length_x: f64,
    pub half_length_y: f64,
    /// Coulomb coefficient; the cones use the inner pyramid mu / sqrt(2).
    pub friction_coefficient: f64,
    /// Upper bound on the normal force in N, `None` for unbounded.
    pub max_normal_force: Option<f64>,
}

impl Contact {
    /// Number of wrench components the contact contributes to the decision vector:
    /// a force for a point, force and torque for a surface.
    pub fn wrench_dim(&self) -> usize {
        match self.kind {
            ContactKind::Point => 3,
            ContactKind::Surface => 6,
        }
    }

    pub fn rotation(&self) -> Matrix3<f64> {
        self.orientation.to_rotation_matrix().into_inner()
    }

    pub fn normal(&self) -> Vector3<f64> {
        self.rotation().column(2).into_owned()
    }

    /// Corners of the rectangle in the world (the centre alone for a point contact).
    pub fn corners(&self) -> Vec<Vector3<f64>> {
        match self.kind {
            ContactKind::Point => vec![self.position],
            ContactKind::Surface => {
                let r = self.rotation();
                [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                    .iter()
                    .map(|(sx, sy)| {
                        self.position
                            + r * Vector3::new(
                                sx * self.half_length_x,
                                sy * self.half_length_y,
                                0.0,
                            )
                    })
                    .collect()
            }
        }
    }
}
