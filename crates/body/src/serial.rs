//! A fixed-base serial chain of hinges: a skeleton with every coordinate
//! but a few held, the free ones each turning one hinge of a single path
//! from the root (a digit's MCP, PIP and DIP flexion on its held
//! metacarpal). Its forward dynamics take a few hundred flops, against the
//! general tree's poses, node inertias, RNEA and CRBA over every node.
//!
//! Link k turns about the unit axis aₖ (fixed in its frame) by
//! θₖ = sₖ qₖ + cₖ (the skeleton's linear axis function of the free
//! coordinate qₖ); its frame before the turn is fixed in link k − 1's
//! frame (the root's for the first). Every held axis and every segment
//! between two hinges folds into these fixed offsets and into the links'
//! lumped mass properties. In world axes, with zₖ the hinge axis, oₖ the
//! link origin (on the hinge), cₖ its centre of mass, mₖ and Iₖ its mass
//! and inertia about cₖ:
//!
//! ```text
//! M_ij = s_i s_j Σ_{b ≥ max(i,j)} [ m_b (z_i × (c_b − o_i))·(z_j × (c_b − o_j)) + z_i·I_b z_j ]
//! b    = RNEA(q, q̇, q̈ = 0) with the base accelerating at −g
//! q̈    = M⁻¹ (τ − b)
//! ```
//!
//! (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, §5.3 and §6.2,
//! written with the chain's Jacobian columns sᵢ zᵢ and sᵢ zᵢ × (x − oᵢ).)
//!
//! When every hinge axis is parallel at the compile posture (a digit with
//! its MCP abduction held at zero) they stay parallel and the chain moves
//! in a plane: the same formulas then run on in-plane vectors (see
//! `Planar`), 0.42 of the general pass's time on the index finger.

use crate::skeleton::Source;
use crate::{AxisMotion, BodyError, CoordinateIndex, Skeleton};
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3};

/// The most hinges a [`SerialChain`] takes (its buffers live on the stack).
pub const MAX_LINKS: usize = 8;

/// A matrix over a chain's hinges [their units]; entries beyond the
/// chain's n × n unused.
pub type ChainMatrix = [[Real; MAX_LINKS]; MAX_LINKS];

/// One hinge and the rigid body it turns.
#[derive(Clone, Debug)]
struct Link {
    /// Rotation of the frame before the turn, in the previous link's frame.
    rotation: Mat3,
    /// Origin of this link's frame (on the hinge), in the previous link's frame [m].
    origin: Vec3,
    /// Unit hinge axis aₖ in the link frame.
    axis: Vec3,
    /// aₖ aₖᵀ and the cross-product matrix [aₖ]ₓ, for Rodrigues' formula.
    outer: Mat3,
    skew: Mat3,
    /// θ = slope·q + intercept [rad].
    slope: Real,
    intercept: Real,
    /// Position of the driving coordinate in the chain's free list.
    coordinate: usize,
    /// Lumped mass [kg], centre of mass in the link frame [m] and inertia
    /// about it in link axes [kg m²] of every segment the hinge carries
    /// before the next.
    mass: Real,
    com: Vec3,
    inertia: Mat3,
}

/// A fixed-base serial chain compiled from a skeleton at a held posture
/// (see the module documentation). Built by [`Skeleton::serial_chain`].
#[derive(Clone, Debug)]
pub struct SerialChain {
    links: Vec<Link>,
    /// The same chain in its plane when every hinge axis is parallel.
    planar: Option<Planar>,
    names: String,
}

/// Hinge axes within this angle [rad] of each other make a planar chain.
/// Their dynamics then differ from the general ones by the order of the
/// angle (relative), 1e-12: rounding.
const PARALLEL: Real = 1e-12;

