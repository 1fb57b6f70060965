//! The closed-form contact wrench cones agree with the cones spanned by their
//! generators (the corners' friction pyramids), tested by an LP over the generators.

mod common;
use centroidal_core::model::cone::inner_friction;
use centroidal_core::model::{contact_wrench_cone, Contact, ContactKind};
use common::physics::{distance_to_generated_cone, generators};
use nalgebra::{UnitQuaternion, Vector3};

/// Tiny deterministic generator (SplitMix64) so the test needs no extra crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// Is w in the cone spanned by the generators? The non-negative least-squares distance
/// of tests/common/physics.rs, at a threshold far below the sampling's 1e-6 margin.
fn in_generated_cone(gens: &[Vec<f64>], w: &[f64]) -> bool {
    let scale = 1.0 + w.iter().map(|v| v.abs()).fold(0.0, f64::max);
    distance_to_generated_cone(gens, w) < 1e-9 * scale
}

fn check_agreement(contact: &Contact, seed: u64) {
    let cone = contact_wrench_cone(contact);
    let gens = generators(contact);
    let dim = contact.wrench_dim();
    let mut rng = Rng(seed);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..400 {
        // Half the samples are positive combinations of generators pushed slightly
        // out or in along a random direction, so both sides of every face are hit.
        let mut w = vec![0.0; dim];
        for g in &gens {
            let l = rng.next().powi(3);
            for i in 0..dim {
                w[i] += l * g[i];
            }
        }
        for wi in w.iter_mut() {
            *wi += 0.15 * rng.sym();
        }
        let scale = 1.0 + w.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let margin = cone.violation(&w) / scale;
        if margin.abs() < 1e-6 {
            continue; // on the boundary: either answer is right
        }
        let closed_form = margin < 0.0;
        let generated = in_generated_cone(&gens, &w);
        assert_eq!(closed_form, generated, "contact {} wrench {w:?}: closed form {closed_form} (margin {margin:e}), generators {generated}", contact.name);
        if closed_form {
            inside += 1;
        } else {
            outside += 1;
        }
    }
    assert!(
        inside > 40 && outside > 40,
        "samples not spread: {inside} inside, {outside} outside"
    );
}

fn contact(kind: ContactKind, rpy: (f64, f64, f64), hx: f64, hy: f64, mu: f64) -> Contact {
    Contact {
        name: format!("{kind:?}"),
        kind,
        position: Vector3::new(0.4, -0.2, 0.3),
        orientation: UnitQuaternion::from_euler_angles(rpy.0, rpy.1, rpy.2),
        half_length_x: hx,
        half_length_y: hy,
        friction_coefficient: mu,
        max_normal_force: None,
    }
}

#[test]
fn rectangle_closed_form_equals_the_cone_of_the_corner_pyramids() {
    check_agreement(
        &contact(ContactKind::Surface, (0.0, 0.0, 0.0), 0.11, 0.05, 0.8),
        1,
    );
    check_agreement(
        &contact(ContactKind::Surface, (0.4, -1.2, 2.0), 0.2, 0.07, 0.5),
        2,
    );
    check_agreement(
        &contact(
            ContactKind::Surface,
            (std::f64::consts::FRAC_PI_2, 0.0, 0.3),
            0.05,
            0.15,
            1.2,
        ),
        3,
    );
}

#[test]
fn point_pyramid_equals_the_cone_of_its_edges_and_yaw_matters() {
    check_agreement(
        &contact(ContactKind::Point, (0.0, 0.0, 0.0), 0.0, 0.0, 0.8),
        4,
    );
    check_agreement(
        &contact(ContactKind::Point, (0.3, 0.9, -0.4), 0.0, 0.0, 1.0),
        5,
    );
    // The same world force near the pyramid's corner is inside for the contact and
    // outside once the contact is yawed 45 degrees about its normal.
    let c = contact(ContactKind::Point, (0.0, 0.0, 0.0), 0.0, 0.0, 1.0);
    let mu = inner_friction(1.0);
    let corner = [0.9 * mu, 0.9 * mu, 1.0];
    assert!(contact_wrench_cone(&c).violation(&corner) < 0.0);
    let mut yawed = c.clone();
    yawed.orientation = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    assert!(contact_wrench_cone(&yawed).violation(&corner) > 0.0);
    assert!(!in_generated_cone(&generators(&yawed), &corner));
}
