//! Export → import round trips and error handling of digitus-urdf.

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, CouplerSpec, JointSpec, LandmarkSpec, MassProperties,
    MassSpec, SegmentIndex, SegmentSpec, Skeleton, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{DMat, Iso3, Mat3, Real, Vec3, pose, rotation_xyz};
use digitus_urdf::{UrdfError, from_urdf, from_urdf_file, intermediate_link_name, to_urdf};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn axis(motion: AxisMotion, direction: [Real; 3], coordinate: &str) -> AxisSpec {
    AxisSpec {
        motion,
        direction: Vec3::from(direction),
        coordinate: coordinate.into(),
        function: Function::identity(),
    }
}

fn rot(direction: [Real; 3], coordinate: &str) -> AxisSpec {
    axis(AxisMotion::Rotation, direction, coordinate)
}

fn coord(name: &str, motion: AxisMotion, range: [Real; 2]) -> CoordinateSpec {
    CoordinateSpec {
        name: name.into(),
        motion,
        range,
        default: 0.0,
        clamped: true,
        locked: false,
    }
}

fn joint(
    name: &str,
    parent: &str,
    child: &str,
    fp: Iso3,
    fc: Iso3,
    axes: Vec<AxisSpec>,
) -> JointSpec {
    JointSpec {
        name: name.into(),
        parent: parent.into(),
        child: child.into(),
        frame_in_parent: fp,
        frame_in_child: fc,
        axes,
    }
}

fn frustum(length: Real, r0: Real, r1: Real) -> MassSpec {
    MassSpec::Frustum {
        length,
        proximal_radius: r0,
        distal_radius: r1,
        density: 1100.0,
    }
}

/// Explicit mass properties with off-diagonal inertia: a principal inertia
/// rotated into the segment axes.
fn explicit(mass: Real, com: [Real; 3], principal: [Real; 3], angles: [Real; 3]) -> MassSpec {
    let r = rotation_xyz(angles);
    let inertia = r.matrix() * Mat3::from_diagonal(&Vec3::from(principal)) * r.matrix().transpose();
    MassSpec::Explicit(MassProperties {
        mass,
        com: Vec3::from(com),
        inertia,
    })
}

