//! Muscle paths in a model: uniform scaling scales lengths and moment arms
//! by the same factor; lengthening speed is the moment arms times velocity.

use digitus_math::{Iso3, Vec3};
use digitus_model::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind};
use digitus_model::{Model, Subject, hand, scale_model};
use digitus_path::Shape;

fn extensor_model() -> Model {
    let mut m = hand::skeleton();
    m.obstacles.push(ObstacleDef {
        name: "mcp2_cylinder".into(),
        segment: "proximal2".into(),
        frame: Iso3::identity(),
        shape: Shape::Cylinder {
            radius: 0.007,
            half_length: Some(0.006),
        },
        hint: Some(Vec3::new(-0.02, 0.0, 0.0)),
        skip_when_end_inside: false,
    });
    m.obstacles.push(ObstacleDef {
        name: "pip2_ellipsoid".into(),
        segment: "proximal2".into(),
        frame: Iso3::translation(0.0, -0.0369, 0.0),
        shape: Shape::Ellipsoid {
            semi_axes: Vec3::new(0.006, 0.005, 0.008),
        },
        hint: Some(Vec3::new(-0.02, 0.0, 0.0)),
        skip_when_end_inside: false,
    });
    let p = |seg: &str, x: f64, y: f64| PointDef {
        segment: seg.into(),
        position: Vec3::new(x, y, 0.0),
        kind: PointDefKind::Fixed,
    };
    m.muscles.push(MuscleDef {
        name: "EXT2".into(),
        points: vec![
            p("metacarpal2", -0.009, -0.03),
            p("metacarpal2", -0.009, -0.05),
            p("proximal2", -0.008, -0.02),
            p("middle2", -0.006, -0.01),
        ],
        wraps: vec![("mcp2_cylinder".into(), 1), ("pip2_ellipsoid".into(), 2)],
        origin_on: None,
        hill: None,
    });
    m
}

#[test]
fn uniform_scaling_scales_length_and_moment_arms() {
    let base = extensor_model();
    let k = 1.15;
    let big = scale_model(
        &base,
        Subject::new(0.182 * k, 0.085 * k).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (
        base.compile().unwrap_or_else(|e| panic!("{e}")),
        big.compile().unwrap_or_else(|e| panic!("{e}")),
    );
    let mut q = a.skeleton.default_q();
    for (name, v) in [("mcp2_flex", 0.8), ("pip2_flex", 0.9), ("mcp2_abd", 0.05)] {
        q[a.skeleton
            .coordinate(name)
            .unwrap_or_else(|| panic!("{name}"))
            .index()] = v;
    }
    let ga = a
        .muscle_geometry(&a.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}")), 0)
        .unwrap_or_else(|e| panic!("{e}"));
    let gb = b
        .muscle_geometry(&b.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}")), 0)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        ga.state.contacts.iter().all(|c| c.in_contact),
        "both obstacles wrap"
    );
    // lengths and moment arms scale by k to solver precision (1e-10 relative)
    assert!(
        (gb.length - k * ga.length).abs() < 1e-10 * ga.length,
        "{} vs {}",
        gb.length,
        k * ga.length
    );
    for (ra, rb) in ga.moment_arms.iter().zip(&gb.moment_arms) {
        assert!(
            (rb - k * ra).abs() < 1e-10 * (1e-3 + ra.abs()),
            "{rb} vs {}",
            k * ra
        );
    }
    // an extensor lengthens with flexion: negative flexion moment arms
    let mcp = a
        .skeleton
        .coordinate("mcp2_flex")
        .unwrap_or_else(|| panic!())
        .index();
    assert!(ga.moment_arms[mcp] < -0.005, "{}", ga.moment_arms[mcp]);
    // lengthening speed = ∂L/∂q · q̇
    let qdot: Vec<f64> = (0..q.len()).map(|i| 0.1 * i as f64).collect();
    let poses = a.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}"));
    let v = a.muscles[0]
        .path
        .lengthening_speed(&a.skeleton, &poses, &ga.state, &qdot);
    let expected: f64 = -ga
        .moment_arms
        .iter()
        .zip(&qdot)
        .map(|(r, w)| r * w)
        .sum::<f64>();
    assert!((v - expected).abs() < 1e-15, "{v} vs {expected}");
}

/// An extensor from the metacarpal to the middle phalanx crosses the MCP
/// (flexion, abduction) and the PIP, and nothing else: its moment arms
/// about every other coordinate are zero (to round-off, 1e-15 m).
#[test]
fn crossed_coordinates_are_the_joints_between_its_segments() {
    let c = extensor_model().compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let m = c.muscle("EXT2").unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = c
        .crossed_coordinates(m)
        .iter()
        .map(|k| sk.coordinates()[k.index()].name.as_str())
        .collect();
    assert_eq!(names, ["mcp2_flex", "mcp2_abd", "pip2_flex"]);
    let poses = sk.poses(&sk.default_q()).unwrap_or_else(|e| panic!("{e}"));
    let g = c
        .muscle_geometry(&poses, m)
        .unwrap_or_else(|e| panic!("{e}"));
    for (k, r) in g.moment_arms.iter().enumerate() {
        let crossed = names.contains(&sk.coordinates()[k].name.as_str());
        assert!(
            crossed || r.abs() < 1e-15,
            "{}: {r}",
            sk.coordinates()[k].name
        );
    }
}

/// Scaling keeps a Hill model's fibre and tendon at the same share of the
/// muscle-tendon length: uniform scaling by k multiplies l₀ᴹ and lₛᵀ by k.
#[test]
fn scaling_scales_optimal_fibre_and_tendon_slack_lengths() {
    let mut base = extensor_model();
    base.muscles[0].hill = Some(digitus_muscle::MuscleTendon {
        max_isometric_force: 40.0,
        optimal_fiber_length: 0.02,
        tendon_slack_length: 0.03,
        pennation_at_optimal: 0.0,
        max_contraction_velocity: 10.0,
        activation: Default::default(),
        model: digitus_muscle::HillModel::Millard2012(Default::default()),
    });
    let k = 1.15;
    let big = scale_model(
        &base,
        Subject::new(0.182 * k, 0.085 * k).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let h = big.muscles[0]
        .hill
        .as_ref()
        .unwrap_or_else(|| panic!("hill"));
    assert!(
        (h.optimal_fiber_length - 0.02 * k).abs() < 1e-12,
        "{}",
        h.optimal_fiber_length
    );
    assert!((h.tendon_slack_length - 0.03 * k).abs() < 1e-12);
    assert_eq!(h.max_isometric_force, 40.0);
}
