//! Reading and writing OpenSim Storage, .trc and CSV files: exact round
//! trips, real header styles, separators, units, errors that name the line,
//! and garbled input that must never panic.

use digitus_motion::{
    Format, MotionError, ReadOptions, Table, coordinates_si, read_csv, read_csv_with, read_file,
    read_storage, read_storage_with, read_trc, split_unit, write_csv, write_storage, write_trc,
};
use std::f64::consts::PI;
use std::path::Path;

type R = Result<(), Box<dyn std::error::Error>>;

const NAN_OK: ReadOptions = ReadOptions { allow_nan: true };

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Values whose decimal form is hard to get exactly right.
const AWKWARD: [f64; 12] = [
    0.1,
    -0.0,
    5e-324,
    f64::MIN_POSITIVE,
    f64::MAX,
    -f64::MAX,
    1.0 / 3.0,
    1e16,
    123456789012345680.0,
    PI,
    -2.5e-7,
    0.30000000000000004,
];

/// A small deterministic generator (xorshift64*), so the tests need no
/// dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Any finite f64, from random bits.
    fn finite(&mut self) -> f64 {
        loop {
            let x = f64::from_bits(self.next());
            if x.is_finite() {
                return x;
            }
        }
    }
}

fn awkward_table(labels: &[&str], with_nan: bool) -> Result<Table, MotionError> {
    let n = labels.len();
    let mut rows = Vec::new();
    let mut time = Vec::new();
    let mut t = -1.0 / 3.0;
    for i in 0..AWKWARD.len() {
        time.push(t);
        t += 0.1 + f64::EPSILON * i as f64;
        rows.push(
            (0..n)
                .map(|j| {
                    if with_nan && (i + j) % 5 == 0 {
                        f64::NAN
                    } else {
                        AWKWARD[(i + j) % AWKWARD.len()]
                    }
                })
                .collect(),
        );
    }
    Table::new(strings(labels), Some(time), rows)
}

fn assert_bitwise(a: &Table, b: &Table) {
    assert_eq!(a.labels(), b.labels());
    assert_eq!(a.n_rows(), b.n_rows());
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(a.time().map(bits), b.time().map(bits));
    assert_eq!(bits(a.values()), bits(b.values()));
}

// ---------------------------------------------------------------- round trips

#[test]
fn storage_round_trip_is_exact() -> R {
    let mut t = awkward_table(&["mcp2_flex", "pip2 flex", "/jointset/mcp2/value"], true)?
        .with_units(vec![Some("deg".into()), None, Some("N·m".into())])?;
    t.meta.name = Some("Coordinates".into());
    t.meta.in_degrees = Some(true);
    t.meta.units = Some("S.I.".into());
    t.meta.header = vec![
        ("DataType".into(), "double".into()),
        ("OpenSimVersion".into(), "4.5".into()),
        ("note".into(), "a=b\twith tab".into()),
        ("empty".into(), String::new()),
    ];
    t.meta.comments = vec!["Units are S.I. units (second, meters, Newtons, ...)".into()];
    let text = write_storage(&t)?;
    assert!(text.starts_with("Coordinates\nversion=1\nnRows=12\nnColumns=4\ninDegrees=yes\n"));
    assert!(text.contains("\nendheader\ntime\tmcp2_flex\tpip2 flex\t/jointset/mcp2/value\n"));
    let back = read_storage_with(&text, None, &NAN_OK)?;
    assert_eq!(back, t);
    assert_bitwise(&back, &t);

    // a plain table, no metadata, no units, no NaN
    let plain = awkward_table(&["a", "b"], false)?;
    assert_eq!(read_storage(&write_storage(&plain)?, None)?, plain);
    Ok(())
}

