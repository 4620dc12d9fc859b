//! Independent cross-checks of the kinematics and dynamics of `digitus-body`
//! against seed 004 (Modified Denavit-Hartenberg finger kinematics, Table 1
//! and eq. 1; Euler-Lagrange planar finger dynamics, eqs. 2-11).
//!
//! Every reference is written out in this file (plain 4x4 matrices, closed
//! form Euler-Lagrange torques, a hand-written RK4); the library is only the
//! thing under test.

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, CouplerSpec, JointSpec, LandmarkSpec, MassProperties,
    MassSpec, SegmentSpec, Skeleton, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{DMat, Iso3, Mat3, Real, Rot3, Vec3, pose, rotation_xyz};
use nalgebra::{Matrix4, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI};

// ---------------------------------------------------------------------------
// spec helpers
// ---------------------------------------------------------------------------

fn coordinate(name: &str) -> CoordinateSpec {
    CoordinateSpec {
        name: name.into(),
        motion: AxisMotion::Rotation,
        range: [-PI, PI],
        default: 0.0,
        clamped: false,
        locked: false,
    }
}

fn rotation_axis(direction: Vec3, coordinate: &str) -> AxisSpec {
    AxisSpec {
        motion: AxisMotion::Rotation,
        direction,
        coordinate: coordinate.into(),
        function: Function::identity(),
    }
}

fn joint(
    name: &str,
    parent: &str,
    child: &str,
    frame_in_parent: Iso3,
    frame_in_child: Iso3,
    axes: Vec<AxisSpec>,
) -> JointSpec {
    JointSpec {
        name: name.into(),
        parent: parent.into(),
        child: child.into(),
        frame_in_parent,
        frame_in_child,
        axes,
    }
}

fn segment(name: &str, mass: MassSpec) -> SegmentSpec {
    SegmentSpec {
        name: name.into(),
        mass,
    }
}

fn iso_rot(r: Rot3) -> Iso3 {
    pose(Vec3::zeros(), r)
}

fn iso_rot_x(a: Real) -> Iso3 {
    iso_rot(Rot3::from_axis_angle(&Vec3::x_axis(), a))
}

fn iso_rot_z(a: Real) -> Iso3 {
    iso_rot(Rot3::from_axis_angle(&Vec3::z_axis(), a))
}

fn iso_trans_x(a: Real) -> Iso3 {
    Iso3::translation(a, 0.0, 0.0)
}

// ---------------------------------------------------------------------------
// Craig's Modified Denavit-Hartenberg transform with plain 4x4 matrices
// ---------------------------------------------------------------------------