/// A chain whose hinge axes are all parallel to one direction z (a
/// digit's flexion hinges, its MCP abduction held at zero) moves in the
/// plane normal to z: link k turns by the absolute angle
/// φₖ = Σ_{j ≤ k} ±θⱼ (the sign that of its axis along z), its points
/// rotate in the plane, and only in-plane components and the inertia
/// about z enter the hinge torques. With every vector in the plane (u × v
/// the scalar u₁v₂ − u₂v₁), rₖ = dφₖ/dqₖ, cᵦ and oᵢ the centres of mass
/// and hinge origins:
///
/// ```text
/// M_ij = r_i r_j Σ_{b ≥ max(i,j)} [ m_b (c_b − o_i)·(c_b − o_j) + I_b,zz ]
/// b_i  = r_i Σ_{b ≥ i} (c_b − o_i) × m_b a_b,   a_b = a(o_b) − ω_b² (c_b − o_b)
/// ```
///
/// with a(o₁) = −g (in the plane), a(oₖ₊₁) = a(oₖ) − ωₖ² (oₖ₊₁ − oₖ) and
/// ωₖ = Σ_{j ≤ k} rⱼ q̇ⱼ: the module's formulas with q̈ = 0 (no angular
/// acceleration) and zᵢ·(ω × I ω) = 0. The index finger's forward
/// dynamics take 327 ns this way against 786 ns by the general pass
/// (`cargo bench --bench dynamics -- digit/`).
#[derive(Clone, Debug)]
struct Planar {
    /// In-plane unit vectors e₁, e₂ (e₁ × e₂ = z) in the root frame.
    basis: [Vec3; 2],
    links: Vec<PlanarLink>,
}

/// One link of a [`Planar`] chain.
#[derive(Clone, Debug)]
struct PlanarLink {
    /// rₖ = dφₖ/dqₖ: the turn's slope, negated for an axis against z [1].
    rate: Real,
    /// The turn's intercept, likewise [rad].
    offset: Real,
    /// Position of the driving coordinate in the chain's free list.
    coordinate: usize,
    /// Lumped mass [kg] and its inertia about z through its centre [kg m²].
    mass: Real,
    inertia: Real,
    /// Centre of mass and the next hinge's origin (zero for the last)
    /// relative to this hinge's origin, in the plane at φₖ = 0 [m].
    com: [Real; 2],
    next: [Real; 2],
}

/// `v` (in e₁, e₂) turned in the plane by the angle of the given (sine, cosine).
fn turned(v: [Real; 2], (sin, cos): (Real, Real)) -> [Real; 2] {
    [cos * v[0] - sin * v[1], sin * v[0] + cos * v[1]]
}

/// u × v of two in-plane vectors (its component along z).
fn cross_2d(u: [Real; 2], v: [Real; 2]) -> Real {
    u[0] * v[1] - u[1] * v[0]
}

impl Planar {
    /// The chain in its plane, or None if its hinge axes are not all
    /// parallel; `frames` are the link frames (after the turn) and
    /// `theta` the turns at the compile posture.
    fn new(links: &[Link], frames: &[Iso3], theta: &[Real]) -> Option<Planar> {
        let z = frames[0].rotation * links[0].axis;
        let e1 = z
            .cross(&if z.x.abs() < 0.9 {
                Vec3::x()
            } else {
                Vec3::y()
            })
            .normalize();
        let e2 = z.cross(&e1);
        // in-plane components of a root-frame vector, turned back by φ
        let plane = |v: Vec3, phi: Real| {
            let (sin, cos) = phi.sin_cos();
            turned([v.dot(&e1), v.dot(&e2)], (-sin, cos))
        };
        let mut phi = 0.0;
        let mut out = Vec::with_capacity(links.len());
        for (k, l) in links.iter().enumerate() {
            let axis = frames[k].rotation * l.axis;
            if axis.cross(&z).norm() > PARALLEL {
                return None;
            }
            let sign = axis.dot(&z).signum();
            phi += sign * theta[k];
            let origin = frames[k].translation.vector;
            let next = frames
                .get(k + 1)
                .map_or(Vec3::zeros(), |f| f.translation.vector - origin);
            let z_link = frames[k].rotation.inverse() * z;
            out.push(PlanarLink {
                rate: sign * l.slope,
                offset: sign * l.intercept,
                coordinate: l.coordinate,
                mass: l.mass,
                inertia: z_link.dot(&(l.inertia * z_link)),
                com: plane(frames[k].rotation * l.com, phi),
                next: plane(next, phi),
            });
        }
        Some(Planar {
            basis: [e1, e2],
            links: out,
        })
    }