#[test]
fn trc_round_trip_is_exact() -> R {
    let labels = [
        "RMC2_x", "RMC2_y", "RMC2_z", "R FT2_x", "R FT2_y", "R FT2_z",
    ];
    let mut t = awkward_table(&labels, true)?;
    t.meta.name = Some("pinch.trc".into());
    t.meta.units = Some("m".into());
    t.meta.header = [
        ("DataRate", "100"),
        ("CameraRate", "100.00"),
        ("OrigDataRate", "100"),
        ("OrigDataStartFrame", "1"),
        ("OrigNumFrames", "12"),
        ("Subject", "S07"),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let t = t.with_units(vec![Some("m".into()); 6])?;
    let text = write_trc(&t)?;
    assert!(text.starts_with("PathFileType\t4\t(X/Y/Z)\tpinch.trc\n"));
    assert!(text.contains("\nFrame#\tTime\tRMC2\t\t\tR FT2\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"));
    let back = read_trc(&text, None)?;
    assert_eq!(back, t);
    assert_bitwise(&back, &t);

    // without header entries they are derived; the numbers still round-trip
    let bare = awkward_table(&labels[..3], false)?;
    let back = read_trc(&write_trc(&bare)?, None)?;
    assert_bitwise(&back, &bare);
    assert_eq!(back.meta.get("OrigNumFrames"), Some("12"));
    assert_eq!(back.meta.units.as_deref(), Some("m"));
    Ok(())
}

#[test]
fn csv_round_trip_is_exact() -> R {
    let labels = [
        "mcp2_flex",
        "fdp2 force",
        "a,b \"q\"",
        "x_m",
        "#hash",
        "force[0]",
        "speed",
    ];
    let t = awkward_table(&labels, true)?.with_units(vec![
        Some("deg".into()),
        Some("N".into()),
        None,
        None,
        Some("rad".into()),
        None,
        Some("m/s".into()),
    ])?;
    let text = write_csv(&t)?;
    let header = text.lines().next().unwrap_or_default();
    assert_eq!(
        header,
        "time_s,mcp2_flex_deg,fdp2 force_N,\"a,b \"\"q\"\"\",x_m [],\"#hash_rad\",force[0] [],speed [m/s]"
    );
    assert!(
        !text.contains('#') || !text.starts_with('#'),
        "no metadata, no # lines"
    );
    let back = read_csv_with(&text, None, &NAN_OK)?;
    assert_eq!(back, t);

    // metadata on # lines, no time column
    let mut u = Table::from_columns(strings(&["a"]), None, vec![AWKWARD.to_vec()])?;
    u.meta.name = Some("Trial 3".into());
    u.meta.in_degrees = Some(false);
    u.meta.header = vec![("subject".into(), "S07".into())];
    u.meta.comments = vec!["free text".into()];
    let text = write_csv(&u)?;
    assert!(text.starts_with("# Trial 3\n# nRows=12\n# nColumns=1\n# inDegrees=no\n"));
    assert_eq!(read_csv(&text, None)?, u);
    Ok(())
}

#[test]
fn random_tables_round_trip_in_every_format() -> R {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for case in 0..40 {
        let markers = 1 + rng.below(3);
        let labels: Vec<String> = (0..markers)
            .flat_map(|m| ["_x", "_y", "_z"].map(|a| format!("M{m}{a}")))
            .collect();
        let rows = rng.below(6);
        let mut time = Vec::with_capacity(rows);
        let mut t = rng.finite().clamp(-1e6, 1e6);
        for _ in 0..rows {
            time.push(t);
            t = t + t.abs().max(1e-300) * 1e-12 + f64::from_bits(rng.next() >> 12) * 0.0 + 1e-3;
        }
        let data: Vec<Vec<f64>> = (0..rows)
            .map(|_| {
                (0..labels.len())
                    .map(|_| {
                        if rng.below(10) == 0 {
                            f64::NAN
                        } else {
                            rng.finite()
                        }
                    })
                    .collect()
            })
            .collect();
        let table = Table::new(labels, Some(time), data)?;
        for format in [Format::Storage, Format::Trc, Format::Csv] {
            let text = format.write(&table)?;
            let back = format.read(&text, None, &NAN_OK)?;
            assert_bitwise(&back, &table);
            if format != Format::Trc {
                assert_eq!(back, table, "case {case}, {format:?}");
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------- real header styles

/// The header OpenSim 4's inverse kinematics writes (old style, version=1).
const IK_MOT: &str = "Coordinates
version=1
nRows=3
nColumns=5
inDegrees=yes

Units are S.I. units (second, meters, Newtons, ...)
If the header above contains a line with 'inDegrees', this indicates whether rotational values are in degrees (yes) or radians (no).

endheader
time\twrist_flex\tmcp2_flex\tpip2_flex\tforearm_tx
0.00000000\t -10.00000000\t 45.00000000\t 30.00000000\t 0.01000000
0.01000000\t -9.50000000\t 44.00000000\t 29.50000000\t 0.01100000
0.02000000\t -9.00000000\t 43.00000000\t 29.00000000\t 0.01200000
";

#[test]
fn reads_an_opensim_4_ik_mot() -> R {
    let t = read_storage(IK_MOT, None)?;
    assert_eq!(t.meta.name.as_deref(), Some("Coordinates"));
    assert_eq!(t.meta.in_degrees, Some(true));
    assert_eq!(t.meta.comments.len(), 2);
    assert!(t.meta.comments[1].starts_with("If the header above"));
    assert!(t.meta.header.is_empty());
    assert_eq!(
        t.labels(),
        ["wrist_flex", "mcp2_flex", "pip2_flex", "forearm_tx"]
    );
    assert_eq!(t.time(), Some(&[0.0, 0.01, 0.02][..]));
    assert_eq!(t.column("mcp2_flex"), Some(vec![45.0, 44.0, 43.0]));
    assert_eq!(t.row(1), Some(&[-9.5, 44.0, 29.5, 0.011][..]));
    assert_eq!(t.value(2, 3), Some(0.012));
    Ok(())
}

/// What OpenSim 4's STOFileAdapter writes (new style, version=3).
const STO_V3: &str = "inDegrees=no
DataType=double
version=3
OpenSimVersion=4.5-2024-01-10-34fd6af
endheader
time\t/jointset/mcp2/mcp2_flex/value\t/jointset/mcp2/mcp2_flex/speed\t/forceset/FDP2|activation
0\t0.7853981633974483\t0\t0.01
0.005\t0.78\t-1.1\t0.02
";

#[test]
fn reads_an_opensim_4_version_3_sto() -> R {
    let t = read_storage(STO_V3, None)?;
    assert_eq!(t.meta.name, None);
    assert_eq!(t.meta.in_degrees, Some(false));
    assert_eq!(t.meta.get("DataType"), Some("double"));
    assert_eq!(t.meta.get("opensimversion"), Some("4.5-2024-01-10-34fd6af"));
    assert_eq!(t.meta.header.len(), 2, "version is checked and dropped");
    assert_eq!(t.n_columns(), 3);
    assert_eq!(t.n_rows(), 2);
    assert_eq!(
        t.column("/forceset/FDP2|activation"),
        Some(vec![0.01, 0.02])
    );
    assert_eq!(t.column_index("/jointset/mcp2/mcp2_flex/speed"), Some(1));
    // written back as version=1, read back the same
    assert_eq!(read_storage(&write_storage(&t)?, None)?, t);
    Ok(())
}

/// An old-style .sto as written by hand: space separated, CRLF lines, no
/// inDegrees, Time in capitals.
const HAND_STO: &str = "pinch_forces\r\nversion=1\r\nnRows=2\r\nnColumns=3\r\nendheader\r\n\
    Time   FDP2   FDS2\r\n  0.0   1.5    2.5\r\n  0.1   1.75   2.25\r\n\r\n";

#[test]
fn reads_a_hand_written_version_1_sto() -> R {
    let t = read_storage(HAND_STO, None)?;
    assert_eq!(t.meta.name.as_deref(), Some("pinch_forces"));
    assert_eq!(t.meta.in_degrees, None);
    assert_eq!(t.labels(), ["FDP2", "FDS2"]);
    assert_eq!(t.column("FDS2"), Some(vec![2.5, 2.25]));
    Ok(())
}

#[test]
fn space_and_tab_separated_read_the_same() -> R {
    let head = "t\nversion=1\nnRows=2\nnColumns=3\ninDegrees=no\nendheader\n";
    let tabs = format!("{head}time\ta\tb\n0\t1\t2\n0.5\t3\t4\n");
    let spaces = format!("{head}time a b\n0 1 2\n0.5 3 4\n");
    let mixed = format!("{head}time  \t a\t\tb \n 0 \t1    2\t\n\n0.5\t 3 \t 4\n");
    let a = read_storage(&tabs, None)?;
    assert_eq!(read_storage(&spaces, None)?, a);
    assert_eq!(read_storage(&mixed, None)?, a);
    assert_eq!(a.rows().collect::<Vec<_>>(), [[1.0, 2.0], [3.0, 4.0]]);
    // tab-separated labels may hold spaces
    let spaced = format!("{head}time\tindex tip x\tb\n0\t1\t2\n0.5\t3\t4\n");
    assert_eq!(read_storage(&spaced, None)?.labels(), ["index tip x", "b"]);
    // and so may trc lines split at blanks
    let trc = "PathFileType 4 (X/Y/Z) a.trc\nDataRate CameraRate NumFrames NumMarkers Units\n\
               100 100 1 1 m\nFrame# Time M\n X1 Y1 Z1\n1 0 1 2 3\n";
    assert_eq!(read_trc(trc, None)?.row(0), Some(&[1.0, 2.0, 3.0][..]));
    Ok(())
}

// --------------------------------------------------------------- units, degrees

#[test]
fn in_degrees_applies_to_rotational_coordinates_only() -> R {
    let body = "endheader\ntime\tmcp2_flex\tforearm_tx\n0\t90\t0.25\n0.1\t-45\t0.5\n";
    let yes = read_storage(&format!("m\ninDegrees=yes\n{body}"), None)?;
    let si = coordinates_si(&yes, &["mcp2_flex", "not_in_table"])?;
    assert_eq!(
        si.column("mcp2_flex"),
        Some(vec![90f64.to_radians(), (-45f64).to_radians()])
    );
    assert_eq!(si.column("forearm_tx"), Some(vec![0.25, 0.5]));
    assert_eq!(si.unit("mcp2_flex"), Some("rad"));
    assert_eq!(si.unit("forearm_tx"), None);
    assert_eq!(si.meta.in_degrees, Some(false));

    let no = read_storage(&format!("m\ninDegrees=no\n{body}"), None)?;
    let si = coordinates_si(&no, &["mcp2_flex"])?;
    assert_eq!(si.column("mcp2_flex"), Some(vec![90.0, -45.0]));
    assert_eq!(si.unit("mcp2_flex"), Some("rad"));

    // not stated: left as it is (OpenSim's default is radians)
    let unsaid = read_storage(&format!("m\n{body}"), None)?;
    let si = coordinates_si(&unsaid, &["mcp2_flex"])?;
    assert_eq!(si.column("mcp2_flex"), Some(vec![90.0, -45.0]));
    assert_eq!(si.unit("mcp2_flex"), None);

    for (value, expected) in [("YES", Some(true)), ("No", Some(false))] {
        let t = read_storage(&format!("m\ninDegrees={value}\n{body}"), None)?;
        assert_eq!(t.meta.in_degrees, expected);
    }
    let e = read_storage(&format!("m\nversion=1\ninDegrees=maybe\n{body}"), None);
    assert_eq!(e.err().and_then(|e| e.line()), Some(3));
    Ok(())
}

#[test]
fn csv_units_in_labels() -> R {
    let csv = "Time [s],mcp2_flex_deg,pip2_flex [deg],fdp2 [N],tip_x_mm,tip_v_mm_s,wrist_dev,ip1_flex_rad\n\
               0,90,45,1.5,12.5,1000,0.1,1\n";
    let t = read_csv(csv, None)?;
    assert_eq!(
        t.labels(),
        [
            "mcp2_flex",
            "pip2_flex",
            "fdp2",
            "tip_x",
            "tip_v",
            "wrist_dev",
            "ip1_flex"
        ]
    );
    let units: Vec<Option<&str>> = t.units().iter().map(|u| u.as_deref()).collect();
    assert_eq!(
        units,
        [
            Some("deg"),
            Some("deg"),
            Some("N"),
            Some("mm"),
            Some("mm_s"),
            None,
            Some("rad")
        ]
    );
    assert_eq!(t.time(), Some(&[0.0][..]));
    let si = coordinates_si(&t, &["wrist_dev", "ip1_flex"])?;
    assert_eq!(
        si.row(0),
        Some(&[PI / 2.0, PI / 4.0, 1.5, 0.0125, 1.0, 0.1, 1.0][..])
    );
    let units: Vec<Option<&str>> = si.units().iter().map(|u| u.as_deref()).collect();
    assert_eq!(
        units,
        [
            Some("rad"),
            Some("rad"),
            Some("N"),
            Some("m"),
            Some("m_s"),
            None,
            Some("rad")
        ]
    );
    // a rotational column in metres is an error
    let e = coordinates_si(&t, &["tip_x"]).err();
    assert!(matches!(e, Some(MotionError::Invalid(ref m)) if m.contains("tip_x")));
    assert!(coordinates_si(&t, &["fdp2"]).is_err());

    assert_eq!(split_unit("time"), ("time".into(), None));
    assert_eq!(split_unit("_deg"), ("_deg".into(), None));
    assert_eq!(split_unit("x_DEG"), ("x".into(), Some("DEG".into())));
    assert_eq!(split_unit("a [b] [c]"), ("a [b]".into(), Some("c".into())));
    // no time column
    let t = read_csv("a,b\n1,2\n", None)?;
    assert_eq!(t.time(), None);
    assert_eq!(t.n_rows(), 1);
    Ok(())
}

#[test]
fn trc_in_mm_is_read_in_metres() -> R {
    let trc = "PathFileType\t4\t(X/Y/Z)\tpinch.trc\n\
        DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
        100.00\t100.00\t3\t2\tmm\t100.00\t1\t3\n\
        Frame#\tTime\tRMC2\t\t\tRFT2\t\t\t\n\
        \t\tX1\tY1\tZ1\tX2\tY2\tZ2\t\n\
        \n\
        1\t0.000\t1234.5\t-12.25\t0.0\t100\t200\t300\t\n\
        2\t0.010\t1234.75\t\t\t12.3\t200.5\t301\n\
        3\t0.020\t1235\t-12\t1\t\t\t\t\t\n";
    let t = read_trc(trc, None)?;
    assert_eq!(t.meta.name.as_deref(), Some("pinch.trc"));
    assert_eq!(
        t.meta.units.as_deref(),
        Some("mm"),
        "the file's unit is recorded"
    );
    assert_eq!(t.unit("RMC2_x"), Some("m"));
    assert_eq!(t.meta.get("DataRate"), Some("100.00"));
    assert_eq!(t.meta.header.len(), 5);
    assert_eq!(
        t.labels(),
        ["RMC2_x", "RMC2_y", "RMC2_z", "RFT2_x", "RFT2_y", "RFT2_z"]
    );
    assert_eq!(t.time(), Some(&[0.0, 0.01, 0.02][..]));
    // exactly representable millimetres give the metre literal exactly
    assert_eq!(t.row(0), Some(&[1.2345, -0.01225, 0.0, 0.1, 0.2, 0.3][..]));
    // others are the correctly rounded quotient
    assert_eq!(t.value(1, 3), Some(12.3 / 1000.0));
    // missing markers (empty fields) are NaN
    let r1 = t.row(1).unwrap_or_default();
    assert!(r1[1].is_nan() && r1[2].is_nan() && !r1[3].is_nan());
    let r2 = t.row(2).unwrap_or_default();
    assert!(r2[3..].iter().all(|v| v.is_nan()));
    // cm too
    let cm = trc.replace("\tmm\t", "\tcm\t");
    assert_eq!(read_trc(&cm, None)?.value(0, 0), Some(12.345));
    Ok(())
}

// ---------------------------------------------------------------------- errors

fn line_of<T>(r: Result<T, MotionError>) -> Option<usize> {
    r.err().and_then(|e| e.line())
}

fn err<T: std::fmt::Debug>(r: Result<T, MotionError>) -> MotionError {
    match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e,
    }
}

const STO_HEAD: &str = "name\nversion=1\nnRows=3\nnColumns=3\nendheader\ntime\ta\tb\n";

#[test]
fn storage_errors_name_the_line() {
    let sto = |rows: &str| format!("{STO_HEAD}{rows}");
    let good = "0\t1\t2\n0.1\t1\t2\n0.2\t1\t2\n";
    assert!(read_storage(&sto(good), None).is_ok());

    // nRows: at its header line
    let e = err(read_storage(&sto("0\t1\t2\n0.1\t1\t2\n"), None));
    assert!(matches!(
        e,
        MotionError::Count {
            key: "nRows",
            stated: 3,
            found: 2,
            ..
        }
    ));
    assert_eq!(e.line(), Some(3));
    assert!(e.to_string().contains("lines 7 to 8"), "{e}");
    // nColumns: at its header line
    let text = STO_HEAD.replace("nColumns=3", "nColumns=4") + good;
    let e = err(read_storage(&text, None));
    assert!(matches!(
        e,
        MotionError::Count {
            key: "nColumns",
            stated: 4,
            found: 3,
            ..
        }
    ));
    assert_eq!(e.line(), Some(4));
    // a value that is not a number: line and column
    let e = err(read_storage(
        &sto("0\t1\t2\n0.1\t1\tabc\n0.2\t1\t2\n"),
        None,
    ));
    assert_eq!((e.line(), e.column()), (Some(8), Some(7)));
    assert!(matches!(e, MotionError::Number { field: 3, ref label, .. } if label == "b"));
    assert_eq!(
        e.to_string(),
        "line 8, column 7: field 3 ('b'): expected a number, found 'abc'"
    );
    let e = err(read_storage(
        &sto("0\t1\t2\n0.1\t1\t2\n0.2\tinf\t2\n"),
        None,
    ));
    assert_eq!((e.line(), e.column()), (Some(9), Some(5)));
    assert!(e.to_string().contains("finite"));
    // ragged rows
    let e = err(read_storage(&sto("0\t1\t2\n0.1\t1\n0.2\t1\t2\n"), None));
    assert!(matches!(
        e,
        MotionError::Ragged {
            expected: 3,
            found: 2,
            ..
        }
    ));
    assert_eq!(e.line(), Some(8));
    let e = err(read_storage(
        &sto("0\t1\t2\n0.1\t1\t2\n0.2\t1\t2\t3\n"),
        None,
    ));
    assert_eq!((e.line(), e.column()), (Some(9), Some(9)));
    // time not increasing
    let e = err(read_storage(&sto("0\t1\t2\n0.1\t1\t2\n0.1\t1\t2\n"), None));
    assert!(matches!(
        e,
        MotionError::Time {
            previous_line: 8,
            ..
        }
    ));
    assert_eq!(e.line(), Some(9));
    assert_eq!(
        line_of(read_storage(&sto("0\t1\t2\n-1\t1\t2\n0.2\t1\t2\n"), None)),
        Some(8)
    );
    // NaN: an error unless allowed; never in time
    let nan = sto("0\t1\t2\n0.1\tnan\t2\n0.2\t1\t-nan(ind)\n");
    let e = err(read_storage(&nan, None));
    assert!(matches!(e, MotionError::NotANumber { field: 2, .. }));
    assert_eq!((e.line(), e.column()), (Some(8), Some(5)));
    let t = read_storage_with(&nan, None, &NAN_OK).unwrap_or_else(|e| panic!("{e}"));
    assert!(t.value(1, 0).is_some_and(f64::is_nan) && t.value(2, 1).is_some_and(f64::is_nan));
    let e = err(read_storage_with(
        &sto("0\t1\t2\nnan\t1\t2\n0.2\t1\t2\n"),
        None,
        &NAN_OK,
    ));
    assert_eq!((e.line(), e.column()), (Some(8), Some(1)));

    // header and labels
    assert_eq!(line_of(read_storage("a\nversion=1\n", None)), Some(2)); // no endheader
    assert_eq!(line_of(read_storage("", None)), Some(1));
    assert_eq!(line_of(read_storage("a\nendheader\n\n", None)), Some(3)); // no labels
    let e = err(read_storage("a\nendheader\n\nt\tx\n0\t1\n", None));
    assert_eq!((e.line(), e.column()), (Some(4), Some(1)));
    assert!(e.to_string().contains("'time'"));
    let e = err(read_storage("a\nendheader\ntime\tx\ty\tx\n", None));
    assert_eq!((e.line(), e.column()), (Some(3), Some(10)));
    assert_eq!(
        line_of(read_storage("a\nendheader\ntime\tx\tTime\n", None)),
        Some(3)
    );
    let e = err(read_storage(
        "a\nversion=1\nDataType=Vec3\nendheader\ntime\n",
        None,
    ));
    assert_eq!((e.line(), e.column()), (Some(3), Some(10)));
    assert_eq!(
        line_of(read_storage("a\nnRows=x\nendheader\ntime\n", None)),
        Some(2)
    );
    assert_eq!(
        line_of(read_storage("a\nversion=one\nendheader\ntime\n", None)),
        Some(2)
    );
    assert_eq!(
        line_of(read_storage("a\n=3\nendheader\ntime\n", None)),
        Some(2)
    );
    let e = err(read_storage(
        "a\nnRows=1\nnRows=1\nendheader\ntime\n0\n",
        None,
    ));
    assert_eq!(e.line(), Some(3));
    assert!(e.to_string().contains("line 2"));
    let cu = "a\ncolumnUnits=m\tm\tm\nendheader\ntime\tx\n0\t1\n";
    assert_eq!(line_of(read_storage(cu, None)), Some(2));
}

const TRC_HEAD: &str = "PathFileType\t4\t(X/Y/Z)\tx.trc\n\
    DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n\
    100\t100\t2\t1\tmm\n\
    Frame#\tTime\tM1\t\t\n\
    \t\tX1\tY1\tZ1\n\n";

#[test]
fn trc_errors_name_the_line() {
    let trc = |rows: &str| format!("{TRC_HEAD}{rows}");
    assert!(read_trc(&trc("1\t0\t1\t2\t3\n2\t0.01\t1\t2\t3\n"), None).is_ok());

    let e = err(read_trc(&trc("1\t0\t1\t2\t3\n"), None));
    assert!(matches!(
        e,
        MotionError::Count {
            key: "NumFrames",
            stated: 2,
            found: 1,
            ..
        }
    ));
    assert_eq!(e.line(), Some(3));
    let e = err(read_trc(
        &TRC_HEAD.replace("Time\tM1", "Time\tM1\tM2"),
        None,
    ));
    assert!(matches!(
        e,
        MotionError::Count {
            key: "NumMarkers",
            ..
        }
    ));
    assert_eq!(e.line(), Some(3));
    let e = err(read_trc(&TRC_HEAD.replace("\tmm", "\tin"), None));
    assert_eq!((e.line(), e.column()), (Some(3), Some(13)));
    let e = err(read_trc(&trc("1\t0\t1\t2\t3\n2\t0.01\t1\tx2\t3\n"), None));
    assert_eq!((e.line(), e.column()), (Some(8), Some(10)));
    assert!(matches!(e, MotionError::Number { ref label, .. } if label == "M1_y"));
    let e = err(read_trc(&trc("1\t0\t1\t2\t3\n2\t0.01\t1\t2\n"), None));
    assert!(matches!(
        e,
        MotionError::Ragged {
            expected: 5,
            found: 4,
            ..
        }
    ));
    assert_eq!(e.line(), Some(8));
    assert_eq!(
        line_of(read_trc(&trc("1\t0\t1\t2\t3\n2\t0\t1\t2\t3\n"), None)),
        Some(8)
    );
    assert_eq!(
        line_of(read_trc(&trc("x\t0\t1\t2\t3\n2\t0.1\t1\t2\t3\n"), None)),
        Some(7)
    );
    assert_eq!(
        line_of(read_trc(&trc("1\t\t1\t2\t3\n2\t0.1\t1\t2\t3\n"), None)),
        Some(7)
    );
    // the header, line by line
    for k in 1..=5 {
        let cut: String = TRC_HEAD
            .lines()
            .take(k - 1)
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(
            line_of(read_trc(&cut, None)),
            Some(k),
            "cut before line {k}"
        );
    }
    assert_eq!(
        line_of(read_trc(
            &TRC_HEAD.replace("PathFileType\t4", "PathFileType\t3"),
            None
        )),
        Some(1)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("(X/Y/Z)", "(X/Z/Y)"), None)),
        Some(1)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("\t1\tmm", "\t1\tmm\t7"), None)),
        Some(3)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("\tUnits", "\tUnitz"), None)),
        Some(2)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("Frame#", "Frame"), None)),
        Some(4)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("Z1", "Q1"), None)),
        Some(5)
    );
    assert_eq!(
        line_of(read_trc(&TRC_HEAD.replace("\tZ1", ""), None)),
        Some(5)
    );
}

