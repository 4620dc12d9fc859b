//! The `digitus` program as a user runs it: outputs, units and errors.

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Command, Output};

fn digitus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_digitus"))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run digitus: {e}"))
}

fn json(args: &[&str]) -> Value {
    let out = digitus(args);
    assert!(
        out.status.success(),
        "digitus {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

fn fails_with(args: &[&str], needle: &str) {
    let out = digitus(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "digitus {args:?} should fail");
    assert!(
        err.contains(needle),
        "digitus {args:?}: stderr lacks '{needle}': {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("digitus-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{e}"));
    d
}

#[test]
fn scale_gives_table1_index_phalanges() {
    // seed 003 Table 1: PP 20.27 %, MP 11.75 %, DP 8.82 % of HL = 182 mm
    let v = json(&[
        "scale",
        "--hand-length",
        "182",
        "--hand-breadth",
        "85",
        "--json",
    ]);
    let segs = v["segments"]
        .as_array()
        .unwrap_or_else(|| panic!("segments: {v}"));
    let length = |name: &str| {
        segs.iter()
            .find(|s| s["name"] == name)
            .and_then(|s| s["length_m"].as_f64())
            .unwrap_or_else(|| panic!("{name}"))
    };
    for (name, expected_mm) in [("proximal2", 36.9), ("middle2", 21.4), ("distal2", 16.1)] {
        let got = length(name) * 1e3;
        assert!(
            (got - expected_mm).abs() <= 0.1,
            "{name}: {got:.2} mm vs {expected_mm}"
        );
    }
    assert!(segs.iter().all(|s| s["mass_kg"].as_f64().is_some()));
    // 21 segments: forearm, carpals, 5 metacarpals, 14 phalanges
    assert_eq!(segs.len(), 21);
}

#[test]
fn scale_writes_a_model_that_loads_again() {
    let d = temp_dir("scale");
    let path = d.join("big.toml");
    let p = path.to_string_lossy().to_string();
    let v = json(&[
        "scale",
        "--hand-length",
        "210",
        "--hand-breadth",
        "96",
        "--out",
        &p,
        "--json",
    ]);
    assert!(path.exists());
    assert!(
        std::fs::read_dir(&d).map(|r| r.count()).unwrap_or(0) == 1,
        "no temporary file is left behind"
    );
    let pp2 = |v: &Value| {
        v["segments"]
            .as_array()
            .and_then(|s| s.iter().find(|s| s["name"] == "proximal2"))
            .and_then(|s| s["length_m"].as_f64())
    };
    assert!((pp2(&v).unwrap_or(0.0) - 0.2027 * 0.210).abs() < 1e-12);
    // scaling the written model back to 182 mm gives the default lengths
    let w = json(&[
        "scale",
        "--model",
        &p,
        "--hand-length",
        "182",
        "--hand-breadth",
        "85",
        "--json",
    ]);
    assert!((pp2(&w).unwrap_or(0.0) - 0.2027 * 0.182).abs() < 1e-12);
}

#[test]
fn kinematics_reports_frames_and_fingertips_in_metres() {
    let v = json(&["kinematics", "--json"]);
    for digit in ["thumb", "index", "middle", "ring", "little"] {
        let p = v["fingertips"][digit]
            .as_array()
            .unwrap_or_else(|| panic!("{digit}: {v}"));
        assert_eq!(p.len(), 3);
    }
    assert!(v["frames"]["distal5"].is_array());
    // extended middle finger: tip 0.9075 HL distal of the wrist centre
    // (Buchholz MCP3 0.446 + seed 003 PP 0.2254 + MP 0.1431 + DP 0.0930)
    let y = v["fingertips"]["middle"][1].as_f64().unwrap_or(0.0);
    assert!((y + 0.9075 * 0.182).abs() < 1e-9, "{y}");
    // flexing the index MCP 90° brings its tip volar by about PP + MP + DP
    let f = json(&["kinematics", "--set", "mcp2_flex=90", "--json"]);
    let x = f["fingertips"]["index"][0].as_f64().unwrap_or(0.0);
    let expected = (0.2027 + 0.1175 + 0.0882) * 0.182;
    assert!((x - expected).abs() < 1e-9, "{x} vs {expected}");
}

#[test]
fn bad_input_is_a_clear_error() {
    fails_with(
        &["scale", "--hand-length", "0", "--hand-breadth", "85"],
        "hand length",
    );
    fails_with(
        &["scale", "--hand-length", "-182", "--hand-breadth", "85"],
        "hand length",
    );
    fails_with(
        &["scale", "--hand-length", "350", "--hand-breadth", "85"],
        "100-300 mm",
    );
    fails_with(
        &["scale", "--hand-length", "182", "--hand-breadth", "20"],
        "hand breadth",
    );
    fails_with(
        &["kinematics", "--set", "mcp2_flx=10"],
        "did you mean 'mcp2_flex'",
    );
    fails_with(
        &["kinematics", "--set", "mcp2_flex=120"],
        "impossible posture",
    );
    fails_with(&["kinematics", "--set", "mcp2_flex"], "COORD=DEGREES");
    fails_with(&["kinematics", "--set", "mcp2_flex=abc"], "not a number");
    fails_with(
        &["kinematics", "--model", "/nonexistent/hand.toml"],
        "/nonexistent/hand.toml",
    );
    let d = temp_dir("bad");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "format = \"digitus-model\"\nversion = 1\nname = \"x\"\n[[segment]]\nname = \"a\"\nweight = 3\n")
        .unwrap_or_else(|e| panic!("{e}"));
    fails_with(
        &["kinematics", "--model", &bad.to_string_lossy()],
        "bad.toml:6:",
    );
    fails_with(
        &["kinematics", "--model", "hand.xyz"],
        "unknown model file type",
    );
}

#[test]
fn urdf_round_trip_through_the_cli_keeps_kinematics() {
    let d = temp_dir("urdf");
    let urdf = d.join("hand.urdf");
    let toml = d.join("hand.toml");
    let u = urdf.to_string_lossy().to_string();
    let t = toml.to_string_lossy().to_string();
    json(&["export-urdf", "--out", &u, "--json"]);
    json(&["import-urdf", &u, "--out", &t, "--json"]);
    let set = [
        "--set",
        "mcp2_flex=40",
        "--set",
        "pip3_flex=60",
        "--set",
        "wrist_dev=5",
        "--set",
        "cmc1_abd=10",
    ];
    let mut a = vec!["kinematics", "--json"];
    a.extend(set);
    let mut b = vec!["kinematics", "--json", "--model", &t];
    b.extend(set);
    let (va, vb) = (json(&a), json(&b));
    for (name, p) in va["frames"].as_object().unwrap_or_else(|| panic!("frames")) {
        for k in 0..3 {
            let x = p[k].as_f64().unwrap_or(f64::NAN);
            let y = vb["frames"][name][k].as_f64().unwrap_or(f64::NAN);
            assert!((x - y).abs() < 1e-12, "{name}[{k}]: {x} vs {y}");
        }
    }
}

#[test]
fn every_command_has_help() {
    for cmd in [
        &["scale"][..],
        &["kinematics"],
        &["export-urdf"],
        &["import-urdf"],
        &["moment-arms"],
        &["path", "probe"],
    ] {
        let mut args = cmd.to_vec();
        args.push("--help");
        let out = digitus(&args);
        assert!(out.status.success(), "{cmd:?} --help");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("--json"),
            "{cmd:?} --help lists --json"
        );
    }
}

/// The default hand with an index flexor appended: a via point on the
/// metacarpal 8 mm volar of the MCP centre and one on the proximal phalanx
/// 8 mm volar, 10 mm distal.
fn model_with_flexor(dir: &std::path::Path) -> PathBuf {
    let base = dir.join("hand.toml");
    let b = base.to_string_lossy().to_string();
    json(&[
        "scale",
        "--hand-length",
        "182",
        "--hand-breadth",
        "85",
        "--out",
        &b,
        "--json",
    ]);
    let mut text = std::fs::read_to_string(&base).unwrap_or_else(|e| panic!("{e}"));
    // metacarpal 2 length 0.3482 HL: the MCP centre is at y = −0.0633724
    text.push_str(
        "\n[[muscle]]\nname = \"FLEX2\"\n\
         [[muscle.point]]\nsegment = \"metacarpal2\"\nposition_m = [0.008, -0.03, 0.0]\n\
         [[muscle.point]]\nsegment = \"metacarpal2\"\nposition_m = [0.008, -0.0633724, 0.0]\n\
         [[muscle.point]]\nsegment = \"proximal2\"\nposition_m = [0.008, -0.010, 0.0]\n",
    );
    // a second muscle whose middle point is on the path only for MCP
    // flexion of 30-100 degrees
    text.push_str(
        "\n[[muscle]]\nname = \"COND2\"\n\
         [[muscle.point]]\nsegment = \"metacarpal2\"\nposition_m = [0.008, -0.03, 0.0]\n\
         [[muscle.point]]\nsegment = \"metacarpal2\"\nposition_m = [0.012, -0.0633724, 0.0]\n\
         active_when = { coordinate = \"mcp2_flex\", range_deg = [30.0, 100.0] }\n\
         [[muscle.point]]\nsegment = \"proximal2\"\nposition_m = [0.008, -0.010, 0.0]\n",
    );
    let path = dir.join("flexor.toml");
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
    path
}

#[test]
fn moment_arms_of_a_via_point_flexor_match_the_closed_form() {
    // rotating p2 about the MCP axis u through the joint centre:
    // L = |p2 − p1|, r = −dL/dθ = −u·(p1 × p2)/L with p1, p2 relative to the
    // centre in the proximal phalanx's (flexed) frame
    let d = temp_dir("moment-arms");
    let model = model_with_flexor(&d);
    let m = model.to_string_lossy().to_string();
    let v = json(&[
        "moment-arms",
        "--model",
        &m,
        "--muscle",
        "FLEX2",
        "--coordinate",
        "mcp2_flex",
        "--range",
        "0:90:31",
        "--json",
    ]);
    let angles = v["angles_deg"].as_array().unwrap_or_else(|| panic!("{v}"));
    assert_eq!(angles.len(), 31);
    for (i, a) in angles.iter().enumerate() {
        let t = a.as_f64().unwrap_or(f64::NAN).to_radians();
        // in the metacarpal frame at the MCP centre: p1 = (0.008, 0, 0),
        // p2 = Rz(t)(0.008, −0.010, 0)
        let (p1, p2) = (
            [0.008, 0.0],
            [
                0.008 * t.cos() + 0.010 * t.sin(),
                0.008 * t.sin() - 0.010 * t.cos(),
            ],
        );
        let l = ((p2[0] - p1[0]).powi(2) + (p2[1] - p1[1]).powi(2)).sqrt();
        let r = -(p1[0] * p2[1] - p1[1] * p2[0]) / l;
        let got = v["moment_arm_mm"][i].as_f64().unwrap_or(f64::NAN) * 1e-3;
        assert!((got - r).abs() < 1e-12, "{a} deg: {got} vs {r}");
        // tendon excursion over 3° steps: within 0.05 mm of the analytic value
        let exc = v["excursion_moment_arm_mm"][i].as_f64().unwrap_or(f64::NAN) * 1e-3;
        assert!((exc - r).abs() < 5e-5, "{a} deg: excursion {exc} vs {r}");
    }
    fails_with(
        &[
            "moment-arms",
            "--model",
            &m,
            "--muscle",
            "FLX2",
            "--coordinate",
            "mcp2_flex",
        ],
        "did you mean 'FLEX2'",
    );
    fails_with(
        &[
            "moment-arms",
            "--model",
            &m,
            "--muscle",
            "FLEX2",
            "--coordinate",
            "mcp2_flex",
            "--range",
            "0:90",
        ],
        "FROM:TO:STEPS",
    );
}

#[test]
fn path_probe_reports_a_straight_path_through_points() {
    let d = temp_dir("probe");
    let f = d.join("p.json");
    std::fs::write(
        &f,
        r#"{"points": [[0,0,0],[0.03,0.04,0],[0.03,0.04,0.012]]}"#,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let v = json(&["path", "probe", &f.to_string_lossy(), "--json"]);
    assert!(
        (v["length"].as_f64().unwrap_or(0.0) - 0.062).abs() < 1e-15,
        "{v}"
    );
    assert_eq!(v["status"], "converged");
    std::fs::write(&f, r#"{"points": [[0,0,0]]}"#).unwrap_or_else(|e| panic!("{e}"));
    fails_with(
        &["path", "probe", &f.to_string_lossy()],
        "at least two points",
    );
    std::fs::write(&f, "{\"points\": [[0,0,0],\n[1,2]]}").unwrap_or_else(|e| panic!("{e}"));
    fails_with(&["path", "probe", &f.to_string_lossy()], "line 2");
}

#[test]
fn import_osim_reports_and_refuses_partial_imports() {
    let d = temp_dir("osim");
    let complete = r#"<?xml version="1.0"?>
<OpenSimDocument Version="40000"><Model name="pin">
<gravity>0 -9.80665 0</gravity><Ground name="ground"/>
<BodySet><objects><Body name="b"><mass>0.1</mass><mass_center>0 -0.02 0</mass_center><inertia>1e-5 2e-6 1e-5 0 0 0</inertia></Body></objects></BodySet>
<JointSet><objects><PinJoint name="j"><socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>/bodyset/b</socket_child_frame>
<coordinates><Coordinate name="q"><range>-1 1</range></Coordinate></coordinates></PinJoint></objects></JointSet>
</Model></OpenSimDocument>"#;
    let f = d.join("pin.osim");
    std::fs::write(&f, complete).unwrap_or_else(|e| panic!("{e}"));
    let p = f.to_string_lossy().to_string();
    // a complete import works directly as --model
    let v = json(&["kinematics", "--model", &p, "--set", "q=30", "--json"]);
    assert!(v["frames"]["b"].is_array(), "{v}");
    // with a muscle the import is partial: refused without --allow-partial
    let partial = complete.replace(
        "</JointSet>",
        "</JointSet><ForceSet><objects><Millard2012EquilibriumMuscle name=\"M\"/></objects></ForceSet>",
    );
    let g = d.join("partial.osim");
    std::fs::write(&g, partial).unwrap_or_else(|e| panic!("{e}"));
    let gp = g.to_string_lossy().to_string();
    fails_with(&["import-osim", &gp], "--allow-partial");
    fails_with(&["kinematics", "--model", &gp], "could not be imported");
    let out = d.join("partial.toml");
    let o = out.to_string_lossy().to_string();
    let r = json(&["import-osim", &gp, "--allow-partial", "--out", &o, "--json"]);
    assert_eq!(r["partial"], true);
    assert_eq!(r["report"][0]["name"], "M");
    assert!(out.exists());
    json(&["kinematics", "--model", &o, "--json"]);
}

/// export-osim writes the default hand as .osim that loads again as
/// --model with the same kinematics; an export that cannot hold something
/// mechanical (a lumbrical on a tendon) is refused without --allow-partial.
#[test]
fn export_osim_round_trip_through_the_cli_keeps_kinematics() {
    use digitus_model::muscle::{MuscleDef, PointDef, PointDefKind, TendonOrigin};
    let d = temp_dir("export-osim");
    let osim = d.join("hand.osim");
    let o = osim.to_string_lossy().to_string();
    let out = digitus(&["export-osim", "--help"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("--allow-partial"));
    let r = json(&["export-osim", "--out", &o, "--json"]);
    assert_eq!(r["partial"], false, "{r}");
    // the forearm (the root) is a body welded to OpenSim's ground
    assert_eq!(r["bodies"], 21, "{r}");
    let set = [
        "--set",
        "mcp2_flex=40",
        "--set",
        "pip3_flex=60",
        "--set",
        "cmc1_abd=10",
    ];
    let mut a = vec!["kinematics", "--json"];
    a.extend(set);
    let mut b = vec!["kinematics", "--json", "--model", &o];
    b.extend(set);
    let (va, vb) = (json(&a), json(&b));
    for (name, p) in va["frames"].as_object().unwrap_or_else(|| panic!("frames")) {
        for k in 0..3 {
            let x = p[k].as_f64().unwrap_or(f64::NAN);
            let y = vb["frames"][name][k].as_f64().unwrap_or(f64::NAN);
            assert!((x - y).abs() < 1e-12, "{name}[{k}]: {x} vs {y}");
        }
    }
    // a lumbrical on the FDP tendon has no OpenSim equivalent
    let mut m = digitus_model::hand::default_hand();
    let point = |segment: &str, x: f64| PointDef {
        segment: segment.into(),
        position: nalgebra::Vector3::new(x, -0.01, 0.0),
        kind: PointDefKind::Fixed,
    };
    m.muscles = vec![
        MuscleDef {
            name: "FDP2".into(),
            points: vec![point("carpals", 0.01), point("distal2", 0.004)],
            wraps: Vec::new(),
            origin_on: None,
            hill: None,
        },
        MuscleDef {
            name: "LU2".into(),
            points: vec![point("carpals", 0.01), point("proximal2", -0.004)],
            wraps: Vec::new(),
            origin_on: Some(TendonOrigin {
                muscle: "FDP2".into(),
                distal_length: 0.05,
            }),
            hill: None,
        },
    ];
    let toml = d.join("lumbrical.toml");
    digitus_model::file::write(&m, &toml).unwrap_or_else(|e| panic!("{e}"));
    let t = toml.to_string_lossy().to_string();
    let lossy = d.join("lumbrical.osim");
    let l = lossy.to_string_lossy().to_string();
    fails_with(
        &["export-osim", "--model", &t, "--out", &l],
        "--allow-partial",
    );
    assert!(!lossy.exists(), "nothing written when refused");
    let r = json(&[
        "export-osim",
        "--model",
        &t,
        "--out",
        &l,
        "--allow-partial",
        "--json",
    ]);
    assert_eq!(r["partial"], true);
    assert!(
        r["report"].as_array().is_some_and(|a| a
            .iter()
            .any(|x| x["name"] == "LU2" && x["mechanics"] == true)),
        "{r}"
    );
    assert!(lossy.exists());
}