    /// [`SerialChain::bias_and_mass`] in the plane.
    fn bias_and_mass(
        &self,
        q: &[Real],
        qdot: &[Real],
        gravity_g: &Vec3,
        mm: &mut ChainMatrix,
    ) -> [Real; MAX_LINKS] {
        let n = self.links.len();
        let mut origin = [[0.0; 2]; MAX_LINKS];
        let mut com = [[0.0; 2]; MAX_LINKS];
        let mut force = [[0.0; 2]; MAX_LINKS];
        let mut lever = [[0.0; 2]; MAX_LINKS];
        for row in mm.iter_mut().take(n) {
            row[..n].fill(0.0);
        }
        let (mut phi, mut omega, mut o) = (0.0, 0.0, [0.0; 2]);
        let mut acc = [
            -gravity_g.dot(&self.basis[0]),
            -gravity_g.dot(&self.basis[1]),
        ];
        for (k, l) in self.links.iter().enumerate() {
            phi += l.rate * q[l.coordinate] + l.offset;
            omega += l.rate * qdot[l.coordinate];
            let turn = phi.sin_cos();
            let w2 = omega * omega;
            let d = turned(l.com, turn);
            origin[k] = o;
            com[k] = [o[0] + d[0], o[1] + d[1]];
            force[k] = [l.mass * (acc[0] - w2 * d[0]), l.mass * (acc[1] - w2 * d[1])];
            for j in 0..=k {
                lever[j] = [com[k][0] - origin[j][0], com[k][1] - origin[j][1]];
                for h in 0..=j {
                    let dot = lever[j][0] * lever[h][0] + lever[j][1] * lever[h][1];
                    mm[j][h] +=
                        self.links[j].rate * self.links[h].rate * (l.mass * dot + l.inertia);
                }
            }
            let u = turned(l.next, turn);
            acc = [acc[0] - w2 * u[0], acc[1] - w2 * u[1]];
            o = [o[0] + u[0], o[1] + u[1]];
        }
        // backward: the moment about oₖ of the forces beyond hinge k
        let mut bias = [0.0; MAX_LINKS];
        let (mut f, mut m) = ([0.0; 2], 0.0);
        for k in (0..n).rev() {
            if k + 1 < n {
                let r = [
                    origin[k + 1][0] - origin[k][0],
                    origin[k + 1][1] - origin[k][1],
                ];
                m += cross_2d(r, f);
            }
            let r = [com[k][0] - origin[k][0], com[k][1] - origin[k][1]];
            m += cross_2d(r, force[k]);
            f = [f[0] + force[k][0], f[1] + force[k][1]];
            bias[k] = self.links[k].rate * m;
        }
        bias
    }
}

impl Skeleton {
    /// The free coordinates `free` as a [`SerialChain`], every other
    /// coordinate held at its value in `q`; None if they are not one: more
    /// than [`MAX_LINKS`], a free coordinate that does not drive exactly one
    /// rotation axis by a linear function, one that is coupled or drives a
    /// coupled coordinate, or hinges that do not lie on a single path from
    /// the root. The result is valid only for postures that agree with `q`
    /// in the held coordinates.
    pub fn serial_chain(&self, q: &[Real], free: &[CoordinateIndex]) -> Option<SerialChain> {
        if free.is_empty() || free.len() > MAX_LINKS || q.len() != self.n_coordinates() {
            return None;
        }
        let driver = |c: usize| match &self.sources[c] {
            Source::Independent => c,
            Source::Coupled { independent, .. } => *independent,
        };
        // (node, position in `free`, slope, intercept, axis)
        let mut hinges = Vec::with_capacity(free.len());
        for ax in &self.axes {
            let Some(k) = free.iter().position(|c| c.0 == driver(ax.coordinate)) else {
                continue;
            };
            let Function::Linear { slope, intercept } = ax.function else {
                return None;
            };
            if ax.motion != AxisMotion::Rotation || ax.coordinate != free[k].0 {
                return None;
            }
            hinges.push((ax.node, k, slope, intercept, ax.direction));
        }
        if hinges.len() != free.len() || (0..free.len()).any(|k| !hinges.iter().any(|h| h.1 == k)) {
            return None;
        }
        hinges.sort_by_key(|h| h.0);
        // the hinge that carries a node: its nearest hinged ancestor (or itself)
        let carrier = |node: usize| -> Option<usize> {
            let mut n = Some(node);
            while let Some(i) = n {
                if let Some(h) = hinges.iter().position(|h| h.0 == i) {
                    return Some(h);
                }
                n = self.nodes[i].parent;
            }
            None
        };
        for (i, h) in hinges.iter().enumerate() {
            if self.nodes[h.0].parent.and_then(carrier) != i.checked_sub(1) {
                return None;
            }
        }
        let poses = self.poses(q).ok()?;
        let world = |i: usize| poses.nodes[hinges[i].0];
        let mut links = Vec::with_capacity(hinges.len());
        for (i, &(_, coordinate, slope, intercept, axis)) in hinges.iter().enumerate() {
            let theta = slope * q[free[coordinate].0] + intercept;
            let turn = Iso3::rotation(axis * theta);
            let previous = if i == 0 {
                Iso3::identity()
            } else {
                world(i - 1)
            };
            let before = previous.inverse() * world(i) * turn.inverse();
            let skew = axis.cross_matrix();
            links.push(Link {
                rotation: before.rotation.to_rotation_matrix().into_inner(),
                origin: before.translation.vector,
                axis,
                outer: axis * axis.transpose(),
                skew,
                slope,
                intercept,
                coordinate,
                mass: 0.0,
                com: Vec3::zeros(),
                inertia: Mat3::zeros(),
            });
        }
        // lump every segment's mass onto the hinge that carries it
        let mut parts: Vec<Vec<(Real, Vec3, Mat3)>> = vec![Vec::new(); links.len()];
        for (s, &node) in self.segment_node.iter().enumerate() {
            let m = &self.mass_properties(crate::SegmentIndex(s));
            if m.mass <= 0.0 {
                continue;
            }
            let Some(h) = carrier(node) else { continue };
            let x = world(h).inverse() * poses.nodes[node];
            let r = x.rotation.to_rotation_matrix().into_inner();
            parts[h].push((
                m.mass,
                x.transform_point(&m.com.into()).coords,
                r * m.inertia * r.transpose(),
            ));
        }
        for (link, parts) in links.iter_mut().zip(&parts) {
            let mass: Real = parts.iter().map(|p| p.0).sum();
            if mass <= 0.0 {
                continue;
            }
            let com = parts.iter().map(|p| p.1 * p.0).sum::<Vec3>() / mass;
            let inertia = parts.iter().fold(Mat3::zeros(), |acc, (m, c, i)| {
                let d = c - com;
                acc + i + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * *m
            });
            *link = Link {
                mass,
                com,
                inertia,
                ..link.clone()
            };
        }
        let names = free
            .iter()
            .map(|c| self.spec().coordinates[c.0].name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let frames: Vec<Iso3> = (0..links.len()).map(world).collect();
        let theta: Vec<Real> = links
            .iter()
            .map(|l| l.slope * q[free[l.coordinate].0] + l.intercept)
            .collect();
        let planar = Planar::new(&links, &frames, &theta);
        Some(SerialChain {
            links,
            planar,
            names,
        })
    }
}

impl SerialChain {
    /// Number of hinges (free coordinates).
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// Whether the chain has no hinge (never: [`Skeleton::serial_chain`]
    /// builds none).
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }

    /// The mass matrix M(q) [kg m²] of the free coordinates, in the order
    /// they were given (`out[i][j]`, i, j < [`SerialChain::len`]), at
    /// their angles `q` [rad].
    ///
    /// # Errors
    /// [`BodyError::Dimension`] for a `q` of the wrong length.
    pub fn mass_matrix(&self, q: &[Real]) -> Result<ChainMatrix, BodyError> {
        let n = self.links.len();
        self.check_lengths(&[("q", q.len())])?;
        let zero = [0.0; MAX_LINKS];
        let (mut lower, mut out) = ([[0.0; MAX_LINKS]; MAX_LINKS], [[0.0; MAX_LINKS]; MAX_LINKS]);
        self.bias_and_mass(q, &zero[..n], &Vec3::zeros(), &mut lower);
        self.in_given_order(&lower, &mut out);
        Ok(out)
    }

    /// The bias forces b (RNEA with q̈ = 0, the base accelerating at −g)
    /// and the lower triangle of M, both in link order.
    fn bias_and_mass(
        &self,
        q: &[Real],
        qdot: &[Real],
        gravity_g: &Vec3,
        mm: &mut ChainMatrix,
    ) -> [Real; MAX_LINKS] {
        if let Some(planar) = &self.planar {
            return planar.bias_and_mass(q, qdot, gravity_g, mm);
        }
        let n = self.links.len();
        let zero = Vec3::zeros();
        // per link, world axes: hinge axis sₖzₖ, origin, centre of mass,
        // inertia, and the RNEA's force and moment (q̈ = 0)
        let mut axis = [zero; MAX_LINKS];
        let mut origin = [zero; MAX_LINKS];
        let mut com = [zero; MAX_LINKS];
        let mut inertia = [Mat3::zeros(); MAX_LINKS];
        let mut force = [zero; MAX_LINKS];
        let mut moment = [zero; MAX_LINKS];
        let (mut w, mut o) = (Mat3::identity(), zero);
        // angular velocity, angular acceleration, origin acceleration
        let (mut omega, mut alpha, mut acc) = (zero, zero, -gravity_g);
        for (k, l) in self.links.iter().enumerate() {
            let theta = l.slope * q[l.coordinate] + l.intercept;
            let (sin, cos) = theta.sin_cos();
            let turn = l.outer + (Mat3::identity() - l.outer) * cos + l.skew * sin;
            let before = w * l.rotation;
            let ok = o + w * l.origin;
            let r = ok - o;
            acc += alpha.cross(&r) + omega.cross(&omega.cross(&r));
            let z = before * l.axis * l.slope;
            let spin = z * qdot[l.coordinate];
            alpha += omega.cross(&spin);
            omega += spin;
            w = before * turn;
            o = ok;
            let d = w * l.com;
            let a_com = acc + alpha.cross(&d) + omega.cross(&omega.cross(&d));
            let i = w * l.inertia * w.transpose();
            axis[k] = z;
            origin[k] = ok;
            com[k] = ok + d;
            inertia[k] = i;
            force[k] = a_com * l.mass;
            moment[k] = i * alpha + omega.cross(&(i * omega)) + d.cross(&force[k]);
        }
        // backward: the force and moment (about oₖ) each hinge transmits
        let mut bias = [0.0; MAX_LINKS];
        let (mut f, mut m) = (zero, zero);
        for k in (0..n).rev() {
            if k + 1 < n {
                m += (origin[k + 1] - origin[k]).cross(&f);
            }
            m += moment[k];
            f += force[k];
            bias[k] = axis[k].dot(&m);
        }
        // mass matrix from the Jacobian columns (lower triangle)
        for row in mm.iter_mut().take(n) {
            row[..n].fill(0.0);
        }
        for b in 0..n {
            let (mass, c, i) = (self.links[b].mass, com[b], &inertia[b]);
            let mut lin = [zero; MAX_LINKS];
            let mut ang = [zero; MAX_LINKS];
            for j in 0..=b {
                lin[j] = axis[j].cross(&(c - origin[j]));
                ang[j] = i * axis[j];
            }
            for j in 0..=b {
                for k in 0..=j {
                    mm[j][k] += mass * lin[j].dot(&lin[k]) + axis[k].dot(&ang[j]);
                }
            }
        }
        bias
    }