/// A forearm (massless root), a palm on a universal wrist, a finger of three
/// phalanges (revolute MCP, PIP, DIP with a DIP-PIP coupler), a nail welded to
/// the distal phalanx, a slider on a prismatic joint and a thumb metacarpal
/// on a three-axis joint (two rotations and a translation).
fn hand() -> SkeletonSpec {
    use AxisMotion::{Rotation as R, Translation as T};
    let seg = |name: &str, mass: MassSpec| SegmentSpec {
        name: name.into(),
        mass,
    };
    SkeletonSpec {
        segments: vec![
            seg("forearm", MassSpec::None),
            seg(
                "palm",
                explicit(
                    0.4,
                    [0.003, -0.045, 0.002],
                    [4e-4, 2e-4, 3e-4],
                    [0.2, -0.1, 0.4],
                ),
            ),
            seg("proximal", frustum(0.045, 0.01, 0.008)),
            seg("middle", frustum(0.028, 0.008, 0.007)),
            seg("distal", frustum(0.02, 0.007, 0.005)),
            seg(
                "nail",
                explicit(
                    0.002,
                    [0.001, -0.004, 0.0005],
                    [2e-8, 1.5e-8, 1e-8],
                    [-0.3, 0.5, 0.1],
                ),
            ),
            seg(
                "slider",
                MassSpec::Cuboid {
                    length: 0.03,
                    width: 0.02,
                    depth: 0.01,
                    density: 1100.0,
                },
            ),
            seg("thumb_meta", frustum(0.04, 0.011, 0.009)),
        ],
        joints: vec![
            joint(
                "wrist",
                "forearm",
                "palm",
                pose(
                    Vec3::new(0.002, -0.25, 0.001),
                    rotation_xyz([0.1, -0.2, 0.3]),
                ),
                pose(
                    Vec3::new(0.001, 0.002, -0.003),
                    rotation_xyz([0.05, 0.1, -0.07]),
                ),
                vec![
                    rot([0.0, 0.0, 1.0], "wrist_flex"),
                    rot([1.0, 0.0, 0.1], "wrist_dev"),
                ],
            ),
            joint(
                "mcp",
                "palm",
                "proximal",
                pose(
                    Vec3::new(0.01, -0.08, 0.005),
                    rotation_xyz([0.0, 0.15, -0.05]),
                ),
                Iso3::identity(),
                vec![rot([0.1, 0.0, 2.0], "mcp_flex")],
            ),
            joint(
                "pip",
                "proximal",
                "middle",
                pose(Vec3::new(0.0, -0.045, 0.0), rotation_xyz([0.0, 0.0, 0.0])),
                pose(Vec3::new(0.0005, 0.0, 0.0), rotation_xyz([0.0, -0.1, 0.0])),
                vec![rot([0.0, 0.0, 1.0], "pip_flex")],
            ),
            joint(
                "dip",
                "middle",
                "distal",
                pose(Vec3::new(0.0, -0.028, 0.0), rotation_xyz([0.02, 0.0, 0.0])),
                Iso3::identity(),
                vec![rot([0.0, 0.0, 1.0], "dip_flex")],
            ),
            joint(
                "nail_weld",
                "distal",
                "nail",
                pose(
                    Vec3::new(0.003, -0.015, 0.0),
                    rotation_xyz([0.3, 0.2, -0.1]),
                ),
                pose(Vec3::new(0.0, 0.001, 0.0), rotation_xyz([-0.2, 0.0, 0.4])),
                vec![],
            ),
            joint(
                "slide",
                "palm",
                "slider",
                pose(Vec3::new(-0.02, -0.03, 0.01), rotation_xyz([0.0, 0.4, 0.0])),
                Iso3::identity(),
                vec![axis(T, [1.0, 0.2, 0.0], "slide_x")],
            ),
            joint(
                "cmc",
                "palm",
                "thumb_meta",
                pose(Vec3::new(0.02, -0.01, 0.01), rotation_xyz([0.5, -0.3, 0.8])),
                pose(Vec3::new(0.0, 0.002, 0.0), rotation_xyz([0.0, 0.0, 0.2])),
                vec![
                    rot([0.0, 0.0, 1.0], "cmc_flex"),
                    rot([1.0, 0.0, 0.0], "cmc_abd"),
                    axis(T, [0.0, 1.0, 0.0], "cmc_shift"),
                ],
            ),
        ],
        coordinates: vec![
            coord("wrist_flex", R, [-1.2, 1.2]),
            coord("wrist_dev", R, [-0.4, 0.6]),
            coord("mcp_flex", R, [-0.3, 1.6]),
            coord("pip_flex", R, [0.0, 1.9]),
            coord("dip_flex", R, [0.0, 1.5]),
            coord("slide_x", T, [-0.01, 0.02]),
            coord("cmc_flex", R, [-0.5, 0.9]),
            coord("cmc_abd", R, [-0.7, 0.4]),
            coord("cmc_shift", T, [-0.002, 0.003]),
        ],
        couplers: vec![CouplerSpec {
            name: "dip_pip".into(),
            dependent: "dip_flex".into(),
            independent: "pip_flex".into(),
            function: Function::Linear {
                slope: 0.7,
                intercept: 0.05,
            },
        }],
        landmarks: vec![LandmarkSpec {
            name: "fingertip".into(),
            segment: "distal".into(),
            position: Vec3::new(0.0, -0.02, 0.0),
        }],
    }
}

/// `b`'s vector reordered to `a`'s coordinates (matched by name).
fn permutation(a: &Skeleton, b: &Skeleton) -> Vec<usize> {
    a.coordinates()
        .iter()
        .map(|c| {
            b.coordinate(&c.name)
                .map(|i| i.index())
                .unwrap_or(usize::MAX)
        })
        .collect()
}

