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
    assert!((lim.range[1] - 0.349_065_850_398_866_f64.to_radians()).abs() < 1e-15);
    assert!((lim.stiffness[1] - 3_013.534_548_848_03 * 180.0 / std::f64::consts::PI).abs() < 1e-9);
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

/// Export each shared model to .osim and import it again: at 100 random
/// postures within the coordinate ranges every muscle's length and moment
/// arms, and the passive forces, equal the original's to 1e-9 (postures
/// where the original evaluation fails are skipped and counted; most must
/// succeed), and the Hill parameters compare equal.
#[test]
fn shared_models_round_trip_through_osim_export() {
    use rand::{Rng, SeedableRng};
    let dir = shared();
    for (k, file) in [
        "models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim",
        "models/mobl-arms-4.1/MOBL_ARMS_41.osim",
        "models/gonzalez-1997-wrist/wrist.osim",
    ]
    .into_iter()
    .enumerate()
    {
        let started = std::time::Instant::now();
        let imp = digitus_osim::import_file(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        let m = imp.model;
        let e = digitus_osim::export(&m).unwrap_or_else(|e| panic!("{file}: export: {e}"));
        let back = digitus_osim::import(&e.xml, None)
            .unwrap_or_else(|err| panic!("{file}: re-import: {err}"))
            .model;
        assert!(!e.is_partial(), "{file}: {:#?}", e.report);
        // the same Hill parameters, points and wraps, bit for bit
        assert_eq!(m.muscles.len(), back.muscles.len(), "{file}");
        for (a, b) in m.muscles.iter().zip(&back.muscles) {
            assert_eq!(a, b, "{file}: muscle {}", a.name);
        }
        // obstacles: equal, their frames through X-Y-Z angles to rounding
        assert_eq!(m.obstacles.len(), back.obstacles.len(), "{file}");
        for (a, b) in m.obstacles.iter().zip(&back.obstacles) {
            assert_eq!(
                (
                    &a.name,
                    &a.segment,
                    &a.shape,
                    &a.hint,
                    a.skip_when_end_inside
                ),
                (
                    &b.name,
                    &b.segment,
                    &b.shape,
                    &b.hint,
                    b.skip_when_end_inside
                ),
                "{file}"
            );
            let d = (a.frame.translation.vector - b.frame.translation.vector)
                .norm()
                .max(a.frame.rotation.angle_to(&b.frame.rotation));
            assert!(
                d < 1e-14,
                "{file}: obstacle {}: frame differs by {d:e}",
                a.name
            );
        }
        let (ca, cb) = (
            m.compile().unwrap_or_else(|e| panic!("{e}")),
            back.compile().unwrap_or_else(|e| panic!("{e}")),
        );
        let (sa, sb) = (&ca.skeleton, &cb.skeleton);
        let to_b: Vec<usize> = sa
            .coordinates()
            .iter()
            .map(|c| {
                sb.coordinate(&c.name)
                    .unwrap_or_else(|| panic!("{file}: coordinate {} lost", c.name))
                    .index()
            })
            .collect();
        let map = |v: &[f64]| {
            let mut out = vec![0.0; sb.n_coordinates()];
            for (i, x) in v.iter().enumerate() {
                out[to_b[i]] = *x;
            }
            out
        };
        assert_eq!(ca.gravity, cb.gravity, "{file}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x05e1_1000 + k as u64);
        let (mut worst_len, mut worst_arm, mut worst_pose, mut worst_passive) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut evaluated, mut failed) = (0usize, 0usize);
        for _ in 0..100 {
            let mut qa: Vec<f64> = sa
                .coordinates()
                .iter()
                .map(|c| rng.random_range(c.range[0]..=c.range[1]))
                .collect();
            sa.apply_couplers(&mut qa);
            let qdot: Vec<f64> = qa.iter().map(|_| rng.random_range(-2.0..2.0)).collect();
            let qb = map(&qa);
            let (pa, pb) = (
                sa.poses(&qa).unwrap_or_else(|e| panic!("{e}")),
                sb.poses(&qb).unwrap_or_else(|e| panic!("{e}")),
            );
            for (i, s) in sa.segments().iter().enumerate() {
                let j = sb.segment(&s.name).unwrap_or_else(|| panic!("{}", s.name));
                let (xa, xb) = (
                    sa.segment_pose(&pa, digitus_body::SegmentIndex(i)),
                    sb.segment_pose(&pb, j),
                );
                worst_pose = worst_pose
                    .max((xa.translation.vector - xb.translation.vector).norm())
                    .max(xa.rotation.angle_to(&xb.rotation));
            }
            // passive forces include the muscles' (osim_muscle_passive):
            // where a path fails in the original it must fail in the copy
            match (
                ca.passive_forces(&qa, &qdot),
                cb.passive_forces(&qb, &map(&qdot)),
            ) {
                (Ok(fa), Ok(fb)) => {
                    for (i, f) in fa.iter().enumerate() {
                        worst_passive =
                            worst_passive.max((f - fb[to_b[i]]).abs() / f.abs().max(1.0));
                    }
                }
                (Err(_), Err(_)) => {}
                (a, b) => panic!("{file}: passive forces {:?} vs {:?}", a.err(), b.err()),
            }
            for i in 0..ca.muscles.len() {
                let Ok(ga) = ca.muscle_geometry(&pa, i) else {
                    failed += 1;
                    continue;
                };
                let gb = cb.muscle_geometry(&pb, i).unwrap_or_else(|e| {
                    panic!(
                        "{file}: {}: the original evaluates, the re-import not: {e}",
                        ca.muscles[i].name
                    )
                });
                evaluated += 1;
                worst_len = worst_len.max((ga.length - gb.length).abs());
                for (c, r) in ga.moment_arms.iter().enumerate() {
                    worst_arm = worst_arm.max((r - gb.moment_arms[to_b[c]]).abs());
                }
            }
        }
        eprintln!(
            "{file}: {} report items; {evaluated} muscle evaluations compared, {failed} failed in the original; max |ΔL| {worst_len:.2e} m, |Δr| {worst_arm:.2e} m, pose {worst_pose:.2e}, passive (relative) {worst_passive:.2e}; {:.1} s",
            e.report.len(),
            started.elapsed().as_secs_f64()
        );
        assert!(worst_len <= 1e-9 && worst_arm <= 1e-9, "{file}");
        assert!(worst_pose <= 1e-9 && worst_passive <= 1e-9, "{file}");
        assert!(
            evaluated >= 9 * (evaluated + failed) / 10,
            "{file}: {failed} of {} evaluations failed",
            evaluated + failed
        );
    }
}

/// Seed 002's tendon-slack fit on ARMS 4.3 (issue 5's recovery test): the
/// net passive torque of FDSI, FDPI, EDCI and EIP about the index MCP over
/// MCP −45..90° × wrist −60..60° (5° grid) with ARMS's own slack lengths
/// (0.2771, 0.3062, 0.3486, 0.1911 m), fitted from the MoBL-ARMS 4.1 values
/// (0.275, 0.3015, 0.365, 0.21 m): recovered within 0.1 %, and within 1 %
/// with 5 % multiplicative noise on the torques.
#[test]
fn arms_slack_lengths_are_recovered_from_passive_mcp_torques() {
    use digitus_fit::slack::{FitSpec, fit_passive, geometry, passive_torque, units};
    use digitus_fit::torques::TorqueMeasurement;
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let path = shared().join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let imp = digitus_osim::import_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let truth = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
    let names = ["FDSI", "FDPI", "EDCI", "EIP"];
    let mobl = [0.275, 0.3015, 0.365, 0.21];
    // the issue quotes ARMS's values to 4 digits; the file has more
    let arms: Vec<f64> = names
        .iter()
        .zip([0.2771, 0.3062, 0.3486, 0.1911])
        .map(|(n, quoted)| {
            let m = truth.muscle(n).unwrap_or_else(|e| panic!("{e}"));
            let h = truth.muscles[m]
                .hill
                .as_ref()
                .unwrap_or_else(|| panic!("{n}"));
            assert!((h.tendon_slack_length - quoted).abs() < 1e-4, "{n}");
            h.tendon_slack_length
        })
        .collect();
    let mut data = Vec::new();
    for mcp in (-45..=90).step_by(5) {
        for wrist in (-60..=60).step_by(5) {
            data.push(TorqueMeasurement {
                line: 0,
                joint: "2mcp_flexion".into(),
                torque: 0.0,
                posture: vec![
                    ("2mcp_flexion".into(), (mcp as f64).to_radians()),
                    ("flexion".into(), (wrist as f64).to_radians()),
                ],
            });
        }
    }
    let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let found = units(&truth, &names).unwrap_or_else(|e| panic!("{e}"));
    let idx: Vec<usize> = found.iter().map(|(m, _)| *m).collect();
    let u: Vec<_> = found.into_iter().map(|(_, u)| u).collect();
    let g = geometry(&truth, &data, &idx).unwrap_or_else(|e| panic!("{e}"));
    for (k, d) in data.iter_mut().enumerate() {
        d.torque = passive_torque(&u, &g.lengths[k], &g.moment_arms[k])
            .unwrap_or_else(|e| panic!("{e}"))
            .0;
    }
    let mut start = imp.model.clone();
    for mu in &mut start.muscles {
        if let Some(k) = names.iter().position(|n| *n == mu.name) {
            if let Some(h) = mu.hill.as_mut() {
                h.tendon_slack_length = mobl[k];
            }
        }
    }
    let start = start.compile().unwrap_or_else(|e| panic!("{e}"));
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let spec = FitSpec::slack_lengths(&refs);
    let t = std::time::Instant::now();
    let r = fit_passive(&start, &data, &spec).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "exact torques: {:?} in {:?}, {} iterations, RMS {:.3e} -> {:.3e} N m",
        r.fitted
            .iter()
            .map(|f| (f.value, f.change_percent))
            .collect::<Vec<_>>(),
        t.elapsed(),
        r.iterations,
        r.rms_start,
        r.rms
    );
    assert!(r.converged(), "{:?}", r.stop);
    for (f, truth) in r.fitted.iter().zip(&arms) {
        assert!((f.value - truth).abs() < 1e-3 * truth, "{f:?}");
    }
    // 5 % multiplicative noise
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2017);
    let unit_normal = rand_distr::StandardNormal;
    let mut noisy = data.clone();
    for d in &mut noisy {
        let z: f64 = unit_normal.sample(&mut rng);
        d.torque *= 1.0 + 0.05 * z;
    }
    let r = fit_passive(&start, &noisy, &spec).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "noisy torques: {:?}",
        r.fitted
            .iter()
            .map(|f| (f.value, f.standard_error))
            .collect::<Vec<_>>()
    );
    assert!(r.converged(), "{:?}", r.stop);
    for (f, truth) in r.fitted.iter().zip(&arms) {
        assert!((f.value - truth).abs() < 1e-2 * truth, "{f:?}");
    }
}

