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
        // ARMS and Gonzalez import completely; MoBL's four shoulder
        // Ligaments have no digitus force model yet and are listed
        let partial: Vec<&str> = imp
            .report
            .iter()
            .filter(|r| r.mechanics)
            .map(|r| r.element.as_str())
            .collect();
        if file.contains("MOBL") {
            assert_eq!(partial, ["Ligament"; 4], "{file}");
        } else {
            assert!(partial.is_empty(), "{file}: {partial:?}");
        }
    }
}

/// ARMS 4.3's forces, against the file (McFarland et al. 2022): 43 Millard
/// muscles with their own curve parameters, 16 bushings (passive joint
/// torques), 4 coordinate-limit forces converted from OpenSim's degree
/// units; the passive torques are finite over the default posture.
#[test]
fn arms_forces_are_imported_with_their_parameters() {
    let path = shared().join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let imp = digitus_osim::import_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let m = &imp.model;
    let hills: Vec<_> = m.muscles.iter().filter_map(|m| m.hill.as_ref()).collect();
    assert_eq!(hills.len(), 43);
    let ecrl = m
        .muscles
        .iter()
        .find(|m| m.name == "ECRL")
        .and_then(|m| m.hill.as_ref())
        .unwrap_or_else(|| panic!("ECRL"));
    // file lines 5103-5135
    assert_eq!(ecrl.max_isometric_force, 337.3);
    assert_eq!(ecrl.optimal_fiber_length, 0.081);
    assert_eq!(ecrl.tendon_slack_length, 0.244);
    assert_eq!(ecrl.activation.minimum, 0.01);
    match &ecrl.model {
        digitus_muscle::HillModel::Millard2012(p) => {
            assert_eq!(p.active_force_length.min_norm_active_fiber_length, 0.4327);
            assert_eq!(p.active_force_length.shallow_ascending_slope, 0.4613);
            assert_eq!(p.fiber_force_length.strain_at_one_norm_force, 0.6405);
            assert_eq!(
                p.fiber_force_length.stiffness_at_one_norm_force,
                Some(6.3163)
            );
            assert_eq!(p.tendon_force_length.strain_at_one_norm_force, 0.033);
            assert_eq!(p.tendon_force_length.norm_force_at_toe_end, Some(0.2255));
        }
        other => panic!("{other:?}"),
    }
    let count = |kw: &str| -> usize {
        m.mechanisms
            .iter()
            .filter(|x| x.kind.keyword() == kw)
            .map(|x| match &x.kind {
                digitus_model::MechanismKind::Bushing(l) => l.len(),
                digitus_model::MechanismKind::CoordinateLimit(l) => l.len(),
                _ => 0,
            })
            .sum()
    };
    assert_eq!((count("bushing"), count("coordinate_limit")), (16, 4));
    // deviation_ligaments: upper limit 0.349066 "degrees" as OpenSim reads it
    let lim = m
        .mechanisms
        .iter()
        .find_map(|x| match &x.kind {
            digitus_model::MechanismKind::CoordinateLimit(l) => Some(l[0].clone()),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no limits"));
    assert_eq!(lim.coordinate, "deviation");
    assert!((lim.range[1] - 0.349_065_850_398_866_01_f64.to_radians()).abs() < 1e-15);
    assert!(
        (lim.stiffness[1] - 3013.534_548_848_030_2 * 180.0 / std::f64::consts::PI).abs() < 1e-9
    );
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let q = c.skeleton.default_q();
    let tau = c
        .passive_forces(&q, &vec![0.0; q.len()])
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(tau.iter().all(|t| t.is_finite()), "{tau:?}");
    // Gonzalez 1997: 25 Schutte muscles with the file's damping 0.05
    let path = shared().join("models/gonzalez-1997-wrist/wrist.osim");
    let imp = digitus_osim::import_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let schutte: Vec<_> = imp
        .model
        .muscles
        .iter()
        .filter_map(|m| match m.hill.as_ref().map(|h| &h.model) {
            Some(digitus_muscle::HillModel::Schutte1993(s)) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(schutte.len(), 25);
    assert!(
        schutte
            .iter()
            .all(|s| s.damping == 0.05 && s.passive_force_length.is_some())
    );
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