fn max_abs(v: impl Iterator<Item = Real>) -> Real {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn export_then_import_preserves_kinematics_and_dynamics() {
    let spec = hand();
    let a = Skeleton::new(spec.clone()).unwrap();
    let text = to_urdf(&spec, "hand").unwrap();
    let imported = from_urdf(&text).unwrap();
    let b = Skeleton::new(imported.clone()).unwrap();

    // (d) names, ranges and order
    let names = |s: &SkeletonSpec| {
        s.segments
            .iter()
            .map(|s| s.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&spec), names(&imported), "{text}");
    let coords = |s: &SkeletonSpec| {
        s.coordinates
            .iter()
            .map(|c| (c.name.clone(), c.motion, c.range))
            .collect::<Vec<_>>()
    };
    assert_eq!(coords(&spec), coords(&imported));
    // same tree: every joint keeps its parent, child and axis count
    assert_eq!(spec.joints.len(), imported.joints.len());
    for j in &spec.joints {
        let k = imported.joints.iter().find(|k| k.child == j.child).unwrap();
        assert_eq!(k.parent, j.parent);
        let ca: Vec<_> = j.axes.iter().map(|a| (&a.coordinate, a.motion)).collect();
        let cb: Vec<_> = k.axes.iter().map(|a| (&a.coordinate, a.motion)).collect();
        assert_eq!(ca, cb);
    }
    // welds keep their name; the multi-axis joints are named after their last axis
    assert!(
        imported
            .joints
            .iter()
            .any(|j| j.name == "nail_weld" && j.axes.is_empty())
    );
    assert_eq!(imported.couplers.len(), 1);
    assert_eq!(imported.couplers[0].dependent, "dip_flex");
    assert_eq!(imported.couplers[0].independent, "pip_flex");
    assert_eq!(
        imported.couplers[0].function,
        Function::Linear {
            slope: 0.7,
            intercept: 0.05
        }
    );

    let perm = permutation(&a, &b);
    let n = a.n_coordinates();
    assert_eq!(n, b.n_coordinates());
    let mut rng = ChaCha8Rng::seed_from_u64(20240611);
    for _ in 0..20 {
        let qa: Vec<Real> = a
            .coordinates()
            .iter()
            .map(|c| rng.random_range(c.range[0]..=c.range[1]))
            .collect();
        let qda: Vec<Real> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let qdda: Vec<Real> = (0..n).map(|_| rng.random_range(-20.0..20.0)).collect();
        let g = Vec3::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
        );
        let to_b = |v: &[Real]| {
            let mut out = vec![0.0; n];
            for (i, &p) in perm.iter().enumerate() {
                out[p] = v[i];
            }
            out
        };
        let (qb, qdb, qddb) = (to_b(&qa), to_b(&qda), to_b(&qdda));
        let pa = a.poses(&qa).unwrap();
        let pb = b.poses(&qb).unwrap();

        // (a) centres of mass in the world
        for (i, s) in a.segments().iter().enumerate() {
            let j = b.segment(&s.name).unwrap();
            let ca = a.segment_com(&pa, SegmentIndex(i));
            let cb = b.segment_com(&pb, j);
            assert!((ca - cb).norm() < 1e-12, "{}: {ca:?} vs {cb:?}", s.name);
        }

        // (b) mass matrices
        let ma = a.mass_matrix(&pa);
        let mb = b.mass_matrix(&pb);
        let mb_in_a = DMat::from_fn(n, n, |r, c| mb[(perm[r], perm[c])]);
        let scale = ma.amax();
        assert!(scale > 0.0);
        assert!(
            (&ma - &mb_in_a).amax() <= 1e-12 * scale,
            "mass matrices differ by {}",
            (&ma - &mb_in_a).amax()
        );

        // (c) inverse dynamics
        let ta = a.inverse_dynamics(&qa, &qda, &qdda, &g, &[]).unwrap();
        let tb = b.inverse_dynamics(&qb, &qdb, &qddb, &g, &[]).unwrap();
        let diff = max_abs((0..n).map(|i| ta[i] - tb[perm[i]]));
        let scale = max_abs(ta.iter().copied());
        assert!(scale > 0.0);
        assert!(
            diff <= 1e-10 * scale,
            "torques differ by {diff} (scale {scale})"
        );
    }
}

