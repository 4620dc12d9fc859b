//! Subject scaling against independent references: seed 003 Table 1 shares,
//! closed-form solids, and the hand-length definition.

use digitus_body::{MassSpec, SegmentIndex};
use digitus_model::{Subject, hand, scale_model};

/// Seed 003 Table 1 (Engelhardt et al. 2020), % of hand length, written out
/// again here: (segment, share).
const TABLE1: [(&str, f64); 19] = [
    ("distal1", 11.52),
    ("proximal1", 15.76),
    ("metacarpal1", 23.38),
    ("distal2", 8.82),
    ("middle2", 11.75),
    ("proximal2", 20.27),
    ("metacarpal2", 34.82),
    ("distal3", 9.30),
    ("middle3", 14.31),
    ("proximal3", 22.54),
    ("metacarpal3", 33.41),
    ("distal4", 9.54),
    ("middle4", 13.62),
    ("proximal4", 21.05),
    ("metacarpal4", 29.48),
    ("distal5", 8.43),
    ("middle5", 9.56),
    ("proximal5", 16.72),
    ("metacarpal5", 27.11),
];

/// Length of a segment measured on the posed skeleton: from its joint
/// centre to its child's joint centre (or its fingertip).
fn measured_length(c: &digitus_model::CompiledModel, name: &str) -> f64 {
    let s = &c.skeleton;
    let q = s.default_q();
    let poses = s.poses(&q).unwrap_or_else(|e| panic!("{e}"));
    let seg = s.segment(name).unwrap_or_else(|| panic!("{name}"));
    let origin = s.segment_pose(&poses, seg).translation.vector;
    let child = s
        .spec()
        .joints
        .iter()
        .find(|j| j.parent == name)
        .map(|j| j.child.clone());
    let end = match child {
        Some(ch) => {
            s.segment_pose(&poses, s.segment(&ch).unwrap_or_else(|| panic!("{ch}")))
                .translation
                .vector
        }
        None => {
            let n = name.trim_start_matches("distal");
            s.landmark_position(
                &poses,
                s.landmark(&format!("fingertip{n}"))
                    .unwrap_or_else(|| panic!("tip {n}")),
            )
        }
    };
    (end - origin).norm()
}

#[test]
fn segment_lengths_are_table1_shares_of_hand_length() {
    for (hl, hb) in [(182.0, 85.0), (150.0, 70.0), (230.0, 108.0)] {
        let m = scale_model(
            &hand::default_hand(),
            Subject::new(hl * 1e-3, hb * 1e-3).unwrap_or_else(|e| panic!("{e}")),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
        for (name, share) in TABLE1 {
            let expected = share / 100.0 * hl * 1e-3;
            let got = measured_length(&c, name);
            // exact up to round-off: 1e-12 m
            assert!(
                (got - expected).abs() < 1e-12,
                "{name} at HL {hl}: {got} vs {expected}"
            );
        }
    }
}

#[test]
fn masses_are_recomputed_from_scaled_frusta() {
    // a frustum of length L and radii r1, r2: m = ρπL(r1² + r1r2 + r2²)/3
    let base = hand::default_hand();
    let (hl, hb) = (0.200, 0.095);
    let m = scale_model(
        &base,
        Subject::new(hl, hb).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let (sl, sb) = (hl / 0.182, hb / 0.085);
    let mut checked = 0;
    for (i, seg) in base.skeleton.segments.iter().enumerate() {
        if let MassSpec::Frustum {
            length,
            proximal_radius: r1,
            distal_radius: r2,
            density,
        } = seg.mass
        {
            let (l, r1, r2) = (length * sl, r1 * sb, r2 * sb);
            let expected = density * std::f64::consts::PI * l * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0;
            let got = c.skeleton.mass_properties(SegmentIndex(i)).mass;
            assert!(
                (got - expected).abs() / expected < 1e-12,
                "{}: {got} vs {expected}",
                seg.name
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 15, "thumb metacarpal and 14 phalanges are frusta");
}

#[test]
fn hand_length_spans_wrist_crease_to_middle_fingertip() {
    for (hl, hb) in [(0.182, 0.085), (0.165, 0.072), (0.210, 0.096)] {
        let m = scale_model(
            &hand::default_hand(),
            Subject::new(hl, hb).unwrap_or_else(|e| panic!("{e}")),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
        let s = &c.skeleton;
        let poses = s.poses(&s.default_q()).unwrap_or_else(|e| panic!("{e}"));
        let at =
            |n: &str| s.landmark_position(&poses, s.landmark(n).unwrap_or_else(|| panic!("{n}")));
        let d = (at("wrist_crease") - at("fingertip3")).norm();
        assert!((d - hl).abs() < 1e-12, "HL {hl}: measured {d}");
    }
}

#[test]
fn off_axis_offsets_follow_hand_breadth() {
    // joint origins on a segment: the radial (Z) and volar (X) components
    // scale with HB, the long-axis (Y) component with HL
    let base = hand::default_hand();
    let (hl, hb) = (0.19, 0.095);
    let m = scale_model(
        &base,
        Subject::new(hl, hb).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (sl, sb) = (hl / 0.182, hb / 0.085);
    for (a, b) in base.skeleton.joints.iter().zip(&m.skeleton.joints) {
        let (pa, pb) = (
            a.frame_in_parent.translation.vector,
            b.frame_in_parent.translation.vector,
        );
        assert!(
            (pb.x - pa.x * sb).abs() < 1e-15 && (pb.z - pa.z * sb).abs() < 1e-15,
            "{}",
            a.name
        );
        assert!((pb.y - pa.y * sl).abs() < 1e-15, "{}", a.name);
        assert_eq!(
            a.frame_in_parent.rotation, b.frame_in_parent.rotation,
            "{}: orientation kept",
            a.name
        );
    }
    // the reference hand puts CMC 2 on the line from MCP 2 (Buchholz 1992
    // Table 5: 0.251 HB radial, 0.447 HL distal) to the wrist centre
    let c = base.compile().unwrap_or_else(|e| panic!("{e}"));
    let s = &c.skeleton;
    let poses = s.poses(&s.default_q()).unwrap_or_else(|e| panic!("{e}"));
    let mcp2 = s
        .segment_pose(&poses, s.segment("proximal2").unwrap_or_else(|| panic!()))
        .translation
        .vector;
    assert!(
        (mcp2.z - 0.251 * 0.085).abs() < 1e-12 && (mcp2.y + 0.447 * 0.182).abs() < 1e-12,
        "{mcp2:?}"
    );
}

#[test]
fn non_physical_subjects_are_rejected() {
    for (hl, hb) in [
        (0.0, 0.085),
        (-0.18, 0.085),
        (0.09, 0.085),
        (0.31, 0.085),
        (0.18, 0.04),
        (0.18, 0.2),
        (f64::NAN, 0.08),
    ] {
        let e = Subject::new(hl, hb);
        assert!(e.is_err(), "HL {hl} HB {hb} accepted");
    }
    let e = Subject::new(0.5, 0.085)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("hand length") && e.contains("100-300 mm"), "{e}");
}