fn m_rot_x(a: Real) -> Matrix4<Real> {
    let (s, c) = a.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0, c,   -s,  0.0,
        0.0, s,   c,   0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn m_rot_z(a: Real) -> Matrix4<Real> {
    let (s, c) = a.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
        c,   -s,  0.0, 0.0,
        s,   c,   0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn m_trans(x: Real, y: Real, z: Real) -> Matrix4<Real> {
    #[rustfmt::skip]
    let m = Matrix4::new(
        1.0, 0.0, 0.0, x,
        0.0, 1.0, 0.0, y,
        0.0, 0.0, 1.0, z,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

/// Craig (1986): `T_{i-1,i} = RotX(α_{i-1}) · TransX(a_{i-1}) · RotZ(θ_i) · TransZ(d_i)`.
fn mdh(alpha: Real, a: Real, theta: Real, d: Real) -> Matrix4<Real> {
    m_rot_x(alpha) * m_trans(a, 0.0, 0.0) * m_rot_z(theta) * m_trans(0.0, 0.0, d)
}

/// Index finger lengths [m]: metacarpal L01, proximal L11, middle L21,
/// distal (to the fingertip) L31.
const L01: Real = 0.0634;
const L11: Real = 0.0369;
const L21: Real = 0.0214;
const L31: Real = 0.0161;

/// MDH frames 1..=5 and the fingertip of seed 004 Table 1 / eq. 1, in the
/// MDH base frame R_0. `th` = [CMC f/e, MCP ab/ad, MCP f/e, PIP f/e, DIP f/e].
fn mdh_chain(th: &[Real]) -> ([Matrix4<Real>; 5], Vector4<Real>) {
    mdh_chain_with([L01, L11, L21, L31], th)
}

/// [`mdh_chain`] for given lengths `[L01, L11, L21, L31]` [m].
fn mdh_chain_with(l: [Real; 4], th: &[Real]) -> ([Matrix4<Real>; 5], Vector4<Real>) {
    let [l01, l11, l21, l31] = l;
    // (α_{i-1}, a_{i-1}, d_i) of Table 1
    let table = [
        (FRAC_PI_2, 0.0, 0.0),
        (-FRAC_PI_2, l01, 0.0),
        (FRAC_PI_2, 0.0, 0.0),
        (0.0, l11, 0.0),
        (0.0, l21, 0.0),
    ];
    let mut t = Matrix4::identity();
    let mut frames = [Matrix4::identity(); 5];
    for (i, &(alpha, a, d)) in table.iter().enumerate() {
        t *= mdh(alpha, a, th[i], d);
        frames[i] = t;
    }
    // ⁵T_ft: the fingertip at a = L31 along x of frame 5
    let tip = t * Vector4::new(l31, 0.0, 0.0, 1.0);
    (frames, tip)
}

/// The fixed pose of the MDH base frame R_0 in the tree's root (carpus)
/// frame: the ⁰T_i of eq. 1 (divergent finger arrangement), chosen arbitrary:
/// translation (12, −35, 4) mm, body-fixed XYZ Euler angles (0.2, −0.4, 0.7) rad.
fn x_root_mdh0() -> Iso3 {
    pose(
        Vec3::new(0.012, -0.035, 0.004),
        rotation_xyz([0.2, -0.4, 0.7]),
    )
}

/// Segment frame relative to its MDH frame, `S_k = MDH_k · C_k`.
///
/// Phalanges use the ISB convention of digitus (segment −Y along the bone,
/// towards distal = MDH +x): C = RotZ(π/2), so y_seg = −x_mdh.
/// The metacarpal gets an arbitrary C (offset origin, extra tilt) to exercise
/// frames-in-child that are not the identity.
fn c_metacarpal() -> Iso3 {
    pose(
        Vec3::new(0.003, -0.002, 0.001),
        Rot3::from_axis_angle(&Vec3::z_axis(), FRAC_PI_2)
            * Rot3::from_axis_angle(&Vec3::x_axis(), 0.25),
    )
}

fn c_phalanx() -> Iso3 {
    iso_rot_z(FRAC_PI_2)
}

/// Coordinate names of the MDH finger, in the order of Table 1.
const FINGER_COORDS: [&str; 5] = ["cmc_flex", "mcp_abd", "mcp_flex", "pip_flex", "dip_flex"];

/// Mass of the finger segments (None for a purely kinematic tree).
fn finger_masses(with_mass: bool) -> [MassSpec; 4] {
    if !with_mass {
        return [
            MassSpec::None,
            MassSpec::None,
            MassSpec::None,
            MassSpec::None,
        ];
    }
    // the metacarpal: explicit, with products of inertia (segment frame)
    let meta = MassProperties {
        mass: 0.045,
        com: Vec3::new(0.001, -0.03, 0.002),
        inertia: Mat3::new(
            1.6e-5, 4.0e-7, -2.0e-7, //
            4.0e-7, 2.2e-6, 3.0e-7, //
            -2.0e-7, 3.0e-7, 1.5e-5,
        ),
    };
    let rho = 1100.0;
    [
        MassSpec::Explicit(meta),
        MassSpec::Frustum {
            length: L11,
            proximal_radius: 0.0095,
            distal_radius: 0.008,
            density: rho,
        },
        MassSpec::Frustum {
            length: L21,
            proximal_radius: 0.008,
            distal_radius: 0.007,
            density: rho,
        },
        MassSpec::Frustum {
            length: L31,
            proximal_radius: 0.007,
            distal_radius: 0.0055,
            density: rho,
        },
    ]
}

/// The tree equivalent of seed 004 Table 1:
/// carpus (root) --CMC(rev)--> metacarpal --MCP(universal: ab/ad, then f/e)-->
/// proximal --PIP(rev)--> middle --DIP(rev)--> distal, fingertip landmark.
///
/// Joint frames follow from `S_k = MDH_k · C_k` and the MDH transforms:
/// * CMC: F_p = X_root_0 · RotX(π/2), axis z, F_c = C_1⁻¹ (then S_1 = MDH_1 C_1).
/// * MCP: F_p = C_1⁻¹ · RotX(−π/2) · TransX(L01), axis 1 = z (reaches MDH_2),
///   axis 2 = RotX(π/2)·z = (0, −1, 0) in MDH_2; the frame reached is
///   J = MDH_2 · RotX(π/2) RotZ(θ3) RotX(−π/2) = MDH_3 · RotX(−π/2), so
///   F_c = (RotX(π/2) · C_3)⁻¹.
/// * PIP: F_p = C_3⁻¹ · TransX(L11), axis z, F_c = C_4⁻¹; DIP likewise with L21.
/// * fingertip = C_5⁻¹ · (L31, 0, 0) in the distal frame.
fn finger_spec(with_mass: bool) -> SkeletonSpec {
    let c1 = c_metacarpal();
    let cp = c_phalanx();
    let z = Vec3::z();
    let [m_meta, m_prox, m_mid, m_dist] = finger_masses(with_mass);
    SkeletonSpec {
        segments: vec![
            segment("carpus", MassSpec::None),
            segment("metacarpal", m_meta),
            segment("proximal", m_prox),
            segment("middle", m_mid),
            segment("distal", m_dist),
        ],
        joints: vec![
            joint(
                "cmc",
                "carpus",
                "metacarpal",
                x_root_mdh0() * iso_rot_x(FRAC_PI_2),
                c1.inverse(),
                vec![rotation_axis(z, "cmc_flex")],
            ),
            joint(
                "mcp",
                "metacarpal",
                "proximal",
                c1.inverse() * iso_rot_x(-FRAC_PI_2) * iso_trans_x(L01),
                (iso_rot_x(FRAC_PI_2) * cp).inverse(),
                vec![
                    rotation_axis(z, "mcp_abd"),
                    // RotX(π/2)·z, deliberately not of unit length
                    rotation_axis(Vec3::new(0.0, -2.5, 0.0), "mcp_flex"),
                ],
            ),
            joint(
                "pip",
                "proximal",
                "middle",
                cp.inverse() * iso_trans_x(L11),
                cp.inverse(),
                vec![rotation_axis(z, "pip_flex")],
            ),
            joint(
                "dip",
                "middle",
                "distal",
                cp.inverse() * iso_trans_x(L21),
                cp.inverse(),
                vec![rotation_axis(z, "dip_flex")],
            ),
        ],
        coordinates: FINGER_COORDS.iter().map(|n| coordinate(n)).collect(),
        couplers: vec![],
        landmarks: vec![LandmarkSpec {
            name: "fingertip".into(),
            segment: "distal".into(),
            position: cp.inverse() * Vec3::new(L31, 0.0, 0.0),
        }],
    }
}

fn finger(with_mass: bool) -> Skeleton {
    Skeleton::new(finger_spec(with_mass)).expect("valid finger skeleton")
}

fn random_vec(rng: &mut ChaCha8Rng, n: usize, amp: Real) -> Vec<Real> {
    (0..n).map(|_| rng.random_range(-amp..amp)).collect()
}

fn max_abs(v: &[Real]) -> Real {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

// ---------------------------------------------------------------------------
// 1. MDH kinematics
// ---------------------------------------------------------------------------

#[test]
fn mdh_fingertip_matches_tree() {
    // Tolerance: 1e-12 m on the fingertip position (a ~0.15 m chain in f64
    // is exact to ~1e-16 m; any wrong frame or axis is off by millimetres),
    // and 1e-12 on the rotation-matrix entries of the segment frames.
    let sk = finger(false);
    let tip = sk.landmark("fingertip").unwrap();
    let x0 = x_root_mdh0().to_homogeneous();
    let c = [c_metacarpal(), c_phalanx(), c_phalanx(), c_phalanx()];
    // segment ↔ MDH frame index (frame 2 is inside the universal MCP)
    let seg_frames = [
        ("metacarpal", 0usize),
        ("proximal", 2),
        ("middle", 3),
        ("distal", 4),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0041);
    let (mut worst_tip, mut worst_frame): (Real, Real) = (0.0, 0.0);
    for _ in 0..200 {
        let q = random_vec(&mut rng, 5, 1.5);
        let poses = sk.poses(&q).unwrap();
        let (frames, tip_mdh) = mdh_chain(&q);
        let expected = x0 * tip_mdh;
        let got = sk.landmark_position(&poses, tip);
        let err = (got - expected.xyz()).norm();
        worst_tip = worst_tip.max(err);
        assert!(err < 1e-12, "fingertip off by {err:e} m at q = {q:?}");
        for (k, &(name, f)) in seg_frames.iter().enumerate() {
            let want = x0 * frames[f] * c[k].to_homogeneous();
            let have = sk
                .segment_pose(&poses, sk.segment(name).unwrap())
                .to_homogeneous();
            let e = (want - have).amax();
            worst_frame = worst_frame.max(e);
            assert!(e < 1e-12, "{name} frame off by {e:e} at q = {q:?}");
        }
    }
    eprintln!("mdh: worst fingertip error {worst_tip:e} m, worst frame entry {worst_frame:e}");
}

// ---------------------------------------------------------------------------
// 2. Euler-Lagrange planar finger (seed 004 eqs. 2-8)
// ---------------------------------------------------------------------------

/// The planar three-phalanx finger of seed 004 (index 0, 1, 2 = j = 3, 4, 5:
/// proximal, middle, distal).
struct Planar {
    /// Phalanx lengths L_1, L_2 (L_3 only places the fingertip) [m].
    l: [Real; 3],
    /// Masses m_j [kg].
    m: [Real; 3],
    /// Central moments of inertia about z, I_j [kg m²].
    i: [Real; 3],
    /// COM (b_jx, b_jy) in the phalanx frame (x along the phalanx) [m].
    b: [[Real; 2]; 3],
    /// Joint stiffness k_j [N m/rad].
    k: [Real; 3],
    /// Joint damping β_j [N m s/rad].
    beta: [Real; 3],
    /// |g| [m/s²], gravity along −y of R_2.
    g: Real,
}

fn planar_finger() -> Planar {
    Planar {
        l: [0.039, 0.024, 0.021],
        m: [0.018, 0.009, 0.006],
        i: [8.0e-7, 3.0e-7, 1.5e-7],
        b: [[0.018, 0.002], [0.011, -0.0015], [0.009, 0.001]],
        k: [0.045, 0.03, 0.015],
        beta: [8.0e-4, 4.0e-4, 2.0e-4],
        g: 9.81,
    }
}

fn perp(v: [Real; 2]) -> [Real; 2] {
    [-v[1], v[0]]
}

fn dot2(a: [Real; 2], b: [Real; 2]) -> Real {
    a[0] * b[0] + a[1] * b[1]
}

impl Planar {
    /// Absolute angles ψ = T θ (eq. 2), T lower-triangular ones.
    fn psi(th: &[Real]) -> [Real; 3] {
        [th[0], th[0] + th[1], th[0] + th[1] + th[2]]
    }

    /// Lever arms r_kj (k ≤ j) of eq. 3: G_j = Σ_k r_kj, with
    /// r_kj = L_k (cψ_k, sψ_k) for k < j and R(ψ_j) b_j for k = j.
    fn levers(&self, psi: &[Real; 3], j: usize) -> Vec<[Real; 2]> {
        (0..=j)
            .map(|k| {
                let (s, c) = psi[k].sin_cos();
                if k < j {
                    [self.l[k] * c, self.l[k] * s]
                } else {
                    let [bx, by] = self.b[j];
                    [bx * c - by * s, bx * s + by * c]
                }
            })
            .collect()
    }

    /// Closed-form Euler-Lagrange joint torques τ_θ (eq. 8 with the Rayleigh
    /// term as ∂F/∂ψ̇; seed 004 eq. 8 prints ∂F/∂ψ, which is a typo: a
    /// dissipation function depends on velocities only).
    ///
    /// With v_j = J_j ψ̇, column k of J_j = perp(r_kj), and
    /// a_j = Σ_k ψ̈_k perp(r_kj) − ψ̇_k² r_kj (centripetal terms):
    /// ```text
    /// d/dt ∂T/∂ψ̇ − ∂T/∂ψ = Σ_j m_j J_jᵀ a_j + I_j ψ̈_j e_j
    /// ∂U/∂ψ = Σ_j m_j J_jᵀ (0, g) + spring terms
    /// τ_ψ = Σ_j m_j J_jᵀ (a_j + (0, g)) + I_j ψ̈_j e_j + ∂U_k/∂ψ + ∂F/∂ψ̇
    /// τ_θ = Tᵀ τ_ψ:  τ_θ,i = Σ_{j ≥ i} τ_ψ,j
    /// ```
    fn torques(&self, th: &[Real], thd: &[Real], thdd: &[Real]) -> [Real; 3] {
        let psi = Self::psi(th);
        let psid = Self::psi(thd);
        let psidd = Self::psi(thdd);
        let mut tau_psi = [0.0; 3];
        for j in 0..3 {
            let r = self.levers(&psi, j);
            let mut a = [0.0, 0.0];
            for (k, rk) in r.iter().enumerate() {
                let p = perp(*rk);
                for d in 0..2 {
                    a[d] += psidd[k] * p[d] - psid[k] * psid[k] * rk[d];
                }
            }
            let f = [self.m[j] * a[0], self.m[j] * (a[1] + self.g)];
            for (k, rk) in r.iter().enumerate() {
                tau_psi[k] += dot2(perp(*rk), f);
            }
            tau_psi[j] += self.i[j] * psidd[j];
        }
        // U_k = ½ Σ k_j (ψ_j − ψ_{j−1})², F = ½ Σ β_j (ψ̇_j − ψ̇_{j−1})², ψ_2 ≡ 0
        for j in 0..3 {
            let (prev, prevd) = if j == 0 {
                (0.0, 0.0)
            } else {
                (psi[j - 1], psid[j - 1])
            };
            let e = self.k[j] * (psi[j] - prev) + self.beta[j] * (psid[j] - prevd);
            tau_psi[j] += e;
            if j > 0 {
                tau_psi[j - 1] -= e;
            }
        }
        [
            tau_psi[0] + tau_psi[1] + tau_psi[2],
            tau_psi[1] + tau_psi[2],
            tau_psi[2],
        ]
    }

    /// Kinetic energy, eq. 5.
    fn kinetic(&self, th: &[Real], thd: &[Real]) -> Real {
        let psi = Self::psi(th);
        let psid = Self::psi(thd);
        (0..3)
            .map(|j| {
                let r = self.levers(&psi, j);
                let mut v = [0.0, 0.0];
                for (k, rk) in r.iter().enumerate() {
                    let p = perp(*rk);
                    v[0] += psid[k] * p[0];
                    v[1] += psid[k] * p[1];
                }
                0.5 * (self.m[j] * dot2(v, v) + self.i[j] * psid[j] * psid[j])
            })
            .sum()
    }

    /// Gravitational part of eq. 6, Σ m_j g G_jy.
    fn gravitational(&self, th: &[Real]) -> Real {
        let psi = Self::psi(th);
        (0..3)
            .map(|j| self.m[j] * self.g * self.levers(&psi, j).iter().map(|r| r[1]).sum::<Real>())
            .sum()
    }

    /// The digitus tree: root = metacarpal (R_2, fixed), three z-revolute
    /// joints. Segment frames are ISB-style, S_j = P_j · RotZ(π/2) (P_j the
    /// paper's phalanx frame), so the COM is RotZ(−π/2)(b_x, b_y) = (b_y, −b_x)
    /// plus an arbitrary z offset; the inertia has I_zz = I_j and arbitrary
    /// other (positive-definite) components, which cannot affect torques
    /// about z in planar motion.
    fn skeleton(&self) -> Skeleton {
        let cp = c_phalanx();
        let z = Vec3::z();
        let names = ["proximal", "middle", "distal"];
        let z_off = [0.0015, -0.001, 0.0007];
        let mut segments = vec![segment("metacarpal", MassSpec::None)];
        for j in 0..3 {
            let [bx, by] = self.b[j];
            let ij = self.i[j];
            let inertia = Mat3::new(
                0.9 * ij,
                0.04 * ij,
                -0.06 * ij, //
                0.04 * ij,
                0.6 * ij,
                0.05 * ij, //
                -0.06 * ij,
                0.05 * ij,
                ij,
            );
            segments.push(segment(
                names[j],
                MassSpec::Explicit(MassProperties {
                    mass: self.m[j],
                    com: Vec3::new(by, -bx, z_off[j]),
                    inertia,
                }),
            ));
        }
        let spec = SkeletonSpec {
            segments,
            joints: vec![
                joint(
                    "mcp",
                    "metacarpal",
                    "proximal",
                    Iso3::identity(),
                    cp.inverse(),
                    vec![rotation_axis(z, "mcp_flex")],
                ),
                joint(
                    "pip",
                    "proximal",
                    "middle",
                    cp.inverse() * iso_trans_x(self.l[0]),
                    cp.inverse(),
                    vec![rotation_axis(z * 3.0, "pip_flex")],
                ),
                joint(
                    "dip",
                    "middle",
                    "distal",
                    cp.inverse() * iso_trans_x(self.l[1]),
                    cp.inverse(),
                    vec![rotation_axis(z, "dip_flex")],
                ),
            ],
            coordinates: ["mcp_flex", "pip_flex", "dip_flex"]
                .iter()
                .map(|n| coordinate(n))
                .collect(),
            couplers: vec![],
            landmarks: vec![],
        };
        Skeleton::new(spec).expect("valid planar finger")
    }
}

#[test]
fn planar_euler_lagrange_matches_rnea_with_springs() {
    // Tolerance: 1e-9 relative to the largest |τ| of each state, with an
    // absolute floor of 1e-15 N m. Both sides are exact formulas in f64
    // (measured worst 6e-16 relative); dropping the v ×ₘ S q̇ term of the
    // RNEA makes this test fail.
    let p = planar_finger();
    let sk = p.skeleton();
    let gravity = Vec3::new(0.0, -p.g, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0042);
    let mut worst: Real = 0.0;
    for _ in 0..200 {
        let th = random_vec(&mut rng, 3, 1.5);
        let thd = random_vec(&mut rng, 3, 4.0);
        let thdd = random_vec(&mut rng, 3, 60.0);
        let rnea = sk
            .inverse_dynamics(&th, &thd, &thdd, &gravity, &[])
            .unwrap();
        let got: Vec<Real> = (0..3)
            .map(|i| rnea[i] + p.k[i] * th[i] + p.beta[i] * thd[i])
            .collect();
        let want = p.torques(&th, &thd, &thdd);
        let scale = max_abs(&want).max(1e-15);
        for i in 0..3 {
            let e = (got[i] - want[i]).abs() / scale;
            worst = worst.max(e);
            assert!(
                e < 1e-9,
                "tau[{i}]: digitus {} vs Euler-Lagrange {} (rel {e:e}) at th={th:?} thd={thd:?} thdd={thdd:?}",
                got[i],
                want[i]
            );
        }
    }
    eprintln!("planar EL vs RNEA: worst relative error {worst:e}");
}

#[test]
fn planar_energies_match_eqs_5_and_6() {
    // Tolerance: 1e-12 relative (to the energy magnitude, floor 1e-15 J);
    // both sides are exact closed forms evaluated in f64.
    let p = planar_finger();
    let sk = p.skeleton();
    let gravity = Vec3::new(0.0, -p.g, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0043);
    let mut worst: Real = 0.0;
    for _ in 0..200 {
        let th = random_vec(&mut rng, 3, 1.5);
        let thd = random_vec(&mut rng, 3, 4.0);
        let poses = sk.poses(&th).unwrap();
        let t = sk.kinetic_energy(&poses, &thd).unwrap();
        let t_ref = p.kinetic(&th, &thd);
        let u = sk.potential_energy(&poses, &gravity);
        let u_ref = p.gravitational(&th);
        let et = (t - t_ref).abs() / t_ref.abs().max(1e-15);
        let eu = (u - u_ref).abs() / u_ref.abs().max(1e-15);
        worst = worst.max(et).max(eu);
        assert!(et < 1e-12, "T: digitus {t} vs eq. 5 {t_ref}");
        assert!(eu < 1e-12, "U: digitus {u} vs eq. 6 {u_ref}");
    }
    eprintln!("planar energies: worst relative error {worst:e}");
}

// ---------------------------------------------------------------------------
// 3. energy conservation of a free swing
// ---------------------------------------------------------------------------

fn quadratic_form(m: &DMat, v: &[Real]) -> Real {
    let mut s = 0.0;
    for i in 0..v.len() {
        for j in 0..v.len() {
            s += v[i] * m[(i, j)] * v[j];
        }
    }
    s
}

/// Total energy T + U and U of the skeleton at (q, q̇).
fn energy(sk: &Skeleton, q: &[Real], qd: &[Real], g: &Vec3) -> (Real, Real) {
    let poses = sk.poses(q).unwrap();
    let u = sk.potential_energy(&poses, g);
    (sk.kinetic_energy(&poses, qd).unwrap() + u, u)
}

/// One classical RK4 step of q̈ = FD(q, q̇, τ = 0).
fn rk4_step(sk: &Skeleton, q: &mut [Real], qd: &mut [Real], g: &Vec3, dt: Real) {
    let n = q.len();
    let zero = vec![0.0; n];
    let acc = |q: &[Real], qd: &[Real]| sk.forward_dynamics(q, qd, &zero, g).unwrap().qddot;
    let axpy = |x: &[Real], a: Real, y: &[Real]| -> Vec<Real> {
        x.iter().zip(y).map(|(x, y)| x + a * y).collect()
    };
    let k1q = qd.to_vec();
    let k1v = acc(q, qd);
    let (q2, v2) = (axpy(q, 0.5 * dt, &k1q), axpy(qd, 0.5 * dt, &k1v));
    let k2q = v2.clone();
    let k2v = acc(&q2, &v2);
    let (q3, v3) = (axpy(q, 0.5 * dt, &k2q), axpy(qd, 0.5 * dt, &k2v));
    let k3q = v3.clone();
    let k3v = acc(&q3, &v3);
    let (q4, v4) = (axpy(q, dt, &k3q), axpy(qd, dt, &k3v));
    let k4q = v4.clone();
    let k4v = acc(&q4, &v4);
    for i in 0..n {
        q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
        qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
    }
}

#[test]
fn free_swing_conserves_energy() {
    // The 5-coordinate finger of seed 004 Table 1 (CMC, universal MCP, PIP,
    // DIP: non-parallel axes, products of inertia, frustum phalanges), no
    // springs or dampers, gravity along −y of the carpus (oblique to every
    // joint axis through X_root_0).
    let sk = finger(true);
    let g = Vec3::new(0.0, -9.81, 0.0);

    // (a) T from the segment velocities equals ½ q̇ᵀ M q̇ from the CRBA.
    // Tolerance 1e-12 relative: two exact evaluations of one quadratic form.
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0044);
    let mut worst_t: Real = 0.0;
    for _ in 0..200 {
        let q = random_vec(&mut rng, 5, 1.5);
        let qd = random_vec(&mut rng, 5, 5.0);
        let poses = sk.poses(&q).unwrap();
        let t = sk.kinetic_energy(&poses, &qd).unwrap();
        let t_m = 0.5 * quadratic_form(&sk.mass_matrix(&poses), &qd);
        let e = (t - t_m).abs() / t_m.abs().max(1e-300);
        worst_t = worst_t.max(e);
        assert!(e < 1e-12, "T = {t} but ½ q̇ᵀMq̇ = {t_m} (rel {e:e})");
    }

    // (b) RK4, dt = 1e-4 s, 2 s. Tolerance: max |E(t) − E(0)| < 1e-7 of the
    // range of U over the run. The swing is violent (the distal phalanx
    // whirls at up to ~380 rad/s, ω·dt ≈ 0.04), so RK4 truncation is visible:
    // measured drift/range 3.4e-8 at dt = 2e-4, 4.5e-9 at 1e-4, 1.3e-10 at
    // 5e-5 (≈ dt⁴: integrator error, not a model error), i.e. a 20x margin.
    // In a throw-away experiment, scaling the velocity-product part of
    // b(q, q̇) (Coriolis/centrifugal, which must keep qdᵀ(Ṁ/2 − C)qd = 0) by
    // 1 + 1e-6 gave drift/range 1.2e-6 and by 1 ± 1e-3 gave 1.3e-3..2.3e-3,
    // so even a 1e-6 relative Coriolis error fails this test.
    let mut q = vec![0.3, -0.25, 0.6, 0.9, 0.4];
    let mut qd = vec![1.5, -2.0, 3.0, -4.0, 5.0];
    let dt = 1e-4;
    let (e0, u0) = energy(&sk, &q, &qd, &g);
    let (mut u_min, mut u_max, mut drift) = (u0, u0, 0.0 as Real);
    for _ in 0..20_000 {
        rk4_step(&sk, &mut q, &mut qd, &g, dt);
        let (e, u) = energy(&sk, &q, &qd, &g);
        u_min = u_min.min(u);
        u_max = u_max.max(u);
        drift = drift.max((e - e0).abs());
    }
    let range = u_max - u_min;
    assert!(
        range > 1e-4,
        "the swing should exchange energy, U range {range:e} J"
    );
    eprintln!(
        "free swing: T vs qdMqd worst {worst_t:e}; energy drift {drift:e} J, U range {range:e} J, ratio {:e}",
        drift / range
    );
    assert!(
        drift < 1e-7 * range,
        "energy drift {drift:e} J exceeds 1e-7 of the U range {range:e} J"
    );
}

// ---------------------------------------------------------------------------
// 4. mass matrix
// ---------------------------------------------------------------------------

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_matches_finite_differences_of_id() {
    // Tolerances: columns 1e-12 relative to max |M_ij| (ID is affine in q̈,
    // so the difference is exact up to round-off); symmetry 1e-14 relative;
    // positive definiteness: Cholesky succeeds and λ_min > 1e-9 λ_max
    // (measured min λ_min/λ_max = 3.2e-4 for this finger).
    let sk = finger(true);
    let n = sk.n_coordinates();
    let g0 = Vec3::zeros();
    let g = Vec3::new(0.0, -9.81, 0.0);
    let zero = vec![0.0; n];
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0045);
    let (mut worst_col, mut worst_col_dyn, mut worst_cond): (Real, Real, Real) = (0.0, 0.0, 1.0);
    for _ in 0..100 {
        let q = random_vec(&mut rng, n, 1.5);
        let qd = random_vec(&mut rng, n, 5.0);
        let poses = sk.poses(&q).unwrap();
        let m = sk.mass_matrix(&poses);
        let scale = m.amax();
        assert!(scale > 0.0);
        let base = sk.inverse_dynamics(&q, &zero, &zero, &g0, &[]).unwrap();
        let base_dyn = sk.inverse_dynamics(&q, &qd, &zero, &g, &[]).unwrap();
        for k in 0..n {
            let mut e = zero.clone();
            e[k] = 1.0;
            // at rest without gravity
            let col = sk.inverse_dynamics(&q, &zero, &e, &g0, &[]).unwrap();
            // and, equally, with velocity and gravity (their terms cancel)
            let col_dyn = sk.inverse_dynamics(&q, &qd, &e, &g, &[]).unwrap();
            for i in 0..n {
                let d = (col[i] - base[i] - m[(i, k)]).abs() / scale;
                let dd = (col_dyn[i] - base_dyn[i] - m[(i, k)]).abs() / scale;
                worst_col = worst_col.max(d);
                worst_col_dyn = worst_col_dyn.max(dd);
                assert!(
                    d < 1e-12,
                    "M[{i},{k}] = {} but ID difference {} (rel {d:e})",
                    m[(i, k)],
                    col[i] - base[i]
                );
                assert!(
                    dd < 1e-12,
                    "M[{i},{k}] = {} but ID difference with q̇, g {} (rel {dd:e})",
                    m[(i, k)],
                    col_dyn[i] - base_dyn[i]
                );
            }
        }
        let asym = (&m - m.transpose()).amax() / scale;
        assert!(asym < 1e-14, "M not symmetric: {asym:e}");
        assert!(
            m.clone().cholesky().is_some(),
            "M not positive definite at q = {q:?}"
        );
        let eig = m.clone().symmetric_eigen().eigenvalues;
        let (lo, hi) = (eig.min(), eig.max());
        worst_cond = worst_cond.min(lo / hi);
        assert!(lo > 1e-9 * hi, "M eigenvalues {eig:?}");
    }
    eprintln!(
        "mass matrix: worst column error {worst_col:e} (rest), {worst_col_dyn:e} (moving); min λmin/λmax {worst_cond:e}"
    );
}

// ---------------------------------------------------------------------------
// 5. couplers
// ---------------------------------------------------------------------------

/// q_dep = g(x) in closed form: (g, g', g'').
type ClosedForm = fn(Real) -> (Real, Real, Real);

#[test]
fn coupler_folds_dependent_torque() {
    // Tolerance: 1e-12 relative to the largest |τ| of the state (floor
    // 1e-15 N m): both sides are the same physics evaluated exactly.
    let (pip, dip) = (3, 4);
    // q_DIP = g(q_PIP): the linear 2/3 rule of the brief, and a polynomial
    // (with g'' ≠ 0) to exercise the ä = g' q̈ + g'' q̇² term.
    let couplers: [(Function, ClosedForm); 2] = [
        (
            Function::Linear {
                slope: 2.0 / 3.0,
                intercept: 0.0,
            },
            |x| (2.0 / 3.0 * x, 2.0 / 3.0, 0.0),
        ),
        (
            Function::Polynomial {
                coefficients: vec![0.05, 0.6, 0.2],
            },
            |x| (0.05 + 0.6 * x + 0.2 * x * x, 0.6 + 0.4 * x, 0.4),
        ),
    ];
    let uncoupled = finger(true);
    let g = Vec3::new(0.0, -9.81, 0.0);
    let mut worst: Real = 0.0;
    for (case, (function, closed)) in couplers.iter().enumerate() {
        let mut spec = finger_spec(true);
        spec.couplers.push(CouplerSpec {
            name: "dip_pip".into(),
            dependent: "dip_flex".into(),
            independent: "pip_flex".into(),
            function: function.clone(),
        });
        let coupled = Skeleton::new(spec).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0046 + case as u64);
        for _ in 0..200 {
            let mut q = random_vec(&mut rng, 5, 1.5);
            let mut qd = random_vec(&mut rng, 5, 5.0);
            let mut qdd = random_vec(&mut rng, 5, 60.0);
            // dependent entries are documented as ignored: fill with junk
            let tau_c = coupled.inverse_dynamics(&q, &qd, &qdd, &g, &[]).unwrap();
            let (v, d1, d2) = closed(q[pip]);
            q[dip] = v;
            qd[dip] = d1 * qd[pip];
            qdd[dip] = d1 * qdd[pip] + d2 * qd[pip] * qd[pip];
            let tau_u = uncoupled.inverse_dynamics(&q, &qd, &qdd, &g, &[]).unwrap();
            let mut want = tau_u.clone();
            want[pip] += d1 * tau_u[dip];
            want[dip] = 0.0;
            let scale = max_abs(&want).max(1e-15);
            for i in 0..5 {
                let e = (tau_c[i] - want[i]).abs() / scale;
                worst = worst.max(e);
                assert!(
                    e < 1e-12,
                    "case {case}, tau[{i}]: coupled {} vs folded {} (rel {e:e})",
                    tau_c[i],
                    want[i]
                );
            }
        }
    }
    eprintln!("coupler: worst relative error {worst:e}");
}

/// The default digitus hand's index finger against the MDH chain with the
/// hand's own segment lengths: CMC 2 is fixed in digitus (θ₁ = 0) and digitus
/// orders the MCP axes flexion-then-abduction (ISB) where Table 1 orders
/// abduction-then-flexion, so the two agree for MCP abduction 0 and any MCP,
/// PIP and DIP flexion; fingertips to 1e-12 m over 200 random postures.
#[test]
fn mdh_fingertip_matches_default_hand_index_finger() {
    let hand = digitus_model::hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let s = &hand.skeleton;
    let idx = |n: &str| s.coordinate(n).unwrap_or_else(|| panic!("{n}")).index();
    let seg = |n: &str| s.segment(n).unwrap_or_else(|| panic!("{n}"));
    let q0 = s.default_q();
    let p0 = s.poses(&q0).unwrap_or_else(|e| panic!("{e}"));
    // segment lengths measured as joint-to-joint distances of the tree
    let at = |p: &digitus_body::Poses, n: &str| s.segment_pose(p, seg(n)).translation.vector;
    let tip = s
        .landmark("fingertip2")
        .unwrap_or_else(|| panic!("fingertip2"));
    let lengths = [
        (at(&p0, "proximal2") - at(&p0, "metacarpal2")).norm(),
        (at(&p0, "middle2") - at(&p0, "proximal2")).norm(),
        (at(&p0, "distal2") - at(&p0, "middle2")).norm(),
        (s.landmark_position(&p0, tip) - at(&p0, "distal2")).norm(),
    ];
    // R_0 in the metacarpal frame: origin at CMC 2, x distal (−Y), y = −Z,
    // z volar (+X), so that MDH θ₃ is digitus flexion about +Z
    let r0 = Rot3::from_matrix_unchecked(Mat3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0));
    let x_meta = s.segment_pose(&p0, seg("metacarpal2"));
    let base = x_meta * pose(Vec3::zeros(), r0);
    let mut rng = ChaCha8Rng::seed_from_u64(2004);
    let mut worst: Real = 0.0;
    for _ in 0..200 {
        let (mcp, pip, dip) = (
            rng.random_range(-0.7..1.5),
            rng.random_range(0.0..1.7),
            rng.random_range(0.0..1.3),
        );
        let mut q = q0.clone();
        q[idx("mcp2_flex")] = mcp;
        q[idx("pip2_flex")] = pip;
        q[idx("dip2_flex")] = dip;
        let p = s.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let tree = s.landmark_position(&p, tip);
        let (_, t) = mdh_chain_with(lengths, &[0.0, 0.0, mcp, pip, dip]);
        let mdh_tip = base * nalgebra::Point3::new(t[0], t[1], t[2]);
        worst = worst.max((tree - mdh_tip.coords).norm());
    }
    assert!(worst < 1e-12, "worst fingertip difference {worst} m");
}
