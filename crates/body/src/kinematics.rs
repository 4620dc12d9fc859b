//! Forward kinematics and Jacobians.
//!
//! `(q) => (x_gb for every frame, S for every axis)`: one pass from the root.
//! ```text
//! x_g,n = x_g,parent · offset_n · A_n(a_n)
//! S_n   = (u, p × u) for rotation, (0, u) for translation, in G at its origin
//! ```

use crate::error::BodyError;
use crate::skeleton::{AxisMotion, CoordinateIndex, LandmarkIndex, SegmentIndex, Skeleton, Source};
use digitus_math::spatial::Motion;
use digitus_math::{DMat, Iso3, IsoMat3, Real, Unit3, Vec3, iso_mat};
use nalgebra::{Translation3, UnitQuaternion};

/// Where node `i` belongs in `open` (sorted by node index): after every
/// entry of index ≤ i (searched from the end, where a path's next load
/// usually goes).
fn sorted_position(open: &[(usize, Vec3, Vec3)], i: usize) -> usize {
    let mut at = open.len();
    while at > 0 && open[at - 1].0 > i {
        at -= 1;
    }
    at
}

/// Nodes with a pending load that [`Skeleton::add_points_jacobian_transpose`]
/// tracks without allocating (beyond: a pass over the whole tree).
const OPEN_NODES: usize = 8;

/// World poses of a skeleton at one posture.
#[derive(Clone, Debug, Default)]
pub struct Poses {
    /// The posture, couplers applied [rad|m].
    pub(crate) q: Vec<Real>,
    /// World pose of every node.
    pub(crate) nodes: Vec<Iso3>,
    /// World pose of every segment frame with its rotation as a matrix, for
    /// the many points mapped by it.
    pub(crate) segments: Vec<IsoMat3>,
    /// World motion subspace of every axis.
    pub(crate) subspace: Vec<Motion>,
    /// (a, ∂a/∂q, ∂²a/∂q², independent coordinate) of every axis.
    pub(crate) axis: Vec<(Real, Real, Real, usize)>,
}

impl Poses {
    /// The posture these poses belong to (dependent coordinates filled in).
    pub fn q(&self) -> &[Real] {
        &self.q
    }
}

impl Skeleton {
    /// Forward kinematics at posture `q` (one value per coordinate, rad or m;
    /// dependent coordinates are recomputed from their couplers).
    pub fn poses(&self, q: &[Real]) -> Result<Poses, BodyError> {
        let mut poses = Poses::default();
        self.poses_into(q, &mut poses)?;
        Ok(poses)
    }

    /// [`Self::poses`] written into `poses`, whose buffers are reused (no
    /// allocation once they have the skeleton's sizes): x_g,n for every
    /// node (and for every segment frame as an [`IsoMat3`]), S for every
    /// axis. On error `poses` is left unchanged.
    pub fn poses_into(&self, q: &[Real], poses: &mut Poses) -> Result<(), BodyError> {
        self.check_input("q", q)?;
        let Poses {
            q: qc,
            nodes,
            segments,
            subspace,
            axis,
        } = poses;
        qc.clear();
        qc.extend_from_slice(q);
        self.apply_couplers(qc);
        self.axis_values_into(qc, axis);
        nodes.clear();
        nodes.reserve(self.nodes.len());
        subspace.clear();
        subspace.resize(self.axes.len(), Motion::zero());
        for node in &self.nodes {
            let before = match node.parent {
                Some(p) => nodes[p] * node.offset,
                None => node.offset,
            };
            let pose = match node.axis {
                None => before,
                Some(k) => {
                    let ax = &self.axes[k];
                    let a = axis[k].0;
                    let u_g = before.rotation * ax.direction;
                    let p_g = before.translation.vector;
                    match ax.motion {
                        AxisMotion::Rotation => {
                            subspace[k] = Motion::revolute(u_g, p_g);
                            let r = UnitQuaternion::from_axis_angle(
                                &Unit3::new_unchecked(ax.direction),
                                a,
                            );
                            before * Iso3::from_parts(Translation3::identity(), r)
                        }
                        AxisMotion::Translation => {
                            subspace[k] = Motion::prismatic(u_g);
                            before
                                * Iso3::from_parts(
                                    Translation3::from(ax.direction * a),
                                    UnitQuaternion::identity(),
                                )
                        }
                    }
                }
            };
            nodes.push(pose);
        }
        segments.clear();
        segments.extend(self.segment_node.iter().map(|&n| iso_mat(&nodes[n])));
        Ok(())
    }

    /// World pose of a segment frame, x_gb.
    #[inline]
    pub fn segment_pose(&self, poses: &Poses, s: SegmentIndex) -> Iso3 {
        poses.nodes[self.segment_node[s.0]]
    }

    /// World position of a landmark [m].
    pub fn landmark_position(&self, poses: &Poses, l: LandmarkIndex) -> Vec3 {
        self.point_position(
            poses,
            self.landmark_segment(l),
            &self.landmarks()[l.0].position,
        )
    }