#[test]
fn csv_errors_name_the_line() {
    let head = "# a trial\n# nRows=2\ntime,a,b\n";
    let csv = |rows: &str| format!("{head}{rows}");
    assert!(read_csv(&csv("0,1,2\n1,1,2\n"), None).is_ok());

    let e = err(read_csv(&csv("0,1,2\n1,1,two\n"), None));
    assert_eq!((e.line(), e.column()), (Some(5), Some(5)));
    let e = err(read_csv(&csv("0,1,2\n1,1\n"), None));
    assert!(matches!(
        e,
        MotionError::Ragged {
            expected: 3,
            found: 2,
            ..
        }
    ));
    assert_eq!(e.line(), Some(5));
    assert_eq!(line_of(read_csv(&csv("0,1,2\n0,1,2\n"), None)), Some(5));
    let e = err(read_csv(&csv("0,1,2\n1,,2\n"), None));
    assert!(matches!(e, MotionError::NotANumber { field: 2, .. }));
    assert_eq!((e.line(), e.column()), (Some(5), Some(3)));
    let t = read_csv_with(&csv("0,1,2\n1,,NaN\n"), None, &NAN_OK).unwrap_or_else(|e| panic!("{e}"));
    assert!(t.row(1).unwrap_or_default().iter().all(|v| v.is_nan()));
    let e = err(read_csv(&csv("0,1,2\n"), None));
    assert!(matches!(e, MotionError::Count { key: "nRows", .. }));
    assert_eq!(e.line(), Some(2));
    assert_eq!(line_of(read_csv("time,\"a,b\n", None)), Some(1));
    assert_eq!(line_of(read_csv("\n\na,b,a\n", None)), Some(3));
    assert_eq!(line_of(read_csv("a,,b\n", None)), Some(1));
    assert_eq!(line_of(read_csv("time [ms],a\n", None)), Some(1));
    assert_eq!(line_of(read_csv("time,a,time_s\n", None)), Some(1));
    assert_eq!(line_of(read_csv("# only a comment\n", None)), Some(2));
    assert_eq!(line_of(read_csv("# columnUnits=m\na\n", None)), Some(1));
}

