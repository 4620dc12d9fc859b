//! Measurement sets: reading the example set, units, write→read round
//! trips, and the errors (each names the file and the line).

use std::path::{Path, PathBuf};

use digitus_diagnose::measure::{
    self, Channel, Fault, Kind, MANIFEST, MeasureError, MeasurementSet, Observation, Trial,
};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/index_passive")
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("diagnose-measure")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read_ok(dir: &Path) -> MeasurementSet {
    measure::read(dir).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn reads_the_example_set() {
    let set = read_ok(&example_dir());
    assert_eq!(set.name, "index passive torques");
    assert_eq!(set.source, "synthetic (digitus synth), seed 7");
    assert_eq!(set.trials.len(), 3);
    let t = &set.trials[0];
    assert_eq!(t.id, "p-w-30");
    assert_eq!(t.group, "pronated");
    assert_eq!(t.forearm.as_deref(), Some("pronated"));
    assert_eq!(t.condition("wrist_deg"), Some("-30"));
    assert_eq!(t.condition_number("wrist_deg"), Some(-30.0));
    assert_eq!(t.condition("forearm"), Some("pronated"));
    // group defaults to the id; floats keep their text
    assert_eq!(set.trials[2].group, "arms");
    assert_eq!(set.trials[2].forearm, None);
    assert_eq!(set.trials[2].condition("speed_deg_s"), Some("2.5"));
    assert_eq!(set.groups(), vec!["pronated", "arms"]);
    assert_eq!(set.trials_in_group("pronated"), vec![0, 1]);

    assert_eq!(set.channels.len(), 2);
    assert_eq!(set.channels[0].kind, Kind::PassiveTorque);
    assert_eq!(set.channels[0].unit, "N mm");
    assert_eq!(set.channels[0].sd, Some(0.002)); // 2 N mm
    assert_eq!(set.channels[1].sd, Some(0.0005)); // 0.5 mm
    assert_eq!(set.kinds(), vec![Kind::MomentArm, Kind::PassiveTorque]);

    assert_eq!(set.observations.len(), 7);
    assert_eq!(set.of_kind(Kind::PassiveTorque).count(), 5);
    let o = &set.observations[0];
    assert_eq!(o.kind, Kind::PassiveTorque);
    assert_eq!(o.trial, 0);
    assert_eq!(o.muscle, None);
    assert_eq!(o.coordinate.as_deref(), Some("mcp2_flex"));
    assert_eq!(o.value, -0.25); // -250 N mm
    assert_eq!(o.sd, Some(0.002));
    assert_eq!(o.q("wrist_flex"), Some((-30f64).to_radians()));
    assert_eq!(o.q("mcp2_flex"), Some(0.0));
    assert_eq!((o.file.as_str(), o.line), ("torques.csv", 3));
    // a row in N m with its own sd [N m]
    let o = &set.observations[3];
    assert_eq!((o.value, o.sd, o.trial), (-0.31, Some(0.004), 1));
    // an empty q cell: that coordinate at the model default (absent); the
    // blank line before it is skipped but counted
    let o = &set.observations[4];
    assert_eq!(
        o.posture,
        vec![("wrist_flex".to_string(), 30f64.to_radians())]
    );
    assert_eq!(o.line, 8);
    // moment arms from a file without a kind column
    let o = &set.observations[5];
    assert_eq!(o.kind, Kind::MomentArm);
    assert_eq!(o.muscle.as_deref(), Some("FDP2"));
    assert_eq!(o.value, 0.0125); // 12.5 mm
    assert_eq!(set.group_of(o), Some("arms"));
    assert_eq!(set.channel_of(o), Some(&set.channels[1]));
}

#[test]
fn masked_rows_are_kept_and_flagged() {
    let set = read_ok(&example_dir());
    let masked: Vec<&Observation> = set.observations.iter().filter(|o| o.masked).collect();
    assert_eq!(masked.len(), 1);
    assert_eq!(masked[0].value, 0.04);
    assert_eq!(masked[0].line, 5);
    assert_eq!(set.unmasked().count(), 6);
    // mask = 0 and an empty mask cell are not masked
    assert!(!set.observations[4].masked);
    assert!(!set.observations[0].masked);
}

fn write_files(dir: &Path, files: &[(&str, &str)]) {
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
}

#[test]
fn units_convert_to_si_on_reading() {
    let dir = scratch("units");
    write_files(
        &dir,
        &[
            (
                MANIFEST,
                r#"[set]
name = "units"
[[trial]]
id = "t"
[[channel]]
kind = "moment_arm"
file = "a.csv"
unit = "mm"
[[channel]]
kind = "passive_torque"
file = "a.csv"
unit = "N mm"
[[channel]]
kind = "joint_angle"
file = "a.csv"
unit = "deg"
sd = 1.5
"#,
            ),
            (
                "a.csv",
                "kind,trial,muscle,coordinate,value,unit,sd,time,q.mcp2_flex,q.pip2_flex[rad]\n\
                 moment_arm,t,FDS2,mcp2_flex,12.5,,,,30,0.5\n\
                 moment_arm,t,FDS2,mcp2_flex,0.0125,m,0.25,,,\n\
                 passive_torque,t,,mcp2_flex,250,,5,,,\n\
                 passive_torque,t,,mcp2_flex,0.25,Nm,,,,\n\
                 joint_angle,t,,mcp2_flex,30,,,0.5,,\n\
                 joint_angle,t,,mcp2_flex,0.5235987755982988,rad,,1,,\n",
            ),
        ],
    );
    let set = read_ok(&dir);
    let v: Vec<f64> = set.observations.iter().map(|o| o.value).collect();
    assert_eq!(
        v,
        vec![
            0.0125,
            0.0125,
            0.25,
            0.25,
            0.5235987755982988,
            0.5235987755982988
        ]
    );
    let o = &set.observations;
    assert_eq!(o[0].q("mcp2_flex"), Some(0.5235987755982988)); // 30 deg
    assert_eq!(o[0].q("pip2_flex"), Some(0.5)); // [rad] column
    assert_eq!(o[0].sd, None); // no channel sd: to be estimated
    assert_eq!(o[1].sd, Some(0.25)); // the row's sd is in the row's unit (m)
    assert_eq!(o[2].sd, Some(0.005)); // 5 N mm
    assert_eq!(o[4].sd, Some(1.5f64.to_radians())); // the channel's, 1.5 deg
    assert_eq!(o[4].time, Some(0.5));
    assert_eq!(set.channels[2].sd, Some(1.5f64.to_radians()));
}

/// A set with awkward content: values that do not round-trip through mm or
/// degrees, names with commas and quotes, two kinds in one file, times,
/// masks, per-row sds and postures with different coordinates.
fn awkward_set() -> MeasurementSet {
    let trials = vec![
        Trial {
            id: "w-30, pronated".into(),
            group: "g \"one\"".into(),
            forearm: Some("pronated".into()),
            conditions: [
                ("wrist_deg".to_string(), "-30".to_string()),
                ("odd key".to_string(), "line\nbreak \\ \"q\"".to_string()),
            ]
            .into(),
            motion: None,
        },
        Trial {
            id: "t2".into(),
            group: "t2".into(),
            forearm: None,
            conditions: Default::default(),
            motion: None,
        },
    ];
    let channels = vec![
        Channel {
            kind: Kind::MomentArm,
            file: "arms.csv".into(),
            unit: "mm".into(),
            sd: Some(0.000_123_456_789_012_345_67),
        },
        Channel {
            kind: Kind::TendonExcursion,
            file: "arms.csv".into(),
            unit: "cm".into(),
            sd: None,
        },
        Channel {
            kind: Kind::JointAngle,
            file: "sub/angles.csv".into(),
            unit: "deg".into(),
            sd: Some(0.01),
        },
        Channel {
            kind: Kind::FingertipForce,
            file: "force.csv".into(),
            unit: "N".into(),
            sd: None,
        },
    ];
    let mut observations = Vec::new();
    let mut x = 0.271_828_f64;
    let mut next = || {
        x = (x * 7919.0 + 0.1234).fract();
        x
    };
    for i in 0..40 {
        let ch = &channels[i % channels.len()];
        let value = match ch.kind {
            Kind::JointAngle => next() * 2.0 - 0.5,
            Kind::FingertipForce => next() * 10.0,
            _ => next() * 0.02 - 0.005,
        };
        let mut posture = vec![("mcp2_flex".to_string(), next() * 1.5)];
        if i % 3 == 0 {
            posture.insert(0, ("wrist_flex".to_string(), next() - 0.5));
        }
        if i % 5 == 0 {
            posture.push(("pip2_flex".to_string(), (10.0 * i as f64).to_radians()));
        }
        observations.push(Observation {
            kind: ch.kind,
            trial: i % 2,
            muscle: ch.kind.needs_muscle().then(|| "FDP2, \"deep\"".to_string()),
            coordinate: Some("mcp2_flex".into()),
            value,
            sd: if i % 7 == 0 {
                Some(next() * 1e-3 + 1e-9)
            } else {
                ch.sd
            },
            time: (ch.kind == Kind::JointAngle).then_some(i as f64 * 0.01),
            posture,
            masked: i % 6 == 1,
            file: ch.file.clone(),
            line: 0,
        });
    }
    // observations come back file by file
    let files = ["arms.csv", "sub/angles.csv", "force.csv"];
    observations.sort_by_key(|o| files.iter().position(|f| *f == o.file));
    MeasurementSet {
        name: "awkward".into(),
        description: "values that do not round-trip in mm or deg,\nnames with commas".into(),
        source: "test".into(),
        dir: PathBuf::new(),
        trials,
        channels,
        observations,
    }
}

#[test]
fn write_then_read_gives_the_same_data() {
    let set = awkward_set();
    set.validate().unwrap_or_else(|e| panic!("{e}"));
    let dir = scratch("round-trip");
    measure::write(&set, &dir).unwrap_or_else(|e| panic!("{e}"));
    let back = read_ok(&dir);
    assert!(set.same_data(&back), "{set:#?}\n{back:#?}");
    // bit for bit
    for (a, b) in set.observations.iter().zip(&back.observations) {
        assert_eq!(a.value.to_bits(), b.value.to_bits());
        assert!(b.line > 0);
    }
    // writing what was read gives the same files again, and the same set
    // including lines
    let dir2 = scratch("round-trip-2");
    measure::write(&back, &dir2).unwrap();
    for f in [MANIFEST, "arms.csv", "sub/angles.csv", "force.csv"] {
        assert_eq!(
            std::fs::read_to_string(dir.join(f)).unwrap(),
            std::fs::read_to_string(dir2.join(f)).unwrap(),
            "{f}"
        );
    }
    let mut again = read_ok(&dir2);
    again.dir = back.dir.clone();
    assert_eq!(again, back);
    // no temporary files left behind
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn the_example_round_trips_and_stays_readable() {
    let set = read_ok(&example_dir());
    let dir = scratch("example-round-trip");
    measure::write(&set, &dir).unwrap();
    let back = read_ok(&dir);
    assert!(set.same_data(&back));
    // values stay in the channel's unit where they round-trip exactly
    let torques = std::fs::read_to_string(dir.join("torques.csv")).unwrap();
    assert!(
        torques.contains("passive_torque,p-w-30,,mcp2_flex,-250,N mm,"),
        "{torques}"
    );
    assert!(torques.contains(",-30,0\n"), "{torques}");
    let manifest = std::fs::read_to_string(dir.join(MANIFEST)).unwrap();
    assert!(manifest.contains("sd = 2.0\n"), "{manifest}");
}

#[test]
fn write_rejects_an_invalid_set() {
    let mut set = awkward_set();
    set.observations[3].value = f64::NAN;
    let e = measure::write(&set, &scratch("invalid")).unwrap_err();
    assert_eq!(e.fault(), Some(Fault::NonFinite), "{e}");
    let mut set = awkward_set();
    set.observations[0].trial = 9;
    assert_eq!(
        set.validate().unwrap_err().fault(),
        Some(Fault::UnknownTrial)
    );
    let mut set = awkward_set();
    set.trials[1].id = set.trials[0].id.clone();
    assert_eq!(
        set.validate().unwrap_err().fault(),
        Some(Fault::DuplicateTrial)
    );
    let mut set = awkward_set();
    set.observations[0].file = "elsewhere.csv".into();
    assert_eq!(
        set.validate().unwrap_err().fault(),
        Some(Fault::UnknownChannel)
    );
    let mut set = awkward_set();
    set.channels[0].file = "../outside.csv".into();
    assert_eq!(set.validate().unwrap_err().fault(), Some(Fault::BadValue));
    let mut set = awkward_set();
    set.observations.clear();
    assert_eq!(set.validate().unwrap_err().fault(), Some(Fault::Empty));
}

// ---------------------------------------------------------------------------
// Errors: each names the file and the line
// ---------------------------------------------------------------------------

const MANIFEST_OK: &str = r#"[set]
name = "errors"

[[trial]]
id = "t1"

[[trial]]
id = "t2"
forearm = "supinated"

[[channel]]
kind = "passive_torque"
file = "torques.csv"
unit = "N m"
sd = 0.002
"#;

const TORQUES_OK: &str = "# comment\n\
kind,trial,muscle,coordinate,value,unit,mask,q.mcp2_flex\n\
passive_torque,t1,,mcp2_flex,-0.1,,,0\n\
passive_torque,t2,,mcp2_flex,0.2,N mm,1,30\n";

/// Read a set made of `manifest` and `torques.csv`; expect an error.
fn read_err(name: &str, manifest: &str, torques: &str) -> MeasureError {
    let dir = scratch(name);
    write_files(&dir, &[(MANIFEST, manifest), ("torques.csv", torques)]);
    match measure::read(&dir) {
        Ok(set) => panic!("{name}: read succeeded: {set:?}"),
        Err(e) => e,
    }
}

/// A torques.csv whose row `row` (0-based among the data rows; the file's
/// line `row + 3`) is replaced.
fn torques_with(row: usize, text: &str) -> String {
    let mut lines: Vec<&str> = TORQUES_OK.lines().collect();
    lines[row + 2] = text;
    lines.join("\n") + "\n"
}

fn check(e: &MeasureError, fault: Fault, file: &str, line: Option<usize>, words: &str) {
    let msg = e.to_string();
    assert_eq!(e.fault(), Some(fault), "{msg}");
    let at = e.at().unwrap();
    assert!(at.file.ends_with(file), "{msg}");
    assert_eq!(at.line, line, "{msg}");
    let place = match line {
        Some(l) => format!("{file}:{l}: "),
        None => format!("{file}: "),
    };
    assert!(msg.contains(&place), "'{msg}' lacks '{place}'");
    assert!(msg.contains(words), "'{msg}' lacks '{words}'");
}

#[test]
fn the_error_free_base_reads() {
    let dir = scratch("base");
    write_files(
        &dir,
        &[(MANIFEST, MANIFEST_OK), ("torques.csv", TORQUES_OK)],
    );
    let set = read_ok(&dir);
    assert_eq!(set.observations.len(), 2);
    assert_eq!(set.observations[1].value, 0.0002);
    assert!(set.observations[1].masked);
}

#[test]
fn unknown_trial_id() {
    let e = read_err(
        "unknown-trial",
        MANIFEST_OK,
        &torques_with(1, "passive_torque,t3,,mcp2_flex,0.2,,,"),
    );
    check(
        &e,
        Fault::UnknownTrial,
        "torques.csv",
        Some(4),
        "unknown trial 't3'",
    );
    assert!(e.to_string().contains("column 'trial'"), "{e}");
    assert!(e.to_string().contains("t1, t2"), "{e}");
}

#[test]
fn unknown_kind() {
    let e = read_err(
        "unknown-kind-row",
        MANIFEST_OK,
        &torques_with(0, "torque,t1,,mcp2_flex,0.2,,,"),
    );
    check(
        &e,
        Fault::UnknownKind,
        "torques.csv",
        Some(3),
        "unknown kind 'torque'",
    );
    assert!(e.to_string().contains("passive_torque"), "{e}");
    let e = read_err(
        "unknown-kind-manifest",
        &MANIFEST_OK.replace("kind = \"passive_torque\"", "kind = \"torque\""),
        TORQUES_OK,
    );
    check(
        &e,
        Fault::UnknownKind,
        MANIFEST,
        Some(12),
        "unknown kind 'torque'",
    );
    // a valid kind without a channel for this file
    let e = read_err(
        "unknown-channel",
        MANIFEST_OK,
        &torques_with(0, "joint_torque,t1,,mcp2_flex,0.2,,,"),
    );
    check(
        &e,
        Fault::UnknownChannel,
        "torques.csv",
        Some(3),
        "joint_torque",
    );
}

#[test]
fn bad_numbers() {
    let e = read_err(
        "bad-number",
        MANIFEST_OK,
        &torques_with(1, "passive_torque,t2,,mcp2_flex,0.2x,,,"),
    );
    check(
        &e,
        Fault::BadNumber,
        "torques.csv",
        Some(4),
        "expected a number, found '0.2x'",
    );
    assert!(e.to_string().contains("column 'value'"), "{e}");
    let e = read_err(
        "bad-number-q",
        MANIFEST_OK,
        &torques_with(0, "passive_torque,t1,,mcp2_flex,0.2,,,thirty"),
    );
    check(
        &e,
        Fault::BadNumber,
        "torques.csv",
        Some(3),
        "column 'q.mcp2_flex'",
    );
    let e = read_err(
        "bad-number-manifest",
        &MANIFEST_OK.replace("sd = 0.002", "sd = \"small\""),
        TORQUES_OK,
    );
    check(&e, Fault::Syntax, MANIFEST, Some(15), "");
}

#[test]
fn non_finite_values() {
    for (i, cell) in ["NaN", "inf", "-infinity"].iter().enumerate() {
        let e = read_err(
            &format!("non-finite-{i}"),
            MANIFEST_OK,
            &torques_with(1, &format!("passive_torque,t2,,mcp2_flex,{cell},,,")),
        );
        check(
            &e,
            Fault::NonFinite,
            "torques.csv",
            Some(4),
            "not a finite number",
        );
    }
    let e = read_err(
        "non-finite-q",
        MANIFEST_OK,
        &torques_with(0, "passive_torque,t1,,mcp2_flex,0.1,,,nan"),
    );
    check(
        &e,
        Fault::NonFinite,
        "torques.csv",
        Some(3),
        "column 'q.mcp2_flex'",
    );
    let e = read_err(
        "non-finite-sd",
        &MANIFEST_OK.replace("sd = 0.002", "sd = nan"),
        TORQUES_OK,
    );
    check(&e, Fault::NonFinite, MANIFEST, Some(15), "not finite");
}

#[test]
fn missing_required_column() {
    let csv = TORQUES_OK.replace(",value,", ",val,");
    let e = read_err("missing-column", MANIFEST_OK, &csv);
    check(
        &e,
        Fault::UnknownColumn,
        "torques.csv",
        Some(2),
        "unknown column 'val'",
    );
    let csv = "kind,trial,coordinate,unit\npassive_torque,t1,mcp2_flex,N m\n";
    let e = read_err("missing-column-2", MANIFEST_OK, csv);
    check(
        &e,
        Fault::MissingColumn,
        "torques.csv",
        Some(1),
        "missing required column 'value'",
    );
    // a file with two kinds needs the kind column
    let manifest = format!(
        "{MANIFEST_OK}\n[[channel]]\nkind = \"joint_torque\"\nfile = \"torques.csv\"\nunit = \"N m\"\n"
    );
    let csv = "trial,coordinate,value\nt1,mcp2_flex,0.1\n";
    let e = read_err("missing-kind-column", &manifest, csv);
    check(&e, Fault::MissingColumn, "torques.csv", Some(1), "'kind'");
    // a moment arm needs a muscle
    let manifest = MANIFEST_OK
        .replace("passive_torque", "moment_arm")
        .replace("N m", "mm");
    let csv = "kind,trial,muscle,coordinate,value\nmoment_arm,t1,,mcp2_flex,10\n";
    let e = read_err("missing-muscle", &manifest, csv);
    check(
        &e,
        Fault::MissingValue,
        "torques.csv",
        Some(2),
        "needs a muscle",
    );
}

#[test]
fn unit_mismatch() {
    let e = read_err(
        "unit-row",
        MANIFEST_OK,
        &torques_with(1, "passive_torque,t2,,mcp2_flex,0.2,deg,,"),
    );
    check(
        &e,
        Fault::UnitMismatch,
        "torques.csv",
        Some(4),
        "unit 'deg' does not fit passive_torque",
    );
    assert!(e.to_string().contains("N m, N mm"), "{e}");
    let e = read_err(
        "unit-manifest",
        &MANIFEST_OK.replace("unit = \"N m\"", "unit = \"mm\""),
        TORQUES_OK,
    );
    check(
        &e,
        Fault::UnitMismatch,
        MANIFEST,
        Some(14),
        "unit 'mm' does not fit",
    );
    assert!(e.to_string().contains(":14: key 'unit': "), "{e}");
}

#[test]
fn duplicate_trial_id() {
    let manifest = MANIFEST_OK.replace("id = \"t2\"", "id = \"t1\"");
    let e = read_err("duplicate-trial", &manifest, TORQUES_OK);
    check(
        &e,
        Fault::DuplicateTrial,
        MANIFEST,
        Some(8),
        "duplicate trial id 't1' (first declared at line 5)",
    );
}

#[test]
fn empty_sets() {
    let header_only = "# nothing measured yet\nkind,trial,coordinate,value\n";
    let e = read_err("empty-csv", MANIFEST_OK, header_only);
    check(&e, Fault::Empty, "torques.csv", Some(2), "no observations");
    let e = read_err("empty-file", MANIFEST_OK, "");
    check(&e, Fault::Empty, "torques.csv", None, "no header");
    let e = read_err(
        "no-trials",
        "[set]\nname = \"x\"\n[[channel]]\nkind = \"joint_angle\"\nfile = \"torques.csv\"\nunit = \"deg\"\n",
        TORQUES_OK,
    );
    check(&e, Fault::Empty, MANIFEST, None, "no [[trial]]");
    let e = read_err(
        "no-channels",
        "[set]\nname = \"x\"\n[[trial]]\nid = \"a\"\n",
        "",
    );
    check(&e, Fault::Empty, MANIFEST, None, "no [[channel]]");
}

#[test]
fn malformed_csv_and_manifest() {
    let cases: [(&str, String, Fault, usize, &str); 6] = [
        (
            "cells",
            torques_with(0, "passive_torque,t1,,mcp2_flex,0.1"),
            Fault::Syntax,
            3,
            "5 cells, but the header (line 2) has 8 columns",
        ),
        (
            "quote",
            torques_with(1, "passive_torque,t2,\"FDP,mcp2_flex,0.1,,,"),
            Fault::Syntax,
            4,
            "not closed",
        ),
        (
            "stray-quote",
            torques_with(1, "passive_torque,t2,FD\"P,mcp2_flex,0.1,,,"),
            Fault::Syntax,
            4,
            "quote inside an unquoted cell",
        ),
        (
            "mask",
            torques_with(1, "passive_torque,t2,,mcp2_flex,0.1,,bad,"),
            Fault::BadValue,
            4,
            "column 'mask'",
        ),
        (
            "sd",
            "kind,trial,coordinate,value,sd\npassive_torque,t1,mcp2_flex,0.1,-1\n".into(),
            Fault::BadValue,
            2,
            "not positive",
        ),
        (
            "duplicate-column",
            "kind,trial,coordinate,value,q.a,q.a[rad]\n".into(),
            Fault::DuplicateColumn,
            1,
            "column 'q.a[rad]' repeats a column",
        ),
    ];
    for (name, csv, fault, line, words) in cases {
        let e = read_err(name, MANIFEST_OK, &csv);
        check(&e, fault, "torques.csv", Some(line), words);
    }
    let manifest_cases: [(&str, String, Fault, usize, &str); 5] = [
        (
            "unknown-key",
            MANIFEST_OK.replace("sd = 0.002", "sdd = 0.002"),
            Fault::UnknownKey,
            15,
            "unknown field `sdd`",
        ),
        (
            "toml-syntax",
            MANIFEST_OK.replace("id = \"t2\"", "id = t2"),
            Fault::Syntax,
            8,
            "",
        ),
        (
            "forearm",
            MANIFEST_OK.replace("supinated", "upside-down"),
            Fault::BadValue,
            9,
            "expected one of pronated, supinated, neutral",
        ),
        (
            "duplicate-channel",
            format!(
                "{MANIFEST_OK}\n[[channel]]\nkind = \"passive_torque\"\nfile = \"torques.csv\"\nunit = \"N mm\"\n"
            ),
            Fault::DuplicateChannel,
            18,
            "second channel of kind passive_torque",
        ),
        (
            "sto",
            MANIFEST_OK.replace("torques.csv", "angles.sto"),
            Fault::BadValue,
            13,
            "a .sto/.mot channel holds joint angles",
        ),
    ];
    for (name, manifest, fault, line, words) in manifest_cases {
        let e = read_err(name, &manifest, TORQUES_OK);
        check(&e, fault, MANIFEST, Some(line), words);
    }
}

#[test]
fn missing_files_are_io_errors_naming_the_path() {
    let dir = scratch("missing");
    let e = measure::read(&dir).unwrap_err();
    assert!(matches!(e, MeasureError::Io { .. }));
    assert!(e.to_string().contains(MANIFEST), "{e}");
    write_files(&dir, &[(MANIFEST, MANIFEST_OK)]);
    let e = measure::read(&dir).unwrap_err();
    assert!(e.to_string().contains("torques.csv"), "{e}");
}

fn tenodesis_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tenodesis")
}

/// A time-series trial: its .sto motion (inDegrees=yes) gives one
/// joint-angle observation per sample and free coordinate, in radians,
/// with its time and the prescribed wrist angle at that time as posture.
#[test]
fn reads_a_time_series_trial() {
    let set = read_ok(&tenodesis_dir());
    let m = set.trials[0].motion.as_ref().unwrap();
    assert_eq!(m.prescribed, ["wrist_flex"]);
    assert_eq!(m.free, ["mcp2_flex", "pip2_flex", "dip2_flex"]);
    assert_eq!(set.observations.len(), 15);
    let pip: Vec<&Observation> = set
        .observations
        .iter()
        .filter(|o| o.coordinate.as_deref() == Some("pip2_flex"))
        .collect();
    assert_eq!(pip.len(), 5);
    let o = pip[3];
    assert_eq!(o.kind, Kind::JointAngle);
    assert_eq!(o.time, Some(0.75));
    assert!((o.value - 36f64.to_radians()).abs() < 1e-15);
    assert!((o.sd.unwrap() - 1.5f64.to_radians()).abs() < 1e-15);
    assert_eq!(o.posture.len(), 1);
    assert_eq!(o.posture[0].0, "wrist_flex");
    assert!((o.posture[0].1 - (-20f64).to_radians()).abs() < 1e-15);
    assert_eq!(o.line, 11, "the sample's line in the file");
    // written and read back: the same trial, samples and values (degrees
    // written as the shortest text: within an ulp of the radians)
    let out = scratch("tenodesis-write");
    measure::write(&set, &out).unwrap_or_else(|e| panic!("{e}"));
    let back = read_ok(&out);
    assert_eq!(back.trials, set.trials);
    assert_eq!(back.observations.len(), set.observations.len());
    for (a, b) in back.observations.iter().zip(&set.observations) {
        assert_eq!((a.time, &a.coordinate), (b.time, &b.coordinate));
        assert!((a.value - b.value).abs() <= 4.0 * f64::EPSILON * b.value.abs().max(1.0));
        assert!((a.posture[0].1 - b.posture[0].1).abs() <= 4.0 * f64::EPSILON);
    }
}

/// Time-series errors name the file and what was expected.
#[test]
fn time_series_errors() {
    let manifest = std::fs::read_to_string(tenodesis_dir().join(MANIFEST)).unwrap();
    let sto = std::fs::read_to_string(tenodesis_dir().join("tenodesis1.sto")).unwrap();
    let run = |name: &str, m: &str, s: &str| -> MeasureError {
        let dir = scratch(name);
        write_files(&dir, &[(MANIFEST, m), ("tenodesis1.sto", s)]);
        measure::read(&dir)
            .err()
            .unwrap_or_else(|| panic!("{name}: read succeeded"))
    };
    // the unit disagrees with the header
    let e = run(
        "ts-unit",
        &manifest.replace("unit = \"deg\"", "unit = \"rad\""),
        &sto,
    );
    check(
        &e,
        Fault::UnitMismatch,
        "tenodesis1.sto",
        None,
        "inDegrees=yes",
    );
    // a free coordinate the file lacks
    let e = run(
        "ts-column",
        &manifest,
        &sto.replace("dip2_flex", "dip3_flex"),
    );
    check(
        &e,
        Fault::MissingColumn,
        "tenodesis1.sto",
        None,
        "no column 'dip2_flex'",
    );
    // a motion without free coordinates
    let m = manifest.replace("free = [\"mcp2_flex\", \"pip2_flex\", \"dip2_flex\"]\n", "");
    let e = run("ts-free", &m, &sto);
    check(&e, Fault::MissingKey, MANIFEST, Some(12), "needs `free`");
    // a .sto channel no trial names as its motion
    let m = manifest.replace("motion = \"tenodesis1.sto\"", "motion = \"other.sto\"");
    let e = run("ts-trial", &m, &sto);
    check(
        &e,
        Fault::BadValue,
        MANIFEST,
        Some(19),
        "no [[trial]] has motion",
    );
    // prescribed and free at once
    let m = manifest.replace(
        "prescribed = [\"wrist_flex\"]",
        "prescribed = [\"pip2_flex\"]",
    );
    let e = run("ts-both", &m, &sto);
    check(
        &e,
        Fault::BadValue,
        MANIFEST,
        Some(12),
        "both prescribed and free",
    );
    // a malformed number in the file: its line
    let e = run(
        "ts-number",
        &manifest,
        &sto.replace("0.5\t0\t20", "0.5\tzero\t20"),
    );
    assert_eq!(e.fault(), Some(Fault::Syntax), "{e}");
    assert!(e.to_string().contains("tenodesis1.sto:10"), "{e}");
}