    /// q̈ [rad/s²] of the free coordinates, in the order they were given, at
    /// their angles `q` [rad], speeds `qdot` [rad/s] and generalised forces
    /// `tau` [N m], gravity `gravity_g` [m/s²] in the root frame.
    ///
    /// # Errors
    /// As [`SerialChain::forward_dynamics_and_mass`].
    pub fn forward_dynamics(
        &self,
        q: &[Real],
        qdot: &[Real],
        tau: &[Real],
        gravity_g: &Vec3,
        qddot: &mut [Real],
    ) -> Result<(), BodyError> {
        self.dynamics(q, qdot, tau, gravity_g, qddot, None)
    }

    /// q̈ [rad/s²] of the free coordinates, in the order they were given, at
    /// their angles `q` [rad], speeds `qdot` [rad/s] and generalised forces
    /// `tau` [N m], gravity `gravity_g` [m/s²] in the root frame, and the
    /// mass matrix M(q) there into `mass` as [`SerialChain::mass_matrix`]
    /// gives it (its first n × n entries).
    ///
    /// # Errors
    /// [`BodyError::Dimension`] for inputs of the wrong length,
    /// [`BodyError::SingularMassMatrix`] if a hinge moves no mass,
    /// [`BodyError::NonFinite`] for a non-finite result.
    pub fn forward_dynamics_and_mass(
        &self,
        q: &[Real],
        qdot: &[Real],
        tau: &[Real],
        gravity_g: &Vec3,
        qddot: &mut [Real],
        mass: &mut ChainMatrix,
    ) -> Result<(), BodyError> {
        self.dynamics(q, qdot, tau, gravity_g, qddot, Some(mass))
    }