#[test]
fn read_file_dispatches_and_names_the_path() -> R {
    let dir = std::env::temp_dir().join(format!("digitus-motion-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let result = (|| -> R {
        let mot = dir.join("ik.MOT");
        std::fs::write(&mot, IK_MOT)?;
        assert_eq!(read_file(&mot)?, read_storage(IK_MOT, None)?);
        let trc = dir.join("m.trc");
        std::fs::write(&trc, format!("{TRC_HEAD}1\t0\t1\t2\t3\n"))?;
        let e = err(read_file(&trc));
        assert_eq!((e.file(), e.line()), (Some(trc.as_path()), Some(3)));
        assert!(
            e.to_string()
                .starts_with(&format!("{}:3: NumFrames=2", trc.display()))
        );
        let csv = dir.join("c.csv");
        std::fs::write(&csv, "time,a\n0,x\n")?;
        let e = err(read_file(&csv));
        assert_eq!(
            e.to_string(),
            format!(
                "{}:2:3: field 2 ('a'): expected a number, found 'x'",
                csv.display()
            )
        );
        let e = err(read_file(dir.join("missing.sto")));
        assert!(matches!(e, MotionError::Io { .. }));
        assert!(e.file().is_some_and(|p| p.ends_with("missing.sto")));
        let e = err(read_file(dir.join("model.osim")));
        assert!(matches!(e, MotionError::UnknownFormat { .. }));
        assert_eq!(
            Format::from_path(Path::new("a/b.Sto")),
            Some(Format::Storage)
        );
        assert_eq!(Format::from_path(Path::new("noext")), None);
        Ok(())
    })();
    std::fs::remove_dir_all(&dir)?;
    result
}

