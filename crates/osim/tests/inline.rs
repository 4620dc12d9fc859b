//! Import of small .osim documents written in the test, against kinematics
//! worked out by hand.

use digitus_body::SegmentIndex;
use digitus_math::Vec3;

const HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
<Model name="two_links">
<gravity>0 -9.8066499999999994 0</gravity>
<Ground name="ground"/>
<BodySet><objects>
  <Body name="link1"><mass>0.1</mass><mass_center>0 -0.02 0</mass_center><inertia>1e-5 2e-6 1e-5 0 0 0</inertia></Body>
  <Body name="link2"><mass>0.05</mass><mass_center>0 -0.01 0</mass_center><inertia>2e-6 5e-7 2e-6 0 0 0</inertia></Body>
</objects></BodySet>
<JointSet><objects>
  <PinJoint name="j1">
    <socket_parent_frame>ground_offset</socket_parent_frame>
    <socket_child_frame>link1_offset</socket_child_frame>
    <coordinates><Coordinate name="q1"><default_value>0</default_value><range>-2 2</range><clamped>true</clamped><locked>false</locked></Coordinate></coordinates>
    <frames>
      <PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent><translation>0.1 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
      <PhysicalOffsetFrame name="link1_offset"><socket_parent>/bodyset/link1</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
    </frames>
  </PinJoint>
  <CustomJoint name="j2">
    <socket_parent_frame>link1_offset</socket_parent_frame>
    <socket_child_frame>/bodyset/link2</socket_child_frame>
    <coordinates><Coordinate name="q2"><default_value>0</default_value><range>-1 2</range></Coordinate></coordinates>
    <frames>
      <PhysicalOffsetFrame name="link1_offset"><socket_parent>/bodyset/link1</socket_parent><translation>0 -0.04 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
    </frames>
    <SpatialTransform>
      <TransformAxis name="rotation1"><coordinates>q2</coordinates><axis>0 0 2</axis><LinearFunction name="function"><coefficients>0.5 0</coefficients></LinearFunction></TransformAxis>
      <TransformAxis name="rotation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
      <TransformAxis name="rotation3"><coordinates></coordinates><axis>1 0 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
      <TransformAxis name="translation1"><coordinates>q2</coordinates><axis>1 0 0</axis><SimmSpline name="function"><x> -1 0 1 2</x><y> -0.001 0 0.001 0.002</y></SimmSpline></TransformAxis>
      <TransformAxis name="translation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>-0.003</value></Constant></TransformAxis>
      <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
    </SpatialTransform>
  </CustomJoint>
</objects></JointSet>
"#;

fn doc(tail: &str) -> String {
    format!("{HEAD}{tail}</Model>\n</OpenSimDocument>\n")
}

