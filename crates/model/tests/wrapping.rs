//! The `wrapping` mechanism: seed 003's WRAP versus VIA switch (Engelhardt
//! et al. 2020). Switched off, a muscle's path is the polyline through its
//! points; the reference is that polyline computed here from the segment
//! poses alone (each point carried into the world by its segment's pose),
//! and, for the lumbrical, its origin placed on the FDP polyline by
//! walking back from the FDP insertion.

use digitus_math::{Real, Vec3};
use digitus_model::muscle::MuscleDef;
use digitus_model::{CompiledModel, MechanismKind, Model, Wrapping, file, hand};
use std::path::Path;

/// Postures [deg] (the other coordinates at 0).
const POSTURES: &[&[(&str, Real)]] = &[
    &[],
    &[("mcp2_flex", 60.0)],
    &[("mcp2_flex", -30.0), ("wrist_flex", 40.0)],
    &[
        ("wrist_flex", -35.0),
        ("wrist_dev", 10.0),
        ("mcp2_flex", 45.0),
        ("mcp2_abd", -10.0),
        ("pip2_flex", 70.0),
        ("dip2_flex", 40.0),
    ],
    &[
        ("mcp2_flex", 80.0),
        ("pip2_flex", 90.0),
        ("dip2_flex", 60.0),
    ],
];

fn q_of(c: &CompiledModel, posture: &[(&str, Real)]) -> Vec<Real> {
    let mut q = vec![0.0; c.skeleton.n_coordinates()];
    for (name, deg) in posture {
        let i = c.coordinate(name).unwrap_or_else(|e| panic!("{e}"));
        q[i.index()] = deg.to_radians();
    }
    q
}

/// The world positions of a muscle's points, from the segment poses.
fn world_points(c: &CompiledModel, q: &[Real], mu: &MuscleDef) -> Vec<Vec3> {
    let poses = c.skeleton.poses(q).unwrap_or_else(|e| panic!("{e}"));
    mu.points
        .iter()
        .map(|p| {
            let s = c.segment(&p.segment).unwrap_or_else(|e| panic!("{e}"));
            let x = c.skeleton.segment_pose(&poses, s);
            x.rotation * p.position + x.translation.vector
        })
        .collect()
}

fn polyline(points: &[Vec3]) -> Real {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// The polyline length of muscle `mu` of `m`, computed by hand: for a
/// muscle on a tendon the origin is the point of the host's polyline at
/// the distal length from the host's insertion.
fn via_length(m: &Model, c: &CompiledModel, q: &[Real], mu: &MuscleDef) -> Real {
    let mut points = world_points(c, q, mu);
    if let Some(t) = &mu.origin_on {
        let host = m.muscles.iter().find(|h| h.name == t.muscle).unwrap();
        let hp = world_points(c, q, host);
        let mut from_end = 0.0;
        let mut origin = None;
        for k in (0..hp.len() - 1).rev() {
            let piece = (hp[k + 1] - hp[k]).norm();
            if from_end + piece >= t.distal_length {
                let back = (hp[k] - hp[k + 1]) / piece;
                origin = Some(hp[k + 1] + back * (t.distal_length - from_end));
                break;
            }
            from_end += piece;
        }
        points[0] = origin.expect("the host is longer than the distal length");
    }
    polyline(&points)
}

fn with_wrapping(enabled: bool, muscles: &[&str]) -> Model {
    let mut m = hand::default_hand();
    let w = m
        .mechanisms
        .iter_mut()
        .find(|k| k.name == "wrapping")
        .expect("the default hand has a wrapping mechanism");
    w.enabled = enabled;
    w.kind = MechanismKind::Wrapping(Wrapping {
        muscles: muscles.iter().map(|s| s.to_string()).collect(),
    });
    m
}

#[test]
fn default_hand_wraps_by_default() {
    let m = hand::default_hand();
    let w = m.mechanism("wrapping").expect("a wrapping mechanism");
    assert!(w.enabled);
    assert_eq!(
        w.kind,
        MechanismKind::Wrapping(Wrapping { muscles: vec![] })
    );
    assert_eq!(w.kind.keyword(), "wrapping");
}

#[test]
fn switched_off_every_muscle_runs_through_its_points() {
    let m = with_wrapping(false, &[]);
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.muscles.len(), m.muscles.len());
    for posture in POSTURES {
        let q = q_of(&c, posture);
        let poses = c.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        for (i, mu) in m.muscles.iter().enumerate() {
            let g = c
                .muscle_geometry(&poses, i)
                .unwrap_or_else(|e| panic!("{} at {posture:?}: {e}", mu.name));
            assert!(
                g.state.contacts.iter().all(|k| !k.in_contact),
                "{} at {posture:?}: a contact",
                mu.name
            );
            let expected = via_length(&m, &c, &q, mu);
            assert!(
                (g.length - expected).abs() <= 1e-12,
                "{} at {posture:?}: {} vs {expected} m",
                mu.name,
                g.length
            );
        }
    }
}

