//! Every muscle's geometry at one posture into reusable buffers.
//!
//! ```text
//! (CompiledModel, Poses, GeometryBuffers) => per muscle: L [m], r = −∂L/∂q [m], path state
//! ```
//! The obstacles of different muscles that ride on one segment in one frame
//! (the crossings of one joint) share their world frame
//! x_g,obstacle = x_g,segment · frame (rotations as matrices, which map the
//! wrap's points), computed once a posture; the buffers
//! keep their memory between postures, never a result.

use crate::model::{CompiledModel, MuscleGeometry};
use digitus_body::{Poses, SegmentIndex};
use digitus_math::{Iso3, IsoMat3, Real, iso_mat};
use digitus_path::{Path, PathError, PathState, tendon_point};

/// The obstacle frames of a compiled model's muscles, each distinct
/// (segment, frame) once.
#[derive(Clone, Debug, Default)]
pub(crate) struct FramePlan {
    /// The distinct (segment, frame in the segment) pairs, with the frame
    /// as a matrix (`iso_mat`).
    unique: Vec<(SegmentIndex, Iso3, IsoMat3)>,
    /// For each obstacle of every muscle, in order: its entry of `unique`.
    which: Vec<usize>,
    /// Muscle m's obstacles are `which[offsets[m]..offsets[m + 1]]`.
    offsets: Vec<usize>,
}

impl FramePlan {
    /// The plan of the muscles' paths.
    pub(crate) fn new<'a>(paths: impl Iterator<Item = &'a Path>) -> FramePlan {
        let mut plan = FramePlan {
            offsets: vec![0],
            ..FramePlan::default()
        };
        for path in paths {
            for o in &path.obstacles {
                let (s, frame) = (o.obstacle.segment, o.obstacle.frame);
                let u = match plan.unique.iter().position(|k| (k.0, k.1) == (s, frame)) {
                    Some(u) => u,
                    None => {
                        plan.unique.push((s, frame, iso_mat(&frame)));
                        plan.unique.len() - 1
                    }
                };
                plan.which.push(u);
            }
            plan.offsets.push(plan.which.len());
        }
        plan
    }
}

/// Reusable buffers of [`CompiledModel::muscles_geometry_into`]: every
/// muscle's geometry and the obstacles' world frames. After the first
/// posture an evaluation allocates nothing (but for muscles that originate
/// on a tendon); nothing computed at one posture is read at another.
#[derive(Clone, Debug, Default)]
pub struct GeometryBuffers {
    /// The geometry of every muscle, in the model's order.
    geometries: Vec<MuscleGeometry>,
    /// World frames of the plan's distinct obstacle frames.
    world: Vec<IsoMat3>,
    /// World frames of every muscle's obstacles, in order.
    frames: Vec<IsoMat3>,
    /// Muscle m's obstacle frames start at `starts[m]` in `frames`.
    starts: Vec<usize>,
    /// Muscles evaluated at this posture.
    done: Vec<bool>,
    /// A host path evaluated from its own origin (a host that originates
    /// on a tendon itself).
    host: PathState,
}

impl GeometryBuffers {
    /// The geometries of the last evaluation, in the model's order.
    pub fn geometries(&self) -> &[MuscleGeometry] {
        &self.geometries
    }

    /// The geometries of the last evaluation, taken out of the buffers.
    pub fn into_geometries(self) -> Vec<MuscleGeometry> {
        self.geometries
    }

    /// The world frames of every muscle's obstacles at `poses`: from the
    /// model's plan where a muscle's obstacles are still those it was
    /// compiled with, else computed for the obstacle.
    fn prepare(&mut self, model: &CompiledModel, poses: &Poses) {
        let sk = &model.skeleton;
        let plan = &model.frame_plan;
        self.world.clear();
        // as Path::evaluate_into computes them (bit for bit)
        for (s, _, frame) in &plan.unique {
            self.world.push(sk.segment_frame(poses, *s) * frame);
        }
        self.frames.clear();
        self.starts.clear();
        for (m, mp) in model.muscles.iter().enumerate() {
            self.starts.push(self.frames.len());
            let obstacles = &mp.path.obstacles;
            let planned = match plan.offsets.get(m..m + 2) {
                Some(&[a, b]) if b - a == obstacles.len() => &plan.which[a..b],
                _ => &[],
            };
            for (j, po) in obstacles.iter().enumerate() {
                let o = &po.obstacle;
                let x = match planned.get(j).map(|&u| (u, &plan.unique[u])) {
                    Some((u, (s, frame, _))) if *s == o.segment && *frame == o.frame => {
                        self.world[u]
                    }
                    _ => sk.segment_frame(poses, o.segment) * iso_mat(&o.frame),
                };
                self.frames.push(x);
            }
        }
        self.starts.push(self.frames.len());
    }
}

