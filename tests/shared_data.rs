//! Checks against the data in ../shared (run with `cargo test --features shared`).
//! The folder is found at `$DIGITUS_SHARED` or `../shared` beside the project.

use digitus_model::{Subject, hand, scale_model};
use std::path::PathBuf;

fn shared() -> PathBuf {
    std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("shared")
        })
}

/// ANSUR II (Gordon et al. 2014): every one of the 6,068 subjects scales,
/// and the scaled hand measured from the wrist crease to the middle
/// fingertip at full extension equals its hand length within 1 %.
#[test]
fn ansur_ii_subjects_scale_to_their_hand_length() {
    let path = shared().join("data/ansur-ii/ANSUR_II_hand_subset.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (il, ib) = (col("handlength"), col("handbreadth"));
    let base = hand::default_hand();
    let mut n = 0;
    let mut worst: f64 = 0.0;
    for (row, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| {
            f[i].trim()
                .parse::<f64>()
                .unwrap_or_else(|e| panic!("row {}: {e}", row + 2))
        };
        let (hl, hb) = (num(il) * 1e-3, num(ib) * 1e-3);
        let subject = Subject::new(hl, hb).unwrap_or_else(|e| panic!("row {}: {e}", row + 2));
        let model = scale_model(&base, subject).unwrap_or_else(|e| panic!("row {}: {e}", row + 2));
        let c = model
            .compile()
            .unwrap_or_else(|e| panic!("row {}: {e}", row + 2));
        let s = &c.skeleton;
        let poses = s.poses(&s.default_q()).unwrap_or_else(|e| panic!("{e}"));
        let at = |name: &str| {
            s.landmark_position(&poses, s.landmark(name).unwrap_or_else(|| panic!("{name}")))
        };
        let measured = (at("wrist_crease") - at("fingertip3")).norm();
        let rel = (measured - hl).abs() / hl;
        worst = worst.max(rel);
        assert!(
            rel < 0.01,
            "row {}: HL {hl} m, measured {measured} m",
            row + 2
        );
        n += 1;
    }
    assert_eq!(n, 6068, "ANSUR II subset has 6,068 subjects");
    eprintln!(
        "ANSUR II: {n} subjects scaled, worst hand-length error {:.2e}",
        worst
    );
}

/// The public OpenSim models import with their bodies and coordinates, every
/// body lands at a finite place, and the muscles (not imported yet) are
/// listed in the import report as changing the mechanics.
#[test]
fn shared_models_import_with_their_coordinates() {
    let dir = shared();
    for (file, bodies, coords) in [
        (
            "models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim",
            30,
            26,
        ),
        ("models/mobl-arms-4.1/MOBL_ARMS_41.osim", 12, 26),
        ("models/gonzalez-1997-wrist/wrist.osim", 28, 14),
    ] {
        let path = dir.join(file);
        let imp = digitus_osim::import_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let c = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
        let s = &c.skeleton;
        eprintln!(
            "{file}: {} segments, {} coordinates, {} report items",
            s.segments().len(),
            s.n_coordinates(),
            imp.report.len()
        );
        assert_eq!(s.segments().len(), bodies + 1, "{file}: bodies + ground");
        if coords > 0 {
            assert_eq!(s.n_coordinates(), coords, "{file}");
        }
        let poses = s.poses(&s.default_q()).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..s.segments().len() {
            let p = s
                .segment_pose(&poses, digitus_body::SegmentIndex(i))
                .translation
                .vector;
            assert!(
                p.iter().all(|x| x.is_finite()) && p.norm() < 2.0,
                "{file}: segment {i} at {p:?}"
            );
        }
        assert!(
            imp.is_partial(),
            "{file}: muscles are listed as not imported"
        );
    }
}

/// ARMS 4.3 muscle paths: every one of the 43 muscles is imported with its
/// path, and at the default posture evaluates to a finite length in the
/// range of forearm-hand muscle-tendon units (2-50 cm); the ones whose
/// wraps cannot be evaluated are named.
#[test]
fn arms_muscle_paths_evaluate_at_the_default_posture() {
    let path = shared().join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let imp = digitus_osim::import_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let c = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.muscles.len(), 43);
    let poses = c
        .skeleton
        .poses(&c.skeleton.default_q())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut failed = Vec::new();
    for (i, m) in c.muscles.iter().enumerate() {
        match c.muscle_geometry(&poses, i) {
            Ok(g) => {
                eprintln!(
                    "{:>8}: {:.1} mm, {} contacts",
                    m.name,
                    g.length * 1e3,
                    g.state.contacts.iter().filter(|c| c.in_contact).count()
                );
                assert!(
                    g.length.is_finite() && (0.02..0.5).contains(&g.length),
                    "{}: {} m",
                    m.name,
                    g.length
                );
            }
            Err(e) => failed.push(format!("{}: {e}", m.name)),
        }
    }
    eprintln!("failed: {failed:#?}");
    assert!(failed.is_empty(), "{failed:#?}");
}
