//! Seed 002's tenodesis on the default digitus hand (issue 6's integration
//! test; validation/tenodesis/digitus_*.toml): pronated, with the extrinsic
//! muscles' length-dependent passive forces, the MCP ends at least 60°
//! more extended than it started as the wrist flexes from 60° extension to
//! 60° flexion; with single-joint passive curves instead it moves less
//! than 10°, and the supinated finger starts more extended.

use std::path::PathBuf;

fn mcp(case: &str) -> (f64, f64) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../validation/tenodesis");
    let p = digitus_sim::protocol::read(&dir.join(format!("digitus_{case}.toml")))
        .unwrap_or_else(|e| panic!("{e}"));
    let model = digitus_model::hand::default_hand();
    let s = digitus_sim::run::simulate(&model, &p, None).unwrap_or_else(|e| panic!("{e}"));
    let k = s
        .names
        .iter()
        .position(|n| n == "mcp2_flex")
        .unwrap_or_else(|| panic!("mcp2_flex"));
    let first = s.coordinates[0][k].to_degrees();
    let last = s.coordinates[s.coordinates.len() - 1][k].to_degrees();
    (first, last)
}

#[test]
fn default_hand_tenodesis_needs_the_length_dependence() {
    let (a, b) = mcp("pronated");
    assert!(b - a < -60.0, "pronated: MCP {a:.1} -> {b:.1} deg");
    let (c, d) = mcp("pronated_single_joint");
    assert!(
        (d - c).abs() < 10.0,
        "single-joint: MCP {c:.1} -> {d:.1} deg"
    );
    let (e, _) = mcp("supinated_single_joint");
    assert!(
        e < c,
        "supinated starts more extended: {e:.1} vs {c:.1} deg"
    );
}