#[test]
fn writers_refuse_what_would_not_read_back() -> R {
    let t = awkward_table(&["a"], false)?;
    let bad_meta = |f: &dyn Fn(&mut Table)| {
        let mut u = t.clone();
        f(&mut u);
        (write_storage(&u).is_err(), write_csv(&u).is_err())
    };
    assert_eq!(
        bad_meta(&|u| u.meta.name = Some("a=b".into())),
        (true, true)
    );
    assert_eq!(
        bad_meta(&|u| u.meta.name = Some("two\nlines".into())),
        (true, true)
    );
    assert_eq!(
        bad_meta(&|u| u.meta.comments = vec!["x=1".into()]),
        (true, true)
    );
    assert_eq!(
        bad_meta(&|u| u.meta.comments = vec!["endheader".into()]),
        (true, true)
    );
    assert_eq!(
        bad_meta(&|u| u.meta.header = vec![("nRows".into(), "1".into())]),
        (true, true)
    );
    assert_eq!(
        bad_meta(&|u| u.meta.header = vec![(" k".into(), "1".into())]),
        (true, true)
    );
    let no_time = Table::new(strings(&["a_x", "a_y", "a_z"]), None, vec![])?;
    assert!(write_storage(&no_time).is_err());
    assert!(write_trc(&no_time).is_err());
    assert!(write_trc(&t).is_err(), "not marker triplets");
    let mm =
        awkward_table(&["a_x", "a_y", "a_z"], false)?.with_units(vec![Some("mm".into()); 3])?;
    assert!(write_trc(&mm).is_err());
    // the table itself refuses bad labels, times and values
    assert!(Table::new(strings(&["time"]), None, vec![vec![1.0]]).is_err());
    assert!(Table::new(strings(&["a", "a"]), None, vec![]).is_err());
    assert!(Table::new(strings(&["a\tb"]), None, vec![]).is_err());
    assert!(Table::new(strings(&[" a"]), None, vec![]).is_err());
    assert!(
        Table::new(
            strings(&["a"]),
            Some(vec![0.0, 0.0]),
            vec![vec![1.0], vec![2.0]]
        )
        .is_err()
    );
    assert!(Table::new(strings(&["a"]), Some(vec![0.0]), vec![vec![f64::INFINITY]]).is_err());
    assert!(Table::new(strings(&["a"]), Some(vec![0.0]), vec![vec![1.0, 2.0]]).is_err());
    assert!(t.clone().with_units(vec![Some("[m]".into())]).is_err());
    Ok(())
}