    /// World pose of a segment frame with its rotation as a matrix,
    /// x_gb = (R_gb, t_gb) (see [`IsoMat3`]).
    #[inline]
    pub fn segment_frame<'p>(&self, poses: &'p Poses, s: SegmentIndex) -> &'p IsoMat3 {
        &poses.segments[s.0]
    }

    /// World position of a point given in a segment frame [m],
    /// p_g = R_gb p_b + t_gb.
    #[inline]
    pub fn point_position(&self, poses: &Poses, s: SegmentIndex, p_b: &Vec3) -> Vec3 {
        (poses.segments[s.0] * nalgebra::Point3::from(*p_b)).coords
    }

    /// World centre of mass of a segment [m].
    pub fn segment_com(&self, poses: &Poses, s: SegmentIndex) -> Vec3 {
        self.point_position(poses, s, &self.mass_properties(s).com)
    }

    /// The free coordinates that move any of `segments` relative to the
    /// others: those of the joints on the tree paths between them (a coupled
    /// coordinate counts as its independent one). For a muscle, the
    /// coordinates it crosses.
    pub fn coordinates_between(&self, segments: &[SegmentIndex]) -> Vec<CoordinateIndex> {
        let sets: Vec<Vec<usize>> = segments.iter().map(|s| self.ancestor_axes(*s)).collect();
        let mut out: Vec<CoordinateIndex> = Vec::new();
        for set in &sets {
            for k in set {
                // an axis above every segment moves them all together
                if sets.iter().all(|other| other.contains(k)) {
                    continue;
                }
                let c = match &self.sources[self.axes[*k].coordinate] {
                    Source::Independent => self.axes[*k].coordinate,
                    Source::Coupled { independent, .. } => *independent,
                };
                if !out.contains(&CoordinateIndex(c)) {
                    out.push(CoordinateIndex(c));
                }
            }
        }
        out.sort_by_key(|c| c.0);
        out
    }

    /// Axes on the path from the root to segment `s`.
    pub(crate) fn ancestor_axes(&self, s: SegmentIndex) -> Vec<usize> {
        let mut out = Vec::new();
        let mut n = Some(self.segment_node[s.0]);
        while let Some(i) = n {
            if let Some(k) = self.nodes[i].axis {
                out.push(k);
            }
            n = self.nodes[i].parent;
        }
        out
    }

    /// Spatial Jacobian of segment `s` (6 × n_coordinates): rows 0-2 map q̇ to
    /// the angular velocity ω [rad/s], rows 3-5 to the velocity of the body
    /// point at the world origin, v_O [m/s], both in G. Columns of dependent
    /// coordinates are zero (their motion is folded into the independent one).
    pub fn spatial_jacobian(&self, poses: &Poses, s: SegmentIndex) -> DMat {
        let mut j = DMat::zeros(6, self.n_coordinates());
        for k in self.ancestor_axes(s) {
            let (_, da, _, c) = poses.axis[k];
            let sk = poses.subspace[k].scale(da);
            for r in 0..3 {
                j[(r, c)] += sk.angular[r];
                j[(r + 3, c)] += sk.linear[r];
            }
        }
        j
    }

    /// Add Σᵢ Jᵢᵀwᵢ to `grad` for vectors wᵢ at points pᵢ of segments sᵢ
    /// (ground frame [m]; Jᵢ the point's Jacobian): grad_c += Σᵢ wᵢ·∂pᵢ/∂q_c.
    /// One pass up the tree: each node collects the sum F = Σ wᵢ and the
    /// moment M = Σ pᵢ × wᵢ of everything it carries, and each axis, with
    /// spatial motion (ω, v_O) per unit coordinate rate, adds ω·M + v_O·F
    /// (since w·(v_O + ω × p) = v_O·w + ω·(p × w)). The pass visits only
    /// the nodes between the points' segments and the root, deepest first
    /// (a path loads a few segments of the tree): O(points + depth ×
    /// segments loaded), against O(points × depth) for the Jacobians one by
    /// one: the hot loop of moment arms, a path's length gradient.
    pub fn add_points_jacobian_transpose(
        &self,
        poses: &Poses,
        points: impl IntoIterator<Item = (SegmentIndex, Vec3, Vec3)>,
        grad: &mut [Real],
    ) {
        // (node, F, M) of the nodes with a load not yet passed up, sorted
        // by node index; parents precede their children in `nodes`, so the
        // last entry carries its whole subtree once every deeper entry has
        // been passed up to it
        let mut open = [(0usize, Vec3::zeros(), Vec3::zeros()); OPEN_NODES];
        let mut len = 0;
        // open[at] is the load of the last point's node, held in (f, m)
        // while the next points are on the same node
        let (mut at, mut f, mut m) = (usize::MAX, Vec3::zeros(), Vec3::zeros());
        let mut points = points.into_iter();
        while let Some((s, p, w)) = points.next() {
            let i = self.segment_node[s.0];
            if at < len && open[at].0 == i {
                f += w;
                m += p.cross(&w);
                continue;
            }
            if at < len {
                open[at].1 = f;
                open[at].2 = m;
            }
            let k = sorted_position(&open[..len], i);
            if k > 0 && open[k - 1].0 == i {
                at = k - 1;
                f = open[at].1 + w;
                m = open[at].2 + p.cross(&w);
                continue;
            }
            if len == OPEN_NODES {
                // loads on many nodes: the whole tree at once
                let collected = open.iter().map(|e| (e.0, e.1, e.2));
                return self.add_loads_dense(poses, collected, (i, p, w), points, grad);
            }
            if k < len {
                open[k..=len].rotate_right(1);
            }
            open[k].0 = i;
            len += 1;
            (at, f, m) = (k, w, p.cross(&w));
        }
        if at < len {
            open[at].1 = f;
            open[at].2 = m;
        }
        // pass the loads up, the deepest first: it rides up in (i, f, m)
        // while it stays the deepest
        while len > 0 {
            len -= 1;
            let (mut i, f, m) = open[len];
            loop {
                self.add_axis_load(poses, i, &f, &m, grad);
                let Some(p) = self.nodes[i].parent else {
                    break;
                };
                match len.checked_sub(1).map(|t| open[t].0) {
                    // into the parent's load, which goes next
                    Some(d) if d == p => {
                        open[len - 1].1 += f;
                        open[len - 1].2 += m;
                        break;
                    }
                    // a deeper load goes first: this one waits at the parent
                    Some(d) if d > p => {
                        let k = sorted_position(&open[..len], p);
                        if k > 0 && open[k - 1].0 == p {
                            open[k - 1].1 += f;
                            open[k - 1].2 += m;
                        } else {
                            open[k..=len].rotate_right(1);
                            open[k] = (p, f, m);
                            len += 1;
                        }
                        break;
                    }
                    _ => i = p,
                }
            }
        }
    }

    /// grad_c += ∂a/∂q (ω·M + v_O·F) for the axis moving node `i`, if any.
    #[inline]
    fn add_axis_load(&self, poses: &Poses, i: usize, f: &Vec3, m: &Vec3, grad: &mut [Real]) {
        if let Some(k) = self.nodes[i].axis {
            let (_, da, _, c) = poses.axis[k];
            let sv = &poses.subspace[k];
            grad[c] += da * (sv.angular.dot(m) + sv.linear.dot(f));
        }
    }

    /// [`Self::add_points_jacobian_transpose`] over the whole tree, for
    /// loads on more than `OPEN_NODES` nodes: the loads collected so far,
    /// the point that did not fit and the points still to come.
    fn add_loads_dense(
        &self,
        poses: &Poses,
        collected: impl Iterator<Item = (usize, Vec3, Vec3)>,
        next: (usize, Vec3, Vec3),
        rest: impl Iterator<Item = (SegmentIndex, Vec3, Vec3)>,
        grad: &mut [Real],
    ) {
        let n = self.nodes.len();
        let mut force = vec![Vec3::zeros(); n];
        let mut moment = vec![Vec3::zeros(); n];
        for (i, f, m) in collected {
            force[i] = f;
            moment[i] = m;
        }
        let (i, p, w) = next;
        force[i] += w;
        moment[i] += p.cross(&w);
        for (s, p, w) in rest {
            let i = self.segment_node[s.0];
            force[i] += w;
            moment[i] += p.cross(&w);
        }
        for i in (0..n).rev() {
            self.add_axis_load(poses, i, &force[i], &moment[i], grad);
            if let Some(p) = self.nodes[i].parent {
                let (f, m) = (force[i], moment[i]);
                force[p] += f;
                moment[p] += m;
            }
        }
    }

    /// Jacobian of a point fixed on segment `s` (3 × n_coordinates):
    /// ṗ_g = J q̇, p given in the segment frame [m].
    pub fn point_jacobian(&self, poses: &Poses, s: SegmentIndex, p_b: &Vec3) -> DMat {
        let p = self.point_position(poses, s, p_b);
        let mut j = DMat::zeros(3, self.n_coordinates());
        for (c, v) in self.point_velocities(poses, s, p) {
            for r in 0..3 {
                j[(r, c)] += v[r];
            }
        }
        j
    }

    /// The columns of the Jacobian of a point fixed on segment `s` at world
    /// position `p` [m], one for each axis between the segment and the
    /// root: (independent coordinate c, ∂p/∂q_c = ∂a/∂q_c (v_O + ω × p)
    /// [m/rad or m/m]); a coordinate that drives several axes comes once
    /// for each (their columns add).
    pub fn point_velocities<'a>(
        &'a self,
        poses: &'a Poses,
        s: SegmentIndex,
        p: Vec3,
    ) -> impl Iterator<Item = (usize, Vec3)> + 'a {
        // the axes from the segment up to the root (as ancestor_axes)
        let mut n = Some(self.segment_node[s.0]);
        std::iter::from_fn(move || {
            while let Some(i) = n {
                n = self.nodes[i].parent;
                if let Some(k) = self.nodes[i].axis {
                    let (_, da, _, c) = poses.axis[k];
                    return Some((c, poses.subspace[k].point_velocity(&p) * da));
                }
            }
            None
        })
    }
}
