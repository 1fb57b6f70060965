//! What rviz2 and Foxglove show of a plan with no plugin: the CoM path as
//! `nav_msgs/Path` on `/centroidal/com_path` and the contacts and wrenches as
//! `visualization_msgs/MarkerArray` on `/centroidal/markers`.
//!
//! The messages are the mirrors of `centroidal_msgs::visualization` (re-exported here),
//! which follow the upstream ROS 2 definitions field for field.
//!
//! What is drawn, per trajectory (ns / id are stable, so displays update in place):
//! - `contacts` / contact index: a SURFACE contact's rectangle (LINE_STRIP in its pose),
//!   a POINT contact's SPHERE; green while active at the marker knot, grey otherwise.
//! - `contact_normals` / contact index: an ARROW along the contact normal (the axis of
//!   its friction cone), 0.2 m long.
//! - `friction_cones` / contact index: the four edges of the inner friction pyramid
//!   (mu / sqrt(2), the one the solver uses) as a LINE_LIST, 0.2 m high.
//! - `wrenches` / contact index: for each contact active at the marker knot, an ARROW
//!   from its centre along its force, 1 m per m g (the robot's weight).
//! - `com` / 0: a SPHERE at the CoM of the marker knot.
//!
//! A DELETEALL marker comes first, so markers of contacts that no longer exist vanish.
//! The marker knot is the last knot at or before `marker_time` seconds from the
//! trajectory's start (the node parameter `marker_time`).

use centroidal_core::model::{self, ContactKind};
use centroidal_msgs::messages::{self as msg, Header, Point, Pose, Quaternion, Vector3};
use centroidal_session::convert::{point_message as point, vector_of};
use nalgebra::Vector3 as V3;

pub use centroidal_msgs::visualization::*;

/// Marker namespaces (ns), one per kind of object.
pub const NS_CONTACTS: &str = "contacts";
pub const NS_NORMALS: &str = "contact_normals";
pub const NS_FRICTION_CONES: &str = "friction_cones";
pub const NS_WRENCHES: &str = "wrenches";
pub const NS_COM: &str = "com";

/// Length of the normal arrows and height of the drawn friction pyramids (m).
pub const NORMAL_LENGTH: f64 = 0.2;
/// Width of drawn lines (m).
const LINE_WIDTH: f64 = 0.01;
const POINT_CONTACT_DIAMETER: f64 = 0.04;
const COM_DIAMETER: f64 = 0.06;

const ACTIVE: ColorRGBA = ColorRGBA {
    r: 0.1,
    g: 0.75,
    b: 0.2,
    a: 0.9,
};
const INACTIVE: ColorRGBA = ColorRGBA {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.5,
};
const NORMAL: ColorRGBA = ColorRGBA {
    r: 0.2,
    g: 0.4,
    b: 1.0,
    a: 0.9,
};
const CONE: ColorRGBA = ColorRGBA {
    r: 0.2,
    g: 0.4,
    b: 1.0,
    a: 0.4,
};
const FORCE: ColorRGBA = ColorRGBA {
    r: 0.9,
    g: 0.15,
    b: 0.1,
    a: 1.0,
};
const COM: ColorRGBA = ColorRGBA {
    r: 1.0,
    g: 0.6,
    b: 0.0,
    a: 1.0,
};

/// The CoM path of a trajectory: one pose per knot, stamped at its time, in the
/// trajectory's frame (orientation identity: the CoM has none).
pub fn com_path(trajectory: &msg::CentroidalTrajectory) -> Path {
    Path {
        header: trajectory.header.clone(),
        poses: trajectory
            .knots
            .iter()
            .map(|k| PoseStamped {
                header: Header {
                    stamp: trajectory
                        .header
                        .stamp
                        .plus_seconds(k.time_from_start.seconds()),
                    frame_id: trajectory.header.frame_id.clone(),
                },
                pose: Pose {
                    position: k.com,
                    orientation: Quaternion::default(),
                },
            })
            .collect(),
    }
}

/// The knot shown by the markers: the last one at or before `marker_time` seconds from
/// the start (the first for negative times, the last past the end).
pub fn marker_knot(trajectory: &msg::CentroidalTrajectory, marker_time: f64) -> Option<usize> {
    if trajectory.knots.is_empty() {
        return None;
    }
    let before = trajectory
        .knots
        .iter()
        .take_while(|k| k.time_from_start.seconds() <= marker_time + 1e-9)
        .count();
    Some(before.saturating_sub(1))
}

/// The contacts active at knot `j` of a trajectory with knot times `times`: those of
/// the phase holding [t_j, t_j+1], the last phase's for the final knot (docs/conventions.md,
/// "Knots").
pub fn active_at(plan: &model::ContactPlan, times: &[f64], j: usize) -> Vec<usize> {
    let t = if j + 1 < times.len() {
        0.5 * (times[j] + times[j + 1])
    } else {
        f64::INFINITY
    };
    let mut end = 0.0;
    for phase in &plan.phases {
        end += phase.duration;
        if t < end {
            return phase.active.clone();
        }
    }
    plan.phases
        .last()
        .map(|p| p.active.clone())
        .unwrap_or_default()
}