#[test]
fn export_is_stable_under_a_second_round_trip() {
    let once = from_urdf(&to_urdf(&hand(), "hand").unwrap()).unwrap();
    let twice = from_urdf(&to_urdf(&once, "hand").unwrap()).unwrap();
    assert_eq!(once.segments.len(), twice.segments.len());
    assert_eq!(once.joints.len(), twice.joints.len());
    for (x, y) in once.joints.iter().zip(&twice.joints) {
        assert_eq!(
            (&x.name, &x.parent, &x.child, x.axes.len()),
            (&y.name, &y.parent, &y.child, y.axes.len())
        );
    }
}

#[test]
fn export_writes_the_documented_urdf() {
    let text = to_urdf(&hand(), "hand").unwrap();
    assert!(!text.contains("inf") && !text.contains("NaN"), "{text}");
    assert!(text.contains(r#"<robot name="hand">"#), "{text}");
    // multi-axis joints as chains through named intermediate links
    let wrist_link = intermediate_link_name("palm", "wrist_flex");
    assert_eq!(wrist_link, "palm__wrist_flex");
    assert!(
        text.contains(&format!(r#"<link name="{wrist_link}">"#)),
        "{text}"
    );
    assert!(text.contains(r#"<link name="thumb_meta__cmc_flex">"#));
    assert!(text.contains(r#"<link name="thumb_meta__cmc_abd">"#));
    assert!(text.contains(r#"<joint name="wrist_flex" type="revolute">"#));
    assert!(text.contains(r#"<joint name="cmc_shift" type="prismatic">"#));
    assert!(text.contains(r#"<joint name="nail_weld" type="fixed">"#));
    assert!(
        text.contains(r#"<mimic joint="pip_flex" multiplier="0.7" offset="0.05"/>"#),
        "{text}"
    );
    assert!(
        text.contains(r#"<limit lower="-0.3" upper="1.6" effort="0" velocity="0"/>"#),
        "{text}"
    );
    // the landmark is not representable
    assert!(!text.contains("fingertip"));
}

#[test]
fn import_reads_inertial_rotation_continuous_joints_and_mimic() {
    let text = r#"
        <robot name="r" version="1.2">
          <link name="base"/>
          <link name="arm">
            <inertial>
              <origin xyz="0.1 0.2 0.3" rpy="0 0 1.5707963267948966"/>
              <mass value="2"/>
              <inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="2.5"/>
            </inertial>
            <visual><geometry><box size="1 1 1"/></geometry></visual>
          </link>
          <link name="hand"><inertial><mass value="0.5"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
          <link name="tool"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
          <joint name="shoulder" type="continuous">
            <parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
          </joint>
          <joint name="elbow" type="revolute">
            <origin xyz="0 0 0.5"/>
            <parent link="arm"/><child link="hand"/><axis xyz="0 1 0"/>
            <limit/>
          </joint>
          <joint name="extend" type="prismatic">
            <parent link="hand"/><child link="tool"/><axis xyz="1 0 0"/>
            <limit lower="0.1" upper="0.2" effort="1" velocity="1"/>
            <mimic joint="elbow" multiplier="0.5"/>
          </joint>
        </robot>"#;
    let spec = from_urdf(text).unwrap();
    assert_eq!(
        spec.segments
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>(),
        ["base", "arm", "hand", "tool"]
    );
    assert_eq!(spec.segments[0].mass, MassSpec::None);
    let MassSpec::Explicit(m) = &spec.segments[1].mass else {
        panic!("arm mass {:?}", spec.segments[1].mass)
    };
    assert_eq!(m.mass, 2.0);
    assert!((m.com - Vec3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
    // yaw of 90°: the inertial x axis is the link y axis
    let expected = Mat3::from_diagonal(&Vec3::new(2.0, 1.0, 2.5));
    assert!((m.inertia - expected).amax() < 1e-14, "{}", m.inertia);

    let c = |n: &str| spec.coordinates.iter().find(|c| c.name == n).unwrap();
    assert_eq!(
        c("shoulder").range,
        [-std::f64::consts::PI, std::f64::consts::PI]
    );
    assert!(!c("shoulder").clamped);
    // URDF 1.2: omitted limit attributes are infinite, rotations get ±π
    assert_eq!(
        c("elbow").range,
        [-std::f64::consts::PI, std::f64::consts::PI]
    );
    assert_eq!(c("extend").range, [0.1, 0.2]);
    assert_eq!(c("extend").motion, AxisMotion::Translation);
    assert_eq!(c("extend").default, 0.1);
    assert!(c("extend").clamped);
    assert_eq!(spec.couplers.len(), 1);
    assert_eq!(spec.couplers[0].dependent, "extend");
    assert_eq!(
        spec.couplers[0].function,
        Function::Linear {
            slope: 0.5,
            intercept: 0.0
        }
    );
    let elbow = spec.joints.iter().find(|j| j.child == "hand").unwrap();
    assert_eq!(elbow.name, "elbow");
    assert!((elbow.frame_in_parent.translation.vector - Vec3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
}

#[test]
fn a_massless_link_with_a_matching_name_but_other_shape_stays_a_segment() {
    // "b__j1" is massless and named like an intermediate link, but its child
    // joint has an offset: it must stay a segment.
    let text = r#"
        <robot name="r">
          <link name="a"/>
          <link name="b__j1"/>
          <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
          <joint name="j1" type="revolute"><parent link="a"/><child link="b__j1"/><limit lower="-1" upper="1" velocity="0"/></joint>
          <joint name="j2" type="revolute"><origin xyz="0 0 1"/><parent link="b__j1"/><child link="b"/><limit lower="-1" upper="1" velocity="0"/></joint>
        </robot>"#;
    let spec = from_urdf(text).unwrap();
    assert_eq!(spec.segments.len(), 3);
    assert_eq!(spec.joints.len(), 2);
}

#[test]
fn malformed_urdf_is_an_error() {
    for text in [
        "",
        "not xml at all",
        "<robot name=\"r\"><link name=\"a\">",
        "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/></joint></robot>",
        "<robot name=\"r\"><link name=\"a\"><inertial><mass value=\"heavy\"/></inertial></link></robot>",
        "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"hinge\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>",
    ] {
        let err = from_urdf(text).unwrap_err();
        assert!(matches!(err, UrdfError::Parse { .. }), "{text}: {err:?}");
    }
}

#[test]
fn invalid_trees_are_errors() {
    let revolute = |name: &str, parent: &str, child: &str| {
        format!(
            r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><limit lower="-1" upper="1" velocity="0"/></joint>"#
        )
    };
    let cases = [
        // unknown child link
        format!(r#"<robot name="r"><link name="a"/>{}</robot>"#, revolute("j", "a", "zz")),
        // two roots
        r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#.to_string(),
        // a link with two parents
        format!(
            r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>{}{}{}</robot>"#,
            revolute("j1", "a", "b"),
            revolute("j2", "a", "c"),
            revolute("j3", "b", "c")
        ),
        // no links
        r#"<robot name="r"></robot>"#.to_string(),
        // inverted limits (URDF 1.0 does not check them)
        r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="1" upper="-1" velocity="0"/></joint></robot>"#.to_string(),
        // mimic of an unknown joint
        r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1" velocity="0"/><mimic joint="nope"/></joint></robot>"#.to_string(),
    ];
    for text in &cases {
        let err = from_urdf(text).unwrap_err();
        assert!(matches!(err, UrdfError::Invalid { .. }), "{text}: {err:?}");
    }
    // a loop of links: caught (two parents or by the skeleton check), no hang
    let looped = format!(
        r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>{}{}{}</robot>"#,
        revolute("j1", "a", "b"),
        revolute("j2", "b", "c"),
        revolute("j3", "c", "b")
    );
    assert!(from_urdf(&looped).is_err());
    // unphysical inertia is reported by the skeleton check
    let bad_inertia = r#"<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="10" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#;
    assert!(matches!(
        from_urdf(bad_inertia).unwrap_err(),
        UrdfError::Skeleton(_)
    ));
}

#[test]
fn unsupported_joint_types_are_unsupported() {
    for kind in ["floating", "planar", "spherical"] {
        let text = format!(
            r#"<robot name="r"><link name="a"/><link name="b"/><joint name="free" type="{kind}"><parent link="a"/><child link="b"/></joint></robot>"#
        );
        match from_urdf(&text) {
            Err(UrdfError::Unsupported { element, reason }) => {
                assert_eq!(element, "joint 'free'");
                assert!(reason.contains(kind), "{reason}");
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
}

#[test]
fn unrepresentable_specs_are_unsupported() {
    // non-identity axis function
    let mut spec = hand();
    spec.joints[1].axes[0].function = Function::Linear {
        slope: 2.0,
        intercept: 0.0,
    };
    assert!(
        matches!(to_urdf(&spec, "r"), Err(UrdfError::Unsupported { element, .. }) if element == "joint 'mcp'")
    );
    // non-linear coupler
    let mut spec = hand();
    spec.couplers[0].function = Function::Polynomial {
        coefficients: vec![0.0, 0.5, 0.1],
    };
    assert!(
        matches!(to_urdf(&spec, "r"), Err(UrdfError::Unsupported { element, .. }) if element == "coupler 'dip_pip'")
    );
    // a coordinate driving two axes
    let mut spec = hand();
    spec.joints[3].axes[0].coordinate = "pip_flex".into();
    spec.couplers.clear();
    spec.coordinates.retain(|c| c.name != "dip_flex");
    assert!(
        matches!(to_urdf(&spec, "r"), Err(UrdfError::Unsupported { element, .. }) if element == "coordinate 'pip_flex'")
    );
    // a weld named like a coordinate
    let mut spec = hand();
    spec.joints[4].name = "mcp_flex".into();
    assert!(matches!(
        to_urdf(&spec, "r"),
        Err(UrdfError::Unsupported { .. })
    ));
    // an invalid spec
    let mut spec = hand();
    spec.joints[1].parent = "nowhere".into();
    assert!(matches!(to_urdf(&spec, "r"), Err(UrdfError::Skeleton(_))));
}

#[test]
fn file_errors_name_the_path() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let missing = dir.join("digitus_urdf_does_not_exist.urdf");
    let err = from_urdf_file(&missing).unwrap_err();
    assert!(
        matches!(err, UrdfError::Io { ref path, .. } if *path == missing),
        "{err:?}"
    );

    let bad = dir.join("digitus_urdf_bad.urdf");
    std::fs::write(
        &bad,
        "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/></robot>",
    )
    .unwrap();
    let err = from_urdf_file(&bad).unwrap_err();
    assert!(err.to_string().contains("digitus_urdf_bad.urdf"), "{err}");
    assert!(matches!(err.inner(), UrdfError::Invalid { .. }), "{err:?}");

    let good = dir.join("digitus_urdf_hand.urdf");
    std::fs::write(&good, to_urdf(&hand(), "hand").unwrap()).unwrap();
    let spec = from_urdf_file(&good).unwrap();
    assert_eq!(spec.segments.len(), hand().segments.len());
}

#[test]
fn names_with_xml_special_characters_survive() {
    let mut spec = hand();
    spec.segments[2].name = "prox<&\"'>".into();
    for j in &mut spec.joints {
        for n in [&mut j.parent, &mut j.child] {
            if n == "proximal" {
                *n = "prox<&\"'>".into();
            }
        }
    }
    spec.landmarks.clear();
    let t = to_urdf(&spec, "r\"&<").unwrap();
    assert!(t.contains(r#"<robot name="r&quot;&amp;&lt;">"#), "{t}");
    let back = from_urdf(&t).unwrap();
    assert_eq!(back.segments[2].name, "prox<&\"'>");
}

#[test]
fn damaged_urdf_never_panics() {
    let text = to_urdf(&hand(), "hand").unwrap();
    let bytes = text.as_bytes();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let replacements = b"<>/\"= -0.5eNa1x";
    let mut inputs: Vec<String> = (0..text.len())
        .step_by(13)
        .map(|n| text[..n].to_string())
        .collect();
    for _ in 0..300 {
        let mut b = bytes.to_vec();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..b.len());
            b[i] = replacements[rng.random_range(0..replacements.len())];
        }
        inputs.push(String::from_utf8_lossy(&b).into_owned());
    }
    for input in &inputs {
        // Ok or Err are both fine; the point is no panic
        let _ = from_urdf(input);
    }
}
