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