// ------------------------------------------------------------------ robustness

/// Reads `text` in `format`; if it reads, the table must write and read
/// back the same (a fixpoint after one cycle for .trc, whose writer
/// normalises the header).
fn read_write_read(format: Format, text: &str) -> bool {
    let Ok(t1) = format.read(text, None, &NAN_OK) else {
        return false;
    };
    let s1 = match format.write(&t1) {
        Ok(s) => s,
        Err(e) => panic!("{format:?}: read but cannot write: {e}\n{text:?}"),
    };
    let t2 = match format.read(&s1, None, &NAN_OK) {
        Ok(t) => t,
        Err(e) => panic!("{format:?}: cannot read what was written: {e}\n{s1:?}"),
    };
    if format == Format::Trc {
        assert_eq!(
            format.write(&t2).ok().as_deref(),
            Some(s1.as_str()),
            "{text:?}"
        );
    } else {
        assert_eq!(t2, t1, "{text:?}");
    }
    true
}

#[test]
fn garbled_input_never_panics() {
    let trc = format!("{TRC_HEAD}1\t0\t1\t\t3\n2\t0.01\t1\t2\t3\t\n");
    let csv = "# trial\n# inDegrees=yes\n\"time\",\"a,b [deg]\",c_m\n0,1,2\n0.5,,nan\n";
    let samples = [
        (Format::Storage, IK_MOT.to_string()),
        (Format::Storage, STO_V3.to_string()),
        (Format::Storage, HAND_STO.to_string()),
        (Format::Trc, trc),
        (Format::Csv, csv.to_string()),
    ];
    let noise = [
        "\t",
        " ",
        "\n",
        "\r",
        ",",
        "=",
        "\"",
        "#",
        "[",
        "]",
        "x",
        "-",
        ".",
        "e",
        "9",
        "é",
        "nan",
        "",
        "endheader",
        "time",
        "\u{feff}",
        "\0",
    ];
    let formats = [Format::Storage, Format::Trc, Format::Csv];
    let mut rng = Rng(12345);
    for (format, text) in &samples {
        assert!(
            read_write_read(*format, text),
            "{format:?} sample does not read"
        );
        let mut read = 0;
        let mut tried = 0;
        // every truncation, read in every format
        for (cut, _) in text.char_indices() {
            for f in formats {
                let _ = f.read(&text[..cut], None, &ReadOptions::default());
            }
            tried += 1;
            read += usize::from(read_write_read(*format, &text[..cut]));
        }
        // random edits
        let chars: Vec<char> = text.chars().collect();
        for _ in 0..1500 {
            let mut s: String = chars.iter().collect();
            for _ in 0..1 + rng.below(4) {
                let positions: Vec<usize> =
                    s.char_indices().map(|(i, _)| i).chain([s.len()]).collect();
                let at = positions[rng.below(positions.len())];
                let end = positions
                    .iter()
                    .copied()
                    .find(|&p| p > at)
                    .unwrap_or(s.len());
                let piece = noise[rng.below(noise.len())];
                match rng.below(3) {
                    0 => s.replace_range(at..end, piece),
                    1 => s.insert_str(at, piece),
                    _ => s.replace_range(at..end, ""),
                }
            }
            for f in formats {
                let _ = f.read(&s, None, &ReadOptions::default());
            }
            tried += 1;
            read += usize::from(read_write_read(*format, &s));
        }
        // the property above was exercised, and garbage was refused
        assert!(
            read > 50 && read < tried,
            "{format:?}: {read} of {tried} read"
        );
    }
}
