//! The default hand against the cadaver tables (issue 7's targets): index
//! finger RMSE at most 1.0 mm with at least 20 of An et al. 1983's 26 cells
//! within 1 SD; the intrinsics extend the PIP and DIP (the extensor
//! mechanism); the wrist muscles act in the right directions.

use digitus_model::hand;

#[test]
fn default_hand_meets_the_index_finger_targets() {
    let c = hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let v = digitus_validate::validate(&c).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.names, "digitus");
    let index = v
        .groups
        .iter()
        .find(|g| g.name == "index finger")
        .unwrap_or_else(|| panic!("no index group"));
    assert_eq!(index.n, 26);
    assert!(index.rmse_mm <= 1.0, "RMSE {} mm", index.rmse_mm);
    assert!(
        index.within_sd >= 20,
        "{} of 26 within 1 SD",
        index.within_sd
    );
    for c in &index.cells {
        if matches!(c.muscle.as_str(), "LU" | "UI") && c.joint != "mcp_flex" && c.joint != "mcp_abd"
        {
            assert!(
                c.model_mm < -0.3,
                "{} at {}: {} mm",
                c.muscle,
                c.joint,
                c.model_mm
            );
        }
    }
    let wrist = v
        .groups
        .iter()
        .find(|g| g.name == "wrist")
        .unwrap_or_else(|| panic!("no wrist group"));
    assert_eq!(wrist.n, 10);
    for c in &wrist.cells {
        assert!(
            c.model_mm * c.exp_mm > 0.0,
            "{} {}: sign",
            c.muscle,
            c.joint
        );
    }
}