    /// The generalised forces τ = M(q) q̈ + b(q, q̇) [N m] of the free
    /// coordinates, in the order they were given, into `tau`, at their
    /// angles `q` [rad], speeds `qdot` [rad/s] and accelerations `qddot`
    /// [rad/s²], gravity `gravity_g` [m/s²] in the root frame: the inverse
    /// of [`SerialChain::forward_dynamics`].
    ///
    /// # Errors
    /// [`BodyError::Dimension`] for inputs of the wrong length,
    /// [`BodyError::NonFinite`] for a non-finite result.
    pub fn inverse_dynamics(
        &self,
        q: &[Real],
        qdot: &[Real],
        qddot: &[Real],
        gravity_g: &Vec3,
        tau: &mut [Real],
    ) -> Result<(), BodyError> {
        self.check_lengths(&[
            ("q", q.len()),
            ("qdot", qdot.len()),
            ("qddot", qddot.len()),
            ("tau", tau.len()),
        ])?;
        let mut mm = [[0.0; MAX_LINKS]; MAX_LINKS];
        let bias = self.bias_and_mass(q, qdot, gravity_g, &mut mm);
        for (i, li) in self.links.iter().enumerate() {
            // M from its lower triangle, in link order
            let t = self.links.iter().enumerate().fold(bias[i], |t, (k, lk)| {
                t + if k <= i { mm[i][k] } else { mm[k][i] } * qddot[lk.coordinate]
            });
            if !t.is_finite() {
                return Err(BodyError::NonFinite {
                    what: format!("the generalised forces of {}", self.names),
                });
            }
            tau[li.coordinate] = t;
        }
        Ok(())
    }