/// Seed 002's tenodesis on ARMS 4.3 (validation/tenodesis): pronated, with
/// the extrinsic muscles' length-dependent passive forces, the MCP ends at
/// least 60° more extended than it started as the wrist flexes; with the
/// single-joint replacement it moves less than 10° (gravity alone).
#[test]
fn arms_tenodesis_extends_the_finger_only_with_length_dependence() {
    let path = shared().join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let model = digitus_osim::import_file(&path)
        .unwrap_or_else(|e| panic!("{e}"))
        .model;
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("validation/tenodesis");
    let mcp_change = |case: &str| -> f64 {
        let p = digitus_sim::protocol::read(&dir.join(format!("{case}.toml")))
            .unwrap_or_else(|e| panic!("{e}"));
        let s = digitus_sim::run::simulate(&model, &p, None).unwrap_or_else(|e| panic!("{e}"));
        let k = s
            .names
            .iter()
            .position(|n| n == "2mcp_flexion")
            .unwrap_or_else(|| panic!("mcp"));
        let start = s.coordinates[0][k].to_degrees();
        let end = s.coordinates[s.coordinates.len() - 1][k].to_degrees();
        eprintln!("{case}: MCP {start:.1} -> {end:.1} deg");
        end - start
    };
    assert!(mcp_change("pronated") < -60.0);
    assert!(mcp_change("pronated_single_joint").abs() < 10.0);
}