#[test]
fn switched_on_the_wrapped_muscles_are_longer_than_their_polylines() {
    let m = hand::default_hand();
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let mut wrapped = 0;
    for posture in POSTURES {
        let q = q_of(&c, posture);
        let poses = c.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        // the lumbrical's origin rides on the wrapped FDP path, which the
        // polyline reference does not follow
        for (i, mu) in m.muscles.iter().enumerate() {
            if mu.origin_on.is_some() {
                continue;
            }
            let g = c.muscle_geometry(&poses, i).unwrap();
            let via = via_length(&m, &c, &q, mu);
            // at a straight joint the chords between a crossing's via
            // points touch its cylinder (wrap angle 0): no longer there
            if g.state
                .contacts
                .iter()
                .any(|k| k.in_contact && k.wrap_angle > 1e-6)
            {
                wrapped += 1;
                assert!(
                    g.length > via + 1e-7,
                    "{} at {posture:?}: {} vs {via} m",
                    mu.name,
                    g.length
                );
            } else {
                assert!(
                    (g.length - via).abs() <= 1e-12,
                    "{} at {posture:?}: {} vs {via} m",
                    mu.name,
                    g.length
                );
            }
        }
    }
    assert!(wrapped > 10, "{wrapped} wrapped evaluations");
    // the extensor over the flexed MCP's head: longer by far more than
    // round-off
    let q = q_of(&c, &[("mcp2_flex", 60.0)]);
    let poses = c.skeleton.poses(&q).unwrap();
    let i = c.muscle("EDC2").unwrap();
    let g = c.muscle_geometry(&poses, i).unwrap();
    let via = via_length(&m, &c, &q, &m.muscles[i]);
    // its MCP cylinder wraps by the flexion angle
    assert!(
        g.state
            .contacts
            .iter()
            .any(|k| k.in_contact && (k.wrap_angle - 60f64.to_radians()).abs() < 1e-9),
        "{:?}",
        g.state.contacts
    );
    assert!(g.length - via > 1e-4, "{} vs {via} m", g.length);
    let off = with_wrapping(false, &[]).compile().unwrap();
    let g_off = off.muscle_geometry(&poses, i).unwrap();
    assert!(
        g.length - g_off.length > 1e-4,
        "{} vs {}",
        g.length,
        g_off.length
    );
}

#[test]
fn switched_off_for_listed_muscles_only() {
    let m = with_wrapping(false, &["EDC2"]);
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let all = hand::default_hand().compile().unwrap();
    let (edc, fdp) = (c.muscle("EDC2").unwrap(), c.muscle("FDP2").unwrap());
    assert!(c.muscles[edc].path.obstacles.is_empty());
    assert!(!c.muscles[fdp].path.obstacles.is_empty());
    // EDC2 over the flexed MCP, FDP2 over the hyperextended one
    for posture in [&[("mcp2_flex", 60.0)][..], &[("mcp2_flex", -30.0)][..]] {
        let q = q_of(&c, posture);
        let poses = c.skeleton.poses(&q).unwrap();
        let g = c.muscle_geometry(&poses, edc).unwrap();
        assert!(g.state.contacts.is_empty());
        let via = via_length(&m, &c, &q, &m.muscles[edc]);
        assert!((g.length - via).abs() <= 1e-12, "{} vs {via}", g.length);
        let (a, b) = (
            c.muscle_geometry(&poses, fdp).unwrap(),
            all.muscle_geometry(&poses, fdp).unwrap(),
        );
        assert_eq!(a.length, b.length, "FDP2 at {posture:?}");
    }
    let q = q_of(&c, &[("mcp2_flex", -30.0)]);
    let poses = c.skeleton.poses(&q).unwrap();
    let g = c.muscle_geometry(&poses, fdp).unwrap();
    assert!(
        g.state
            .contacts
            .iter()
            .any(|k| k.in_contact && k.wrap_angle > 0.1),
        "FDP2 wraps the hyperextended MCP"
    );
}