/// A marker of this trajectory's frame and stamp, identity pose, added forever.
fn marker(header: &Header, ns: &str, id: usize, marker_type: i32) -> Marker {
    Marker {
        header: header.clone(),
        ns: ns.into(),
        id: id as i32,
        marker_type,
        action: Marker::ADD,
        pose: Pose::default(),
        ..Default::default()
    }
}

fn pose_of(contact: &model::Contact) -> Pose {
    let q = contact.orientation.quaternion();
    Pose {
        position: point(contact.position),
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The markers of one trajectory planned from `plan` (the plan the solve used; `None`
/// for a plan that did not validate: then only the DELETEALL, which clears the view).
pub fn markers(
    trajectory: &msg::CentroidalTrajectory,
    plan: Option<&model::ContactPlan>,
    marker_time: f64,
) -> MarkerArray {
    let header = &trajectory.header;
    let mut markers = vec![Marker {
        header: header.clone(),
        action: Marker::DELETEALL,
        ..Default::default()
    }];
    let Some(plan) = plan else {
        return MarkerArray { markers };
    };
    let knot = marker_knot(trajectory, marker_time);
    let times: Vec<f64> = trajectory
        .knots
        .iter()
        .map(|k| k.time_from_start.seconds())
        .collect();
    let active = knot.map(|j| active_at(plan, &times, j)).unwrap_or_default();

    for (i, contact) in plan.contacts.iter().enumerate() {
        let color = if active.contains(&i) {
            ACTIVE
        } else {
            INACTIVE
        };
        // The geometry in the contact's own frame, so rviz applies its pose.
        let geometry = match contact.kind {
            ContactKind::Surface => {
                let (x, y) = (contact.half_length_x, contact.half_length_y);
                Marker {
                    pose: pose_of(contact),
                    scale: Vector3 {
                        x: LINE_WIDTH,
                        ..Default::default()
                    },
                    color,
                    points: [(x, y), (-x, y), (-x, -y), (x, -y), (x, y)]
                        .iter()
                        .map(|&(x, y)| Point { x, y, z: 0.0 })
                        .collect(),
                    ..marker(header, NS_CONTACTS, i, Marker::LINE_STRIP)
                }
            }
            ContactKind::Point => Marker {
                pose: pose_of(contact),
                scale: Vector3 {
                    x: POINT_CONTACT_DIAMETER,
                    y: POINT_CONTACT_DIAMETER,
                    z: POINT_CONTACT_DIAMETER,
                },
                color,
                ..marker(header, NS_CONTACTS, i, Marker::SPHERE)
            },
        };
        markers.push(geometry);

        let centre = contact.position;
        let normal = contact.normal();
        markers.push(Marker {
            // ARROW with two points: shaft diameter, head diameter, head length.
            scale: Vector3 {
                x: 0.01,
                y: 0.02,
                z: 0.03,
            },
            color: NORMAL,
            points: vec![point(centre), point(centre + NORMAL_LENGTH * normal)],
            ..marker(header, NS_NORMALS, i, Marker::ARROW)
        });

        // The inner pyramid |f.x|, |f.y| <= mu' f.n the solver uses, drawn to the
        // normal arrow's height.
        let mu = model::cone::inner_friction(contact.friction_coefficient);
        let r = contact.rotation();
        let (tx, ty) = (r.column(0).into_owned(), r.column(1).into_owned());
        let apex = point(centre);
        let mut edges = Vec::with_capacity(8);
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            let edge = NORMAL_LENGTH * (normal + mu * (sx * tx + sy * ty));
            edges.push(apex);
            edges.push(point(centre + edge));
        }
        markers.push(Marker {
            scale: Vector3 {
                x: 0.5 * LINE_WIDTH,
                ..Default::default()
            },
            color: CONE,
            points: edges,
            ..marker(header, NS_FRICTION_CONES, i, Marker::LINE_LIST)
        });
    }

    if let Some(j) = knot {
        let k = &trajectory.knots[j];
        let weight = plan.mass * plan.gravity.norm();
        for &i in &active {
            let (Some(contact), Some(w)) = (plan.contacts.get(i), k.wrenches.get(i)) else {
                continue;
            };
            let force: V3<f64> = vector_of(&w.force);
            // A zero-length arrow renders as a stray head; leave it out.
            if !(force.norm() > 1e-9 && weight > 0.0) {
                continue;
            }
            markers.push(Marker {
                scale: Vector3 {
                    x: 0.02,
                    y: 0.04,
                    z: 0.05,
                },
                color: FORCE,
                points: vec![
                    point(contact.position),
                    point(contact.position + force / weight),
                ],
                ..marker(header, NS_WRENCHES, i, Marker::ARROW)
            });
        }
        markers.push(Marker {
            pose: Pose {
                position: k.com,
                orientation: Quaternion::default(),
            },
            scale: Vector3 {
                x: COM_DIAMETER,
                y: COM_DIAMETER,
                z: COM_DIAMETER,
            },
            color: COM,
            ..marker(header, NS_COM, 0, Marker::SPHERE)
        });
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_core::solve::{PlanStatus, Planner};
    use centroidal_session::{convert, Scenario};

    fn solved() -> (model::ContactPlan, msg::CentroidalTrajectory) {
        let s = Scenario::parse(include_str!(
            "../../../scenarios/capture_double_support.yaml"
        ))
        .unwrap();
        let plan = convert::contact_plan(&s.plan).unwrap();
        let state = convert::centroidal_state(&s.state).unwrap();
        let planner = Planner::new(
            plan.clone(),
            state,
            centroidal_session::settings::planner_settings(&s).unwrap(),
        )
        .unwrap();
        let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
        let best = result.best().unwrap();
        let m = convert::trajectory_message(
            &best.trajectory,
            Header {
                stamp: msg::Time {
                    sec: 100,
                    nanosec: 999_000_000,
                },
                frame_id: "odom".into(),
            },
            "p",
            best.iteration,
            PlanStatus::Converged,
            "",
            0.0,
        );
        (plan, m)
    }

    #[test]
    fn path_has_one_stamped_pose_per_knot() {
        let (_, t) = solved();
        let path = com_path(&t);
        assert_eq!(path.header, t.header);
        assert_eq!(path.poses.len(), t.knots.len());
        for (p, k) in path.poses.iter().zip(&t.knots) {
            assert_eq!(p.pose.position, k.com);
            assert_eq!(p.header.frame_id, "odom");
        }
        // 100.999 s + 0.02 s crosses the second.
        assert_eq!(
            path.poses[1].header.stamp,
            msg::Time {
                sec: 101,
                nanosec: 19_000_000
            }
        );
        assert!(path
            .poses
            .windows(2)
            .all(|w| (w[0].header.stamp.sec, w[0].header.stamp.nanosec)
                < (w[1].header.stamp.sec, w[1].header.stamp.nanosec)));
    }

    #[test]
    fn markers_show_contacts_normals_and_scaled_wrenches() {
        let (plan, t) = solved();
        let array = markers(&t, Some(&plan), 0.0);
        let m = &array.markers;
        assert_eq!(m[0].action, Marker::DELETEALL, "DELETEALL first");
        let of = |ns: &str| m.iter().filter(|x| x.ns == ns).collect::<Vec<_>>();
        let contacts = of(NS_CONTACTS);
        assert_eq!(contacts.len(), 2);
        for (i, c) in contacts.iter().enumerate() {
            assert_eq!(c.id, i as i32);
            assert_eq!(c.marker_type, Marker::LINE_STRIP);
            assert_eq!(c.points.len(), 5);
            assert_eq!(c.points[0], c.points[4], "closed rectangle");
            assert_eq!(c.pose.position, point(plan.contacts[i].position));
            assert_eq!(c.color, ACTIVE);
            assert_eq!(c.header.frame_id, "odom");
        }
        let normals = of(NS_NORMALS);
        assert_eq!(normals.len(), 2);
        assert!((normals[0].points[1].z - NORMAL_LENGTH).abs() < 1e-12);
        assert_eq!(of(NS_FRICTION_CONES)[0].points.len(), 8);
        // Both feet push at knot 0; each arrow is its force over the weight.
        let wrenches = of(NS_WRENCHES);
        assert_eq!(wrenches.len(), 2);
        let weight = plan.mass * 9.81;
        let mut total_z = 0.0;
        for w in &wrenches {
            let i = w.id as usize;
            let f = t.knots[0].wrenches[i].force;
            let tip = w.points[1];
            let base = w.points[0];
            assert!(((tip.x - base.x) - f.x / weight).abs() < 1e-12);
            assert!(((tip.z - base.z) - f.z / weight).abs() < 1e-12);
            total_z += tip.z - base.z;
        }
        assert!(total_z > 0.0, "{total_z}");
        // At the last knot the robot rests: the arrows add up to 1 m straight up.
        let rest = markers(&t, Some(&plan), 1e6);
        let up: f64 = rest
            .markers
            .iter()
            .filter(|x| x.ns == NS_WRENCHES)
            .map(|w| w.points[1].z - w.points[0].z)
            .sum();
        assert!((up - 1.0).abs() < 1e-6, "{up}");
        let com = of(NS_COM);
        assert_eq!(com[0].pose.position, t.knots[0].com);
        // A later marker time shows a later knot; past the end, the last.
        let late = markers(&t, Some(&plan), 1e6);
        let com_late = late.markers.iter().find(|x| x.ns == NS_COM).unwrap();
        assert_eq!(com_late.pose.position, t.knots.last().unwrap().com);
        assert_eq!(marker_knot(&t, 0.05), Some(2));
        assert_eq!(marker_knot(&t, 0.039), Some(1));
        // Without a plan (INVALID_PLAN): only the DELETEALL.
        assert_eq!(markers(&t, None, 0.0).markers.len(), 1);
    }
}