/// The default hand's linear passive joint stiffness and damping (its
/// `joint_viscoelasticity` mechanism) are the means of Tsakonas et al.
/// 2023's in-vivo measurements (18-23 participants per finger), recomputed
/// here from the published per-participant values: MCP, PIP, DIP flexion
/// and MCP abduction of fingers 2-5, K [N·m/rad] and B [N·m·s/rad], to the
/// four significant digits the model states. Each lies inside the
/// participants' range.
#[test]
fn default_hand_passive_joints_are_the_tsakonas_2023_means() {
    let model = digitus_model::hand::default_hand();
    let springs = model
        .mechanisms
        .iter()
        .find_map(|m| match &m.kind {
            digitus_model::MechanismKind::JointViscoelastic(s) => Some(s.clone()),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no joint_viscoelasticity mechanism"));
    for (n, finger) in [(2, "Index"), (3, "Middle"), (4, "Ring"), (5, "Little")] {
        let path = shared().join(format!(
            "data/tsakonas-2023-finger-passive/Publication_Data__{finger}.csv"
        ));
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // rows after the three header lines: K, B pairs for MCP, PIP, DIP, abduction
        let mut columns = vec![Vec::new(); 8];
        for line in text.lines().skip(3) {
            let f: Vec<&str> = line.split(',').collect();
            let values: Vec<Option<f64>> = (0..8)
                .map(|k| f.get(k).and_then(|v| v.trim().parse().ok()))
                .collect();
            if values.iter().all(|v| v.is_some()) {
                for (k, v) in values.into_iter().enumerate() {
                    columns[k].push(v.unwrap_or(f64::NAN));
                }
            }
        }
        assert!(
            columns[0].len() >= 18,
            "{finger}: {} participants",
            columns[0].len()
        );
        for (k, coordinate) in [
            (0, format!("mcp{n}_flex")),
            (2, format!("pip{n}_flex")),
            (4, format!("dip{n}_flex")),
            (6, format!("mcp{n}_abd")),
        ] {
            let s = springs
                .iter()
                .find(|s| s.coordinate == coordinate)
                .unwrap_or_else(|| panic!("no spring on {coordinate}"));
            for (col, value) in [(k, s.stiffness), (k + 1, s.damping)] {
                let data = &columns[col];
                let mean = data.iter().sum::<f64>() / data.len() as f64;
                assert!(
                    (value - mean).abs() <= 5e-4 * mean.abs(),
                    "{coordinate} column {col}: model {value}, data mean {mean}"
                );
                let (lo, hi) = data
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
                assert!(value >= lo && value <= hi);
            }
        }
    }
}

/// Seed 000's grasp cohort on ANSUR II hands (issue 10), a subset: 3
/// subjects × 2 trials, digits 2 and 3 (the full design is `digitus study
/// identification --subjects 28 --digits 2,3,4,5`, docs/identification.md).
/// The least-squares fit reaches the noise floor (the RMSE of the truth's
/// own gains, θ⁰ and θᶠ from the first and last samples as every fit takes
/// them) on most joints, its median joint within 10 % of it; the paper's
/// search stays well above it.
#[test]
fn the_grasp_cohort_is_identified_to_its_noise_floor() {
    use digitus_cli::args::MethodArg;
    use digitus_cli::identify::{cohort_args, study};
    let data = shared().join("data/ansur-ii/ANSUR_II_hand_subset.csv");
    let args = cohort_args((3, 2), &[2, 3], 1.5, Some(&data), 1);
    let report = study(
        &hand::default_hand(),
        &args,
        &[MethodArg::Lsq, MethodArg::Paper],
        50,
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    let methods = report.json["methods"]
        .as_array()
        .unwrap_or_else(|| panic!("{}", report.json));
    let get = |name: &str| {
        methods
            .iter()
            .find(|m| m["method"] == name)
            .unwrap_or_else(|| panic!("{name}"))
    };
    let (lsq, paper) = (get("lsq"), get("paper"));
    let median = |m: &serde_json::Value, k: &str| m[k]["median"].as_f64().unwrap_or(f64::NAN);
    let joints = 3 * 2 * 2 * 3;
    assert!(
        median(lsq, "rmse_over_floor") < 1.1,
        "lsq over the floor: {}",
        lsq["rmse_over_floor"]
    );
    // 36 of 36 measured (30 before the LM's scaling was kept from
    // shrinking, docs/identification.md item 6)
    let at_floor = lsq["joints_at_floor"].as_u64().unwrap_or(0);
    assert!(
        at_floor * 10 >= 9 * joints,
        "{at_floor} of {joints} at the floor"
    );
    assert!(
        median(paper, "rmse_over_floor") > 2.0,
        "paper over the floor: {}",
        paper["rmse_over_floor"]
    );
    // the fit's gains near the truth: median relative errors below 10 %
    // (4.6, 7.6 and 2.7 % measured; the search's 40-54 %)
    for p in ["kp", "kd", "m_max"] {
        let e = lsq["relative_error_abs"][p]["median"]
            .as_f64()
            .unwrap_or(f64::NAN);
        assert!(e < 0.10, "{p}: {e}");
    }
}