    /// [`SerialChain::forward_dynamics`], M into `mass` when given.
    fn dynamics(
        &self,
        q: &[Real],
        qdot: &[Real],
        tau: &[Real],
        gravity_g: &Vec3,
        qddot: &mut [Real],
        mass: Option<&mut ChainMatrix>,
    ) -> Result<(), BodyError> {
        let n = self.links.len();
        self.check_lengths(&[
            ("q", q.len()),
            ("qdot", qdot.len()),
            ("tau", tau.len()),
            ("qddot", qddot.len()),
        ])?;
        let mut mm = [[0.0; MAX_LINKS]; MAX_LINKS];
        let bias = self.bias_and_mass(q, qdot, gravity_g, &mut mm);
        if let Some(mass) = mass {
            self.in_given_order(&mm, mass);
        }
        // Cholesky M = L Lᵀ in place, then the two triangular solves
        let mut x = [0.0; MAX_LINKS];
        for (k, l) in self.links.iter().enumerate() {
            x[k] = tau[l.coordinate] - bias[k];
        }
        for j in 0..n {
            let mut d = mm[j][j];
            for k in 0..j {
                d -= mm[j][k] * mm[j][k];
            }
            if d.is_nan() || d <= 0.0 {
                return Err(BodyError::SingularMassMatrix {
                    coordinates: self.names.clone(),
                });
            }
            let d = d.sqrt();
            mm[j][j] = d;
            for i in j + 1..n {
                let mut s = mm[i][j];
                for k in 0..j {
                    s -= mm[i][k] * mm[j][k];
                }
                mm[i][j] = s / d;
            }
        }
        for i in 0..n {
            for k in 0..i {
                x[i] -= mm[i][k] * x[k];
            }
            x[i] /= mm[i][i];
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                x[i] -= mm[k][i] * x[k];
            }
            x[i] /= mm[i][i];
        }
        for (k, l) in self.links.iter().enumerate() {
            if !x[k].is_finite() {
                return Err(BodyError::NonFinite {
                    what: format!("the accelerations of {}", self.names),
                });
            }
            qddot[l.coordinate] = x[k];
        }
        Ok(())
    }

    /// [`BodyError::Dimension`] for the first input whose length is not
    /// the chain's.
    fn check_lengths(&self, inputs: &[(&'static str, usize)]) -> Result<(), BodyError> {
        let expected = self.links.len();
        match inputs.iter().find(|(_, got)| *got != expected) {
            Some(&(what, got)) => Err(BodyError::Dimension {
                what,
                got,
                expected,
            }),
            None => Ok(()),
        }
    }

    /// The full matrix into `out` (its first n × n entries) in the free
    /// coordinates' order from its lower triangle in link order.
    fn in_given_order(&self, lower: &ChainMatrix, out: &mut ChainMatrix) {
        for (i, a) in self.links.iter().enumerate() {
            for (j, b) in self.links.iter().enumerate() {
                out[a.coordinate][b.coordinate] = if j <= i { lower[i][j] } else { lower[j][i] };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AxisSpec, CoordinateSpec, JointSpec, MassSpec, SegmentSpec, SkeletonSpec};

    fn cuboid(name: &str, length: Real) -> SegmentSpec {
        SegmentSpec::new(
            name,
            MassSpec::Cuboid {
                length,
                width: 0.018,
                depth: 0.014,
                density: 1100.0,
            },
        )
    }

    fn joint(name: &str, parent: &str, child: &str, at: Iso3, axes: Vec<AxisSpec>) -> JointSpec {
        JointSpec {
            name: name.into(),
            parent: parent.into(),
            child: child.into(),
            frame_in_parent: at,
            frame_in_child: Iso3::translation(0.001, -0.002, 0.0005),
            axes,
        }
    }

    /// Three hinges with skewed axes, offsets rotated, a held axis before
    /// the first, a constant translation and a non-unit slope, and a held
    /// side branch carried by the first; `planar`: the hinge axes and the
    /// rotations between them about one direction instead (the second
    /// hinge's axis against it), the offsets out of the plane kept.
    fn skeleton(planar: bool) -> Skeleton {
        let (axis1, axis2, axis3, turn2) = if planar {
            (Vec3::z(), -Vec3::z(), Vec3::z(), Vec3::new(0.0, 0.0, 0.1))
        } else {
            (
                Vec3::new(0.1, 0.2, 1.0),
                Vec3::new(1.0, 0.1, 0.0),
                Vec3::new(0.0, 0.3, 1.0),
                Vec3::new(0.0, 0.1, 0.0),
            )
        };
        let slope = |direction: Vec3, c: &str, slope: Real, intercept: Real| AxisSpec {
            function: Function::Linear { slope, intercept },
            ..AxisSpec::rotation(direction, c)
        };
        let spec = SkeletonSpec {
            segments: vec![
                SegmentSpec::new("base", MassSpec::None),
                cuboid("s1", 0.045),
                cuboid("s2", 0.028),
                cuboid("s3", 0.02),
                cuboid("side", 0.03),
            ],
            joints: vec![
                joint(
                    "j1",
                    "base",
                    "s1",
                    Iso3::new(Vec3::new(0.01, 0.02, 0.0), Vec3::new(0.3, 0.0, 0.1)),
                    vec![
                        AxisSpec::rotation(Vec3::z(), "abd1"),
                        AxisSpec::rotation(axis1, "flex1"),
                    ],
                ),
                joint(
                    "j2",
                    "s1",
                    "s2",
                    Iso3::new(Vec3::new(0.0, -0.045, 0.003), turn2),
                    vec![slope(axis2, "flex2", -0.8, 0.2)],
                ),
                joint(
                    "j3",
                    "s2",
                    "s3",
                    Iso3::translation(0.0, -0.028, 0.0),
                    vec![
                        AxisSpec {
                            motion: AxisMotion::Translation,
                            direction: Vec3::y(),
                            coordinate: String::new(),
                            function: Function::Constant { value: 0.002 },
                        },
                        AxisSpec::rotation(axis3, "flex3"),
                    ],
                ),
                joint(
                    "j4",
                    "s1",
                    "side",
                    Iso3::translation(0.01, -0.02, 0.0),
                    vec![AxisSpec::rotation(Vec3::x(), "side")],
                ),
            ],
            coordinates: ["abd1", "flex1", "flex2", "flex3", "side"]
                .iter()
                .map(|c| CoordinateSpec::rotational(c, [-3.0, 3.0]))
                .collect(),
            couplers: vec![],
            landmarks: vec![],
        };
        Skeleton::new(spec).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Both chains, the skewed one by the general pass and the planar one
    /// by its plane's, against the tree's dynamics.
    #[test]
    fn the_chain_agrees_with_the_tree_dynamics() {
        for planar in [false, true] {
            let (worst, worst_mass, worst_tau) = chain_against_tree(planar);
            assert!(
                worst < 1e-10,
                "planar {planar}: largest relative difference {worst:e}"
            );
            assert!(
                worst_tau < 1e-12,
                "planar {planar}: inverse dynamics: {worst_tau:e}"
            );
            assert!(
                worst_mass < 1e-12,
                "planar {planar}: mass matrix: {worst_mass:e}"
            );
        }
    }

    /// The largest relative differences of q̈ and M between the chain of
    /// [`skeleton`] and the tree, over 20 postures, and of the chain's
    /// inverse dynamics at the tree's q̈ from the forces that drove it
    /// (relative to the largest).
    fn chain_against_tree(planar: bool) -> (Real, Real, Real) {
        let sk = skeleton(planar);
        let c = |n: &str| sk.coordinate(n).unwrap_or_else(|| panic!("{n}"));
        // out of tree order: the results come back in this order
        let free = [c("flex3"), c("flex1"), c("flex2")];
        let held = [c("abd1"), c("side")];
        let g = Vec3::new(0.5, -9.81, 1.2);
        let (mut worst, mut worst_mass, mut worst_tau): (Real, Real, Real) = (0.0, 0.0, 0.0);
        for k in 0..20 {
            let x = k as Real;
            let mut q = vec![0.0; 5];
            q[held[0].0] = 0.2 - 0.03 * x;
            q[held[1].0] = 0.4;
            let chain = sk
                .serial_chain(&q, &free)
                .unwrap_or_else(|| panic!("not a chain"));
            assert_eq!(chain.planar.is_some(), planar);
            let (mut u, mut tau) = (vec![0.0; 5], vec![0.0; 5]);
            let (mut qf, mut uf, mut tf) = ([0.0; 3], [0.0; 3], [0.0; 3]);
            for (i, f) in free.iter().enumerate() {
                let y = x + i as Real;
                qf[i] = (0.7 * y).sin();
                uf[i] = 3.0 * (1.3 * y).cos();
                tf[i] = 0.01 * (0.4 * y).sin();
                q[f.0] = qf[i];
                u[f.0] = uf[i];
                tau[f.0] = tf[i];
            }
            let prescribed: Vec<_> = held.iter().map(|h| (*h, 0.0)).collect();
            let tree = sk
                .forward_dynamics_prescribed(&q, &u, &tau, &g, &prescribed)
                .unwrap_or_else(|e| panic!("{e}"));
            let mut qdd = [0.0; 3];
            chain
                .forward_dynamics(&qf, &uf, &tf, &g, &mut qdd)
                .unwrap_or_else(|e| panic!("{e}"));
            for (i, f) in free.iter().enumerate() {
                let expected = tree.qddot[f.0];
                worst = worst.max((qdd[i] - expected).abs() / expected.abs().max(1.0));
            }
            let tree_qdd: Vec<Real> = free.iter().map(|f| tree.qddot[f.0]).collect();
            let mut ti = [0.0; 3];
            chain
                .inverse_dynamics(&qf, &uf, &tree_qdd, &g, &mut ti)
                .unwrap_or_else(|e| panic!("{e}"));
            let largest = tf.iter().fold(0.0, |m: Real, t| m.max(t.abs()));
            for (t, e) in ti.iter().zip(&tf) {
                worst_tau = worst_tau.max((t - e).abs() / largest);
            }
            // the tree's mass matrix with the held coordinates' rows and
            // columns struck out
            let m = sk.mass_matrix(&sk.poses(&q).unwrap_or_else(|e| panic!("{e}")));
            let mc = chain.mass_matrix(&qf).unwrap_or_else(|e| panic!("{e}"));
            for (i, a) in free.iter().enumerate() {
                for (j, b) in free.iter().enumerate() {
                    let scale = m[(a.0, a.0)];
                    worst_mass = worst_mass.max((mc[i][j] - m[(a.0, b.0)]).abs() / scale);
                }
            }
        }
        (worst, worst_mass, worst_tau)
    }

    #[test]
    fn branches_couplings_and_translations_are_no_chain() {
        let sk = skeleton(false);
        let c = |n: &str| sk.coordinate(n).unwrap_or_else(|| panic!("{n}"));
        let q = vec![0.1; 5];
        // two hinges carried by the held s1: not one path
        assert!(sk.serial_chain(&q, &[c("flex2"), c("side")]).is_none());
        assert!(
            sk.serial_chain(&q, &[c("flex1"), c("flex2"), c("side")])
                .is_none()
        );
        assert!(sk.serial_chain(&q, &[]).is_none());
        assert!(sk.serial_chain(&q[..4], &[c("flex1")]).is_none());
        assert!(sk.serial_chain(&q, &[c("flex1"), c("flex2")]).is_some());
    }

    #[test]
    fn wrong_lengths_are_errors() {
        let sk = skeleton(false);
        let c = |n: &str| sk.coordinate(n).unwrap_or_else(|| panic!("{n}"));
        let chain = sk
            .serial_chain(&[0.0; 5], &[c("flex1"), c("flex2")])
            .unwrap_or_else(|| panic!("not a chain"));
        let mut out = [0.0; 2];
        let e = chain.forward_dynamics(&[0.0; 2], &[0.0; 3], &[0.0; 2], &Vec3::zeros(), &mut out);
        assert!(
            matches!(e, Err(BodyError::Dimension { what: "qdot", .. })),
            "{e:?}"
        );
        let e = chain.mass_matrix(&[0.0; 3]);
        assert!(
            matches!(e, Err(BodyError::Dimension { what: "q", .. })),
            "{e:?}"
        );
    }
}
