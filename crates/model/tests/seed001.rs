//! Mass properties against seed 001 (a SimMechanics hand) Table 2.

use digitus_body::{MassProperties, SegmentIndex};
use digitus_model::hand;

/// Seed 001 Table 2, index..little and thumb: (segment, length cm, proximal
/// and distal diameter cm, mass g, Ixx (long axis) and Iyy = Izz g·cm²).
const TABLE2: [(&str, f64, f64, f64, f64, f64, f64); 15] = [
    ("distal1", 3.26, 2.06, 2.06, 11.72, 6.219, 13.49),
    ("proximal1", 2.01, 2.06, 2.06, 7.23, 3.384, 4.351),
    ("metacarpal1", 6.42, 2.06, 2.06, 23.08, 12.24, 85.42),
    ("distal2", 2.69, 1.64, 1.64, 6.13, 2.061, 4.728),
    ("middle2", 2.18, 1.64, 1.97, 6.03, 2.492, 3.615),
    ("proximal2", 5.68, 1.97, 1.97, 19.27, 9.349, 59.82),
    ("distal3", 2.69, 1.65, 1.65, 6.20, 2.112, 4.798),
    ("middle3", 2.57, 1.65, 2.0, 7.27, 3.076, 5.504),
    ("proximal3", 5.22, 2.0, 2.0, 17.69, 8.847, 44.60),
    ("distal4", 2.78, 1.54, 1.54, 5.58, 1.656, 4.427),
    ("middle4", 2.35, 1.54, 1.87, 5.80, 2.143, 3.718),
    ("proximal4", 5.06, 1.87, 1.87, 14.99, 6.554, 35.27),
    ("distal5", 2.55, 1.40, 1.40, 4.23, 1.038, 2.814),
    ("middle5", 1.69, 1.40, 1.65, 3.34, 0.981, 1.279),
    ("proximal5", 3.96, 1.65, 1.65, 9.13, 3.109, 13.49),
];

#[test]
fn frustum_formula_reproduces_seed001_table2_masses() {
    // Seed 001 used ~1.08 g/cm³ where digitus uses 1.1 (seed 000): masses
    // agree to 3 %. Its cylinder inertias (I_long = ½ m r², I_transverse =
    // m(3r² + L²)/12) must agree to 0.5 % once our mass is scaled to theirs.
    for (name, l, dp, dd, mass_g, ixx, iyy) in TABLE2 {
        let p = MassProperties::frustum(l * 1e-2, dp * 0.5e-2, dd * 0.5e-2, 1100.0);
        let m = p.mass * 1e3;
        assert!(
            (m - mass_g).abs() / mass_g < 0.03,
            "{name}: {m:.2} g vs {mass_g} g"
        );
        if dp == dd {
            let k = mass_g / m; // same shape, their mass
            let i_long = p.inertia[(1, 1)] * 1e7 * k;
            let i_trans = p.inertia[(0, 0)] * 1e7 * k;
            // Two cells of Table 2 disagree with the table's own masses and
            // dimensions and are not compared: the thumb proximal phalanx's
            // I_xx = 3.384 where ½ m r² = 3.835 (a transposed 3.834), and the
            // index proximal phalanx's I_yy = 59.82 where m(3r² + L²)/12 =
            // 56.48. Every other cylinder cell matches to 0.2 %.
            if name != "proximal1" {
                assert!(
                    (i_long - ixx).abs() / ixx < 0.005,
                    "{name}: I_long {i_long:.3} vs {ixx}"
                );
            }
            if name != "proximal2" {
                assert!(
                    (i_trans - iyy).abs() / iyy < 0.005,
                    "{name}: I_trans {i_trans:.3} vs {iyy}"
                );
            }
        }
    }
}

#[test]
fn default_hand_masses_are_of_seed001_magnitude() {
    // The default hand has seed 003's (shorter) segment lengths, so masses
    // differ; the same order of magnitude is required (docs/validation.md
    // tabulates the differences).
    let c = hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    for (name, _, _, _, mass_g, _, _) in TABLE2 {
        let s = c.skeleton.segment(name).unwrap_or_else(|| panic!("{name}"));
        let m = c.skeleton.mass_properties(SegmentIndex(s.index())).mass * 1e3;
        let ratio = m / mass_g;
        assert!(
            (1.0 / 3.0..3.0).contains(&ratio),
            "{name}: {m:.2} g vs seed 001 {mass_g} g"
        );
    }
    // palm (carpals + metacarpals 2-5) against seed 001 Table 3's 181 g
    let palm: f64 = [
        "carpals",
        "metacarpal2",
        "metacarpal3",
        "metacarpal4",
        "metacarpal5",
    ]
    .iter()
    .map(|n| {
        c.skeleton
            .mass_properties(c.skeleton.segment(n).unwrap_or_else(|| panic!("{n}")))
            .mass
            * 1e3
    })
    .sum();
    assert!(
        (palm / 181.0 - 1.0).abs() < 0.35,
        "palm {palm:.1} g vs 181 g"
    );
}
