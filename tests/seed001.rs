//! Seed 001's anthropometry (validation/seed001-hand.toml) against the
//! paper's own geometry: each Table 2 inertia is that of the solid the
//! paper says it models (a cylinder of the given length, diameter and mass:
//! Ixx = m r²/2 about the long axis, Iyy = Izz = m (3r² + L²)/12; the
//! conical middle phalanges' axial Ixx = (3/10) m (R⁵ − r⁵)/(R³ − r³)), in
//! the file's segment axes (long axis Y), and the file's joints sit at
//! Table 2's lengths and Table 3's wrist-MCP distances.
//!
//! Two of Table 2's 27 checkable cells do not fit its own solids, and each
//! fits after swapping two digits: D1 PP's Ixx 3.384 g·cm² is the
//! cylinder's 3.835 (3.834 printed as 3.384?), and D2 PP's Iyy = Izz 59.82
//! g·cm² is that of a 5.86 cm cylinder where the table says 5.68 cm. The
//! model file keeps the printed values; the test checks both findings.

use digitus_math::Vec3;
use std::path::Path;

/// (segment, length [cm], proximal and distal diameter [cm], mass [g]):
/// seed 001 Table 2.
const TABLE2: [(&str, f64, f64, f64, f64); 15] = [
    ("distal1", 3.26, 2.06, 2.06, 11.72),
    ("proximal1", 2.01, 2.06, 2.06, 7.23),
    ("metacarpal1", 6.42, 2.06, 2.06, 23.08),
    ("distal2", 2.69, 1.64, 1.64, 6.13),
    ("middle2", 2.18, 1.64, 1.97, 6.03),
    ("proximal2", 5.68, 1.97, 1.97, 19.27),
    ("distal3", 2.69, 1.65, 1.65, 6.20),
    ("middle3", 2.57, 1.65, 2.0, 7.27),
    ("proximal3", 5.22, 2.0, 2.0, 17.69),
    ("distal4", 2.78, 1.54, 1.54, 5.58),
    ("middle4", 2.35, 1.54, 1.87, 5.80),
    ("proximal4", 5.06, 1.87, 1.87, 14.99),
    ("distal5", 2.55, 1.40, 1.40, 4.23),
    ("middle5", 1.69, 1.40, 1.65, 3.34),
    ("proximal5", 3.96, 1.65, 1.65, 9.13),
];

fn model() -> digitus_model::CompiledModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/seed001-hand.toml");
    digitus_model::file::read(&path)
        .and_then(|m| m.compile())
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn table2_inertias_are_those_of_the_papers_cylinders_and_cones() {
    let c = model();
    let sk = &c.skeleton;
    for (name, l, dp, dd, m) in TABLE2 {
        let s = sk.segment(name).unwrap_or_else(|| panic!("{name}"));
        let mp = sk.mass_properties(s);
        assert!((mp.mass - m * 1e-3).abs() < 1e-12, "{name} mass");
        assert!((mp.com - Vec3::new(0.0, -0.5 * l * 1e-2, 0.0)).norm() < 1e-12);
        let g_cm2 = |i: f64| i * 1e7;
        let (rp, rd) = (0.5 * dp, 0.5 * dd);
        let axial = if dp == dd {
            0.5 * m * rp * rp
        } else {
            let (big, small) = (rp.max(rd), rp.min(rd));
            0.3 * m * (big.powi(5) - small.powi(5)) / (big.powi(3) - small.powi(3))
        };
        let file_axial = g_cm2(mp.inertia[(1, 1)]);
        if name == "proximal1" {
            // the printed 3.384 is 12 % off; 3.834 is within rounding
            assert!((file_axial - axial).abs() > 0.1 * axial);
            assert!((3.834 - axial).abs() < 0.001 * axial, "{axial}");
        } else {
            assert!(
                (file_axial - axial).abs() < 0.005 * axial,
                "{name}: axial {file_axial} g cm² vs {axial}"
            );
        }
        if dp == dd {
            let transverse = |l: f64| m * (3.0 * rp * rp + l * l) / 12.0;
            for k in [0, 2] {
                let file = g_cm2(mp.inertia[(k, k)]);
                if name == "proximal2" {
                    // 59.82 is 6 % off at 5.68 cm, within rounding at 5.86 cm
                    assert!((file - transverse(l)).abs() > 0.05 * file);
                    assert!((file - transverse(5.86)).abs() < 0.002 * file);
                } else {
                    assert!(
                        (file - transverse(l)).abs() < 0.005 * file,
                        "{name}: transverse {file} g cm² vs {}",
                        transverse(l)
                    );
                }
            }
        }
    }
}

#[test]
fn joints_sit_at_table2_lengths_and_table3_palm_distances() {
    let c = model();
    let sk = &c.skeleton;
    let poses = sk.poses(&sk.default_q()).unwrap_or_else(|e| panic!("{e}"));
    let origin = |s: &str| {
        sk.segment_pose(&poses, sk.segment(s).unwrap_or_else(|| panic!("{s}")))
            .translation
            .vector
    };
    for (parent, child, l) in [
        ("proximal2", "middle2", 5.68),
        ("middle2", "distal2", 2.18),
        ("proximal5", "middle5", 3.96),
        ("metacarpal1", "proximal1", 6.42),
        ("proximal1", "distal1", 2.01),
    ] {
        let d = (origin(child) - origin(parent)).norm();
        assert!((d - l * 1e-2).abs() < 1e-12, "{parent}-{child}: {d}");
    }
    // Table 3: wrist (forearm origin) to MCP 2-5
    for (k, cm) in [7.18, 8.13, 7.48, 7.09].iter().enumerate() {
        let d = origin(&format!("proximal{}", k + 2)).norm();
        assert!((d - cm * 1e-2).abs() < 1e-9, "wrist-MCP{}: {d}", k + 2);
    }
    let palm = sk.mass_properties(sk.segment("carpals").unwrap_or_else(|| panic!("carpals")));
    assert!((palm.mass - 0.181).abs() < 1e-12);
}