impl CompiledModel {
    /// [`muscles_geometry`](Self::muscles_geometry) into `buffers`, whose
    /// memory is reused: L [m] and r = −∂L/∂q [m] of every muscle, in the
    /// model's order, each path evaluated once (obstacle world frames
    /// shared between muscles), the same numbers bit for bit.
    pub fn muscles_geometry_into<'b>(
        &self,
        poses: &Poses,
        buffers: &'b mut GeometryBuffers,
    ) -> Result<&'b [MuscleGeometry], PathError> {
        self.geometries_into(poses, buffers, true)?;
        Ok(&buffers.geometries)
    }

    /// [`muscles_geometry_origin_held`](Self::muscles_geometry_origin_held)
    /// into `buffers`, as [`muscles_geometry_into`](Self::muscles_geometry_into).
    pub fn muscles_geometry_origin_held_into<'b>(
        &self,
        poses: &Poses,
        buffers: &'b mut GeometryBuffers,
    ) -> Result<&'b [MuscleGeometry], PathError> {
        self.geometries_into(poses, buffers, false)?;
        Ok(&buffers.geometries)
    }

    /// Every muscle's geometry into `b.geometries`; the error of the first
    /// muscle in the model's order whose geometry fails.
    pub(crate) fn geometries_into(
        &self,
        poses: &Poses,
        b: &mut GeometryBuffers,
        origin_slides: bool,
    ) -> Result<(), PathError> {
        let sk = &self.skeleton;
        let n = self.muscles.len();
        b.prepare(self, poses);
        b.geometries.resize_with(n, MuscleGeometry::default);
        b.done.clear();
        b.done.resize(n, false);
        let GeometryBuffers {
            geometries,
            frames,
            starts,
            done,
            host: host_state,
            ..
        } = b;
        let frames_of = |m: usize| &frames[starts[m]..starts[m + 1]];
        for m in 0..n {
            if done[m] {
                continue;
            }
            match self.muscles[m].origin_on {
                // a host that originates on a tendon itself is evaluated
                // from its own origin point, as muscle_geometry does
                Some((host, distal)) if self.muscles[host].origin_on.is_none() => {
                    // a host listed after its muscle goes first
                    if !done[host] {
                        let f = Some(frames_of(host));
                        self.plain_geometry_into(poses, host, f, &mut geometries[host])?;
                        done[host] = true;
                    }
                    let mut g = std::mem::take(&mut geometries[m]);
                    let r = self.tendon_origin_geometry_into(
                        poses,
                        (m, Some(frames_of(m))),
                        (host, distal, &geometries[host].state),
                        origin_slides,
                        &mut g,
                    );
                    geometries[m] = g;
                    r?;
                }
                Some((host, distal)) => {
                    self.muscles[host].path.evaluate_into(
                        sk,
                        poses,
                        None,
                        Some(frames_of(host)),
                        None,
                        host_state,
                    )?;
                    self.tendon_origin_geometry_into(
                        poses,
                        (m, Some(frames_of(m))),
                        (host, distal, host_state),
                        origin_slides,
                        &mut geometries[m],
                    )?;
                }
                None => {
                    self.plain_geometry_into(poses, m, Some(frames_of(m)), &mut geometries[m])?
                }
            }
            done[m] = true;
        }
        Ok(())
    }

    /// The geometry of muscle `m`, whose origin is its point 0, into `g`
    /// (`frames`: its obstacles' world frames, if at hand).
    pub(crate) fn plain_geometry_into(
        &self,
        poses: &Poses,
        m: usize,
        frames: Option<&[IsoMat3]>,
        g: &mut MuscleGeometry,
    ) -> Result<(), PathError> {
        let sk = &self.skeleton;
        let path = &self.muscles[m].path;
        path.evaluate_with_gradient_into(
            sk,
            poses,
            None,
            frames,
            &mut g.state,
            &mut g.moment_arms,
        )?;
        finish(g);
        Ok(())
    }

    /// The geometry of muscle `m` (its obstacles' world frames `frames`, if
    /// at hand), which originates on the tendon of `host` at `distal` [m]
    /// from its insertion, given the host's state, into `g`.
    pub(crate) fn tendon_origin_geometry_into(
        &self,
        poses: &Poses,
        (m, frames): (usize, Option<&[IsoMat3]>),
        (host, distal, host_state): (usize, Real, &PathState),
        origin_slides: bool,
        g: &mut MuscleGeometry,
    ) -> Result<(), PathError> {
        let sk = &self.skeleton;
        let path = &self.muscles[m].path;
        let tp = tendon_point(&self.muscles[host].path, sk, poses, host_state, distal)?;
        let jacobian = origin_slides.then_some(&tp.jacobian);
        let origin = Some((tp.position, jacobian));
        path.evaluate_with_gradient_into(
            sk,
            poses,
            origin,
            frames,
            &mut g.state,
            &mut g.moment_arms,
        )?;
        finish(g);
        Ok(())
    }
}

/// A geometry whose state and length gradient ∂L/∂q (in `moment_arms`) are
/// in place: L from the state, r = −∂L/∂q.
pub(crate) fn finish(g: &mut MuscleGeometry) {
    for r in &mut g.moment_arms {
        *r = -*r;
    }
    g.length = g.state.length;
}
