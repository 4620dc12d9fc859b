//! Muscle-path evaluation: one path with 2 via points and 2 obstacles
//! (cylinder + ellipsoid, cylinder + torus) on a finger, length plus all
//! moment arms, cold (no warm start) and warm; and a via-point-only
//! baseline of the same path in the same process.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_math::{Iso3, Vec3, pose, rotation_xyz};
use digitus_model::hand;
use digitus_path::{Obstacle, Path, PathObstacle, PathPoint, PathWarm, PointKind, Shape};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let s = &model.skeleton;
    let seg = |n: &str| s.segment(n).unwrap_or_else(|| panic!("{n}"));
    let point = |n: &str, p: Vec3| PathPoint {
        segment: seg(n),
        position: p,
        kind: PointKind::Fixed,
    };
    let obstacle = |name: &str, n: &str, frame: Iso3, shape: Shape| Obstacle {
        name: name.into(),
        segment: seg(n),
        frame,
        shape,
        hint: Some(Vec3::new(-0.02, 0.0, 0.0)),
        skip_when_end_inside: false,
    };
    // an extensor over the dorsal side: metacarpal via points, a cylinder
    // on the MCP axis, a via point on the proximal phalanx, a second
    // obstacle on the proximal phalanx (an ellipsoid at the PIP, or a torus
    // ring the tendon threads), the
    // insertion on the middle phalanx; MCP and PIP flexed so both wrap
    let mcp_cylinder = obstacle(
        "mcp",
        "proximal2",
        Iso3::identity(),
        Shape::Cylinder {
            radius: 0.007,
            half_length: None,
        },
    );
    let second = [
        (
            "ellipsoid",
            Shape::Ellipsoid {
                semi_axes: Vec3::new(0.006, 0.005, 0.008),
            },
            pose(Vec3::new(0.0, -0.0369, 0.0), rotation_xyz([0.0; 3])),
        ),
        (
            // a dorsal ring the tendon threads (through = true), axis along
            // the phalanx
            "torus",
            Shape::Torus {
                ring_radius: 0.0025,
                tube_radius: 0.001,
                through: true,
            },
            pose(
                Vec3::new(-0.009, -0.03, 0.0),
                rotation_xyz([-std::f64::consts::FRAC_PI_2, 0.0, 0.0]),
            ),
        ),
    ];
    let mut q = s.default_q();
    let at = |n: &str| {
        s.coordinate(n)
            .map(|c| c.index())
            .unwrap_or_else(|| panic!("{n}"))
    };
    q[at("mcp2_flex")] = 0.8;
    q[at("pip2_flex")] = 0.9;
    let poses = s.poses(&q).unwrap_or_else(|e| panic!("{e}"));
    for (label, shape, frame) in second {
        let path = Path {
            name: format!("cylinder+{label}"),
            points: vec![
                point("metacarpal2", Vec3::new(-0.009, -0.03, 0.0)),
                point("metacarpal2", Vec3::new(-0.009, -0.05, 0.0)),
                point("proximal2", Vec3::new(-0.008, -0.02, 0.0)),
                point("middle2", Vec3::new(-0.006, -0.01, 0.0)),
            ],
            obstacles: vec![
                PathObstacle {
                    obstacle: mcp_cylinder.clone(),
                    after: 1,
                },
                PathObstacle {
                    obstacle: obstacle(label, "proximal2", frame, shape),
                    after: 2,
                },
            ],
        };
        let state = path
            .evaluate(s, &poses, None)
            .unwrap_or_else(|e| panic!("{label}: {e}"));
        eprintln!(
            "{label}: length {:.3} mm, contacts {:?}",
            state.length * 1e3,
            state
                .contacts
                .iter()
                .map(|c| c.in_contact)
                .collect::<Vec<_>>()
        );
        assert!(
            state.contacts.iter().all(|c| c.in_contact),
            "{label}: both obstacles must wrap"
        );
        c.bench_function(&format!("path/{label}/cold"), |b| {
            b.iter(|| {
                let st = path
                    .evaluate(s, black_box(&poses), None)
                    .unwrap_or_else(|e| panic!("{e}"));
                black_box(path.moment_arms(s, &poses, &st))
            })
        });
        let mut warm = PathWarm::default();
        let _ = path.evaluate(s, &poses, Some(&mut warm));
        c.bench_function(&format!("path/{label}/warm"), |b| {
            b.iter(|| {
                let st = path
                    .evaluate(s, black_box(&poses), Some(&mut warm))
                    .unwrap_or_else(|e| panic!("{e}"));
                black_box(path.moment_arms(s, &poses, &st))
            })
        });
        let via_only = Path {
            obstacles: Vec::new(),
            ..path.clone()
        };
        c.bench_function(&format!("path/{label}/baseline_via_points_only"), |b| {
            b.iter(|| {
                let st = via_only
                    .evaluate(s, black_box(&poses), None)
                    .unwrap_or_else(|e| panic!("{e}"));
                black_box(via_only.moment_arms(s, &poses, &st))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
