//! The default hand's muscles (issue 7): every muscle's length and all its
//! moment arms at one posture (forward kinematics included, all muscles at
//! once by `muscles_geometry_into` with buffers kept between iterations,
//! by the allocating `muscles_geometry`, and one at a time), with wrapping
//! and, as the baseline in the same process, via points only (seed 003's
//! VIA configuration), and with the wrist extended (the long flexors on
//! their carpal ellipsoid); and the whole moment-arm validation run. The
//! buffers keep memory only: every iteration computes the poses and every
//! length and moment arm from the posture, all wraps from a cold start.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_math::Real;
use digitus_model::{CompiledModel, GeometryBuffers, hand};
use std::hint::black_box;

/// One iteration: the poses at `q` and every muscle's geometry, into
/// buffers kept between iterations (memory only, nothing of a posture).
fn geometry_into<'a>(cm: &'a CompiledModel, q: &'a [Real]) -> impl FnMut() + 'a {
    let s = &cm.skeleton;
    let mut poses = s.poses(q).unwrap_or_else(|e| panic!("{e}"));
    let mut buffers = GeometryBuffers::default();
    move || {
        s.poses_into(black_box(q), &mut poses)
            .unwrap_or_else(|e| panic!("{e}"));
        black_box(
            cm.muscles_geometry_into(&poses, &mut buffers)
                .unwrap_or_else(|e| panic!("{e}")),
        );
    }
}

fn bench(c: &mut Criterion) {
    let wrap_model = hand::default_hand();
    let mut via_model = wrap_model.clone();
    via_model
        .set_enabled("wrapping", false)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut g = c.benchmark_group("hand_muscles_one_posture");
    for (name, m) in [("wrapping", &wrap_model), ("via_points_only", &via_model)] {
        let cm = m.compile().unwrap_or_else(|e| panic!("{e}"));
        let s = &cm.skeleton;
        let mut q = s.default_q();
        for (n, v) in [
            ("wrist_flex", 0.3),
            ("mcp2_flex", 0.8),
            ("pip2_flex", 0.6),
            ("dip2_flex", 0.3),
        ] {
            q[s.coordinate(n).unwrap_or_else(|| panic!("{n}")).index()] = v;
        }
        g.bench_function(name, |b| b.iter(geometry_into(&cm, &q)));
        // the same with fresh output (poses, geometries) every time
        g.bench_function(format!("{name}_allocating"), |b| {
            b.iter(|| {
                let poses = s.poses(black_box(&q)).unwrap_or_else(|e| panic!("{e}"));
                black_box(
                    cm.muscles_geometry(&poses)
                        .unwrap_or_else(|e| panic!("{e}")),
                )
            })
        });
        // the same one muscle at a time (a lumbrical evaluates its host's
        // path again)
        g.bench_function(format!("{name}_per_muscle"), |b| {
            b.iter(|| {
                let poses = s.poses(black_box(&q)).unwrap_or_else(|e| panic!("{e}"));
                for k in 0..cm.muscles.len() {
                    black_box(
                        cm.muscle_geometry(&poses, k)
                            .unwrap_or_else(|e| panic!("{e}")),
                    );
                }
            })
        });
    }
    // the wrist extended 30°: the long flexors wrap the volar carpus, an
    // ellipsoid (an iterative geodesic), not a cylinder
    let cm = wrap_model.compile().unwrap_or_else(|e| panic!("{e}"));
    let s = &cm.skeleton;
    let mut q = s.default_q();
    for (n, v) in [
        ("wrist_flex", -0.52),
        ("mcp2_flex", 0.8),
        ("pip2_flex", 0.6),
    ] {
        q[s.coordinate(n).unwrap_or_else(|| panic!("{n}")).index()] = v;
    }
    g.bench_function("wrapping_wrist_extended", |b| {
        b.iter(geometry_into(&cm, &q))
    });
    g.finish();
    c.bench_function("validation_run", |b| {
        b.iter(|| black_box(digitus_validate::validate(&cm).unwrap_or_else(|e| panic!("{e}"))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