#[test]
fn pin_and_custom_joints_place_bodies_as_worked_out_by_hand() {
    let imp = digitus_osim::import(&doc(""), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(imp.report.is_empty(), "{:?}", imp.report);
    let c = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
    let s = &c.skeleton;
    assert!((c.gravity - Vec3::new(0.0, -9.80665, 0.0)).norm() < 1e-12);
    let (q1, q2) = (0.3_f64, 0.8_f64);
    let mut q = s.default_q();
    q[s.coordinate("q1").map(|c| c.index()).unwrap_or(0)] = q1;
    q[s.coordinate("q2").map(|c| c.index()).unwrap_or(0)] = q2;
    let poses = s.poses(&q).unwrap_or_else(|e| panic!("{e}"));
    let at =
        |name: &str| s.segment_pose(&poses, s.segment(name).unwrap_or_else(|| panic!("{name}")));
    // link1: ground (0.1, 0, 0), rotated by q1 about z
    let x1 = at("link1");
    assert!((x1.translation.vector - Vec3::new(0.1, 0.0, 0.0)).norm() < 1e-15);
    assert!((x1.rotation.angle() - q1).abs() < 1e-14);
    // link2: the j2 frame on link1 at (0, −0.04, 0); in it the translation
    // (spline(q2), −0.003, 0) (the SimmSpline through a line is that line:
    // 0.001 q2), then a rotation of 0.5 q2 about the normalised axis z
    let t = Vec3::new(0.001 * q2, -0.003, 0.0);
    let p_in_link1 = Vec3::new(0.0, -0.04, 0.0) + t;
    let expected = x1 * nalgebra::Point3::from(p_in_link1);
    let x2 = at("link2");
    assert!(
        (x2.translation.vector - expected.coords).norm() < 1e-15,
        "{:?} vs {:?}",
        x2.translation.vector,
        expected
    );
    assert!((x2.rotation.angle() - (q1 + 0.5 * q2)).abs() < 1e-14);
    assert_eq!(s.mass_properties(SegmentIndex(1)).mass, 0.1);
}

#[test]
fn couplers_and_unsupported_elements_are_reported() {
    let tail = r#"<ConstraintSet><objects>
  <CoordinateCouplerConstraint name="c"><isEnforced>true</isEnforced>
    <coupled_coordinates_function><LinearFunction><coefficients>0.5 0.1</coefficients></LinearFunction></coupled_coordinates_function>
    <independent_coordinate_names>q1</independent_coordinate_names><dependent_coordinate_name>q2</dependent_coordinate_name><scale_factor>2</scale_factor>
  </CoordinateCouplerConstraint>
</objects></ConstraintSet>
<ForceSet><objects>
  <Millard2012EquilibriumMuscle name="FDP"><max_isometric_force>100</max_isometric_force></Millard2012EquilibriumMuscle>
</objects></ForceSet>
<MarkerSet><objects><Marker name="tip"><socket_parent_frame>/bodyset/link2</socket_parent_frame><location>0 -0.03 0.001</location></Marker></objects></MarkerSet>
<ProbeSet><objects><JointInternalPowerProbe name="power"/></objects></ProbeSet>
"#;
    let imp = digitus_osim::import(&doc(tail), None).unwrap_or_else(|e| panic!("{e}"));
    let c = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
    let s = &c.skeleton;
    let q2 = s.coordinate("q2").unwrap_or_else(|| panic!());
    assert!(s.is_coupled(q2));
    let mut q = s.default_q();
    q[0] = 0.4;
    s.apply_couplers(&mut q);
    assert!(
        (q[q2.index()] - 2.0 * (0.5 * 0.4 + 0.1)).abs() < 1e-15,
        "scale factor times the function"
    );
    assert!(imp.is_partial());
    let fdp = imp
        .report
        .iter()
        .find(|r| r.name == "FDP")
        .unwrap_or_else(|| panic!("{:?}", imp.report));
    assert!(fdp.mechanics && fdp.element == "Millard2012EquilibriumMuscle" && fdp.line > 30);
    // markers become landmarks
    let tip = s.landmark("tip").unwrap_or_else(|| panic!("no landmark"));
    assert_eq!(
        s.landmark_segment(tip),
        s.segment("link2").unwrap_or_else(|| panic!())
    );
    assert_eq!(s.landmarks()[0].position, Vec3::new(0.0, -0.03, 0.001));
    // probes are listed, without effect on the mechanics
    let probe = imp
        .report
        .iter()
        .find(|r| r.name == "power")
        .unwrap_or_else(|| panic!("{:?}", imp.report));
    assert!(!probe.mechanics);
}

#[test]
fn malformed_files_name_line_and_column() {
    let e = digitus_osim::import(
        "<OpenSimDocument>\n<Model name=\"x\">\n<BodySet>\n</Model>",
        None,
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(e.contains("line 4") && e.contains("malformed XML"), "{e}");
    let bad = doc("").replace("<range>-2 2</range>", "<range>-2 two</range>");
    let e = digitus_osim::import(&bad, None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("'two' is not a number") && e.contains("Coordinate 'q1'"),
        "{e}"
    );
    let bad = doc("").replace("PinJoint", "BallJoint");
    let e = digitus_osim::import(&bad, None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("BallJoint") && e.contains("not supported"),
        "{e}"
    );
}

/// Passive forces in OpenSim's units and forms, against closed forms: a
/// `CoordinateLimitForce` given in degrees, a bushing about the pin axis
/// (θz = q1, so Q₁ = −m(q1) − D q̇₁), a `SpringGeneralizedForce`; and a
/// Millard muscle's parameters, with the file's values where given and
/// OpenSim's defaults elsewhere.
#[test]
fn passive_forces_and_muscle_parameters_are_imported() {
    let tail = r#"<ForceSet><objects>
  <CoordinateLimitForce name="lim"><coordinate>q1</coordinate>
    <upper_stiffness>2</upper_stiffness><upper_limit>30</upper_limit>
    <lower_stiffness>3</lower_stiffness><lower_limit>-20</lower_limit>
    <damping>0.5</damping><transition>5</transition></CoordinateLimitForce>
  <FunctionBasedBushingForce name="bush">
    <socket_frame1>ground_offset</socket_frame1><socket_frame2>/bodyset/link1</socket_frame2>
    <frames><PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent><translation>0.1 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames>
    <m_z_theta_z_function><LinearFunction><coefficients>0.7 0</coefficients></LinearFunction></m_z_theta_z_function>
    <rotational_damping>0 0 0.02</rotational_damping>
  </FunctionBasedBushingForce>
  <SpringGeneralizedForce name="spring"><coordinate>q2</coordinate><stiffness>4</stiffness><rest_length>0.1</rest_length><viscosity>0.3</viscosity></SpringGeneralizedForce>
  <Millard2012EquilibriumMuscle name="M">
    <GeometryPath><PathPointSet><objects>
      <PathPoint name="a"><socket_parent_frame>/ground</socket_parent_frame><location>0.12 0.01 0</location></PathPoint>
      <PathPoint name="b"><socket_parent_frame>/bodyset/link2</socket_parent_frame><location>0.01 -0.02 0</location></PathPoint>
    </objects></PathPointSet></GeometryPath>
    <max_isometric_force>120</max_isometric_force><optimal_fiber_length>0.05</optimal_fiber_length>
    <tendon_slack_length>0.2</tendon_slack_length><pennation_angle_at_optimal>0.1</pennation_angle_at_optimal>
    <minimum_activation>0</minimum_activation>
    <TendonForceLengthCurve><strain_at_one_norm_force>0.033</strain_at_one_norm_force></TendonForceLengthCurve>
  </Millard2012EquilibriumMuscle>
</objects></ForceSet>
"#;
    let imp = digitus_osim::import(&doc(tail), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(!imp.is_partial(), "{:?}", imp.report);
    let mut m = imp.model.clone();
    m.set_enabled("gravity", false)
        .unwrap_or_else(|e| panic!("{e}"));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let deg = std::f64::consts::PI / 180.0;
    let tau = |q1: f64, u1: f64, q2: f64, u2: f64| {
        c.passive_forces(&[q1, q2], &[u1, u2])
            .unwrap_or_else(|e| panic!("{e}"))
    };
    // inside the limits: bushing and spring only
    let t = tau(0.2, 0.5, 0.3, -1.0);
    assert!((t[0] - (-0.7 * 0.2 - 0.02 * 0.5)).abs() < 1e-12, "{t:?}");
    assert!((t[1] - (-4.0 * (0.3 - 0.1) + 0.3)).abs() < 1e-12, "{t:?}");
    // beyond upper limit + transition: −(2/deg)(q − 30°) − (0.5/deg) q̇
    let q1 = 40.0 * deg;
    let t = tau(q1, 0.1, 0.1, 0.0);
    let expected = -0.7 * q1 - 0.02 * 0.1 - 2.0 / deg * (q1 - 30.0 * deg) - 0.5 / deg * 0.1;
    assert!(
        (t[0] - expected).abs() < 1e-9 * expected.abs(),
        "{} vs {expected}",
        t[0]
    );
    // below the lower limit
    let q1 = -30.0 * deg;
    let t = tau(q1, 0.0, 0.1, 0.0);
    let expected = -0.7 * q1 + 3.0 / deg * (-20.0 * deg - q1);
    assert!(
        (t[0] - expected).abs() < 1e-9 * expected.abs(),
        "{} vs {expected}",
        t[0]
    );
    // the muscle
    let h = imp.model.muscles[0]
        .hill
        .as_ref()
        .unwrap_or_else(|| panic!("no Hill model"));
    assert_eq!(
        (
            h.max_isometric_force,
            h.optimal_fiber_length,
            h.tendon_slack_length
        ),
        (120.0, 0.05, 0.2)
    );
    assert_eq!((h.pennation_at_optimal, h.activation.minimum), (0.1, 0.0));
    assert_eq!(h.activation.activation_time_constant, 0.01);
    match &h.model {
        digitus_muscle::HillModel::Millard2012(p) => {
            assert_eq!(p.tendon_force_length.strain_at_one_norm_force, 0.033);
            assert_eq!(p.fiber_force_length.strain_at_one_norm_force, 0.7);
            assert_eq!(p.fiber_damping, 0.1);
            assert_eq!(p.active_force_length.min_norm_active_fiber_length, 0.4441);
        }
        other => panic!("{other:?}"),
    }
}