#[test]
fn the_mechanism_round_trips_through_a_file() {
    let m = with_wrapping(false, &["FDP2", "EDC2"]);
    let text = file::to_string(&m).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        text.contains(
            "name = \"wrapping\"\nkind = \"wrapping\"\nenabled = false\nmuscles = [\"FDP2\", \"EDC2\"]\n"
        ),
        "{text}"
    );
    let back = file::from_str(&text, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.mechanisms, m.mechanisms);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    let q = q_of(&a, &[("mcp2_flex", 60.0), ("pip2_flex", 30.0)]);
    let poses = a.skeleton.poses(&q).unwrap();
    for name in ["FDP2", "EDC2"] {
        let i = b.muscle(name).unwrap();
        assert!(b.muscles[i].path.obstacles.is_empty(), "{name}");
        let via = via_length(&back, &b, &q, &back.muscles[i]);
        let (ga, gb) = (
            a.muscle_geometry(&poses, i).unwrap(),
            b.muscle_geometry(&poses, i).unwrap(),
        );
        assert!((gb.length - via).abs() <= 1e-12 && ga.length == gb.length);
    }
    // without `muscles` the switch applies to every muscle
    let all = text.replace("muscles = [\"FDP2\", \"EDC2\"]\n", "");
    assert_ne!(all, text);
    let back = file::from_str(&all, None).unwrap_or_else(|e| panic!("{e}"));
    let w = back.mechanism("wrapping").unwrap();
    assert!(!w.enabled);
    assert_eq!(
        w.kind,
        MechanismKind::Wrapping(Wrapping { muscles: vec![] })
    );
    let c = back.compile().unwrap();
    assert!(c.muscles.iter().all(|mu| mu.path.obstacles.is_empty()));
    // it takes no other mechanism's keys
    let bad = text.replace(
        "muscles = [\"FDP2\", \"EDC2\"]\n",
        "muscles = [\"FDP2\", \"EDC2\"]\nlength_dependent = true\n",
    );
    let e = file::from_str(&bad, Some(Path::new("m.toml")))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.starts_with("m.toml:")
            && e.contains("mechanism 'wrapping'")
            && e.contains("does not belong to a wrapping mechanism"),
        "{e}"
    );
    // an unknown kind lists this one among the valid kinds
    let bad = text.replace("kind = \"wrapping\"", "kind = \"wraping\"");
    let e = file::from_str(&bad.replace("muscles = [\"FDP2\", \"EDC2\"]\n", ""), None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("muscle_passive or wrapping"), "{e}");
}

#[test]
fn an_unknown_muscle_is_an_error_naming_it() {
    for enabled in [false, true] {
        let m = with_wrapping(enabled, &["FDP2", "EDC9"]);
        let e = m.compile().err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.contains("mechanism 'wrapping'")
                && e.contains("unknown muscle 'EDC9'")
                && e.contains("did you mean 'EDC2'?"),
            "{e}"
        );
    }
    // in a file, on the mechanism's line
    let text = file::to_string(&with_wrapping(false, &["FDP2"])).unwrap();
    let bad = text.replace("muscles = [\"FDP2\"]", "muscles = [\"FDP2\", \"XYZ\"]");
    assert_ne!(bad, text);
    let line = 1 + bad
        .lines()
        .position(|l| l == "name = \"wrapping\"")
        .expect("the mechanism's name line");
    let e = file::from_str(&bad, Some(Path::new("m.toml")))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.starts_with(&format!("m.toml:{line}:")) && e.contains("unknown muscle 'XYZ'"),
        "{e} (expected line {line})"
    );
}
