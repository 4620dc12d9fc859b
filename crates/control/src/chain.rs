//! Independent chains of controlled coordinates and their sub-skeletons.
//!
//! With every coordinate that is not controlled held (zero speed and
//! acceleration), the segments above the controlled joints do not move: a
//! digit whose MCP, PIP and DIP are controlled, its metacarpal held, is a
//! fixed-base chain, and digits on different metacarpals do not act on each
//! other (their mass-matrix block is zero: no controlled joint lies on the
//! path from the root to another digit's joints, and the held base has no
//! acceleration through which they could couple). So each such chain can be
//! simulated alone, on a skeleton of its own: its base segment (massless,
//! fixed at the origin), the segments below its top joint and the joints,
//! coordinates and couplers among them, with gravity turned into the base
//! frame. One right-hand side then costs the chain's few segments instead
//! of the whole hand.

use digitus_body::{CoordinateIndex, MassSpec, SegmentSpec, Skeleton, SkeletonSpec};
use digitus_math::{Real, Vec3};
use std::collections::BTreeSet;

/// One independent chain on its own skeleton.
pub(crate) struct Chain {
    /// The chain's skeleton (base fixed at the origin).
    pub skeleton: Skeleton,
    /// Indices of its controlled joints in the caller's list.
    pub joints: Vec<usize>,
    /// Their coordinates in `skeleton`.
    pub controlled: Vec<CoordinateIndex>,
    /// The chain's other independent coordinates (held).
    pub held: Vec<CoordinateIndex>,
    /// Coordinate of the full skeleton for each of `skeleton`'s.
    pub full: Vec<usize>,
}

impl Chain {
    /// The chain's posture taken from a posture of the full skeleton.
    pub fn local(&self, q_full: &[Real]) -> Vec<Real> {
        self.full.iter().map(|&i| q_full[i]).collect()
    }

    /// Gravity [m/s²] in the base frame at the full posture `q_full`.
    pub fn gravity(&self, sk: &Skeleton, q_full: &[Real], g: &Vec3) -> Result<Vec3, String> {
        let base = sk
            .segment(&self.skeleton.segments()[0].name)
            .ok_or("the chain's base is not a segment")?;
        let poses = sk.poses(q_full).map_err(|e| e.to_string())?;
        Ok(sk.segment_pose(&poses, base).rotation.inverse() * g)
    }
}

/// The joints (indices into the spec) each coordinate of the list drives,
/// directly or through a coupler.
fn joints_of(spec: &SkeletonSpec, coordinate: &str) -> Vec<usize> {
    let mut names = vec![coordinate];
    names.extend(
        spec.couplers
            .iter()
            .filter(|c| c.independent == coordinate)
            .map(|c| c.dependent.as_str()),
    );
    (0..spec.joints.len())
        .filter(|&j| {
            spec.joints[j]
                .axes
                .iter()
                .any(|a| names.contains(&a.coordinate.as_str()))
        })
        .collect()
}

/// The joint `j` and every joint below its child, in spec order.
fn subtree(spec: &SkeletonSpec, j: usize) -> BTreeSet<usize> {
    let mut out = BTreeSet::from([j]);
    let mut frontier = vec![spec.joints[j].child.as_str()];
    while let Some(seg) = frontier.pop() {
        for (k, joint) in spec.joints.iter().enumerate() {
            if joint.parent == seg && out.insert(k) {
                frontier.push(joint.child.as_str());
            }
        }
    }
    out
}

/// Split the controlled coordinates into independent chains, each on its
/// own skeleton; None if some coupling (a coordinate or coupler reaching
/// across chains, a chain with two bases) prevents it, in which case the
/// whole skeleton must be simulated.
pub(crate) fn chains(sk: &Skeleton, controlled: &[CoordinateIndex]) -> Option<Vec<Chain>> {
    let spec = sk.spec();
    let name = |c: CoordinateIndex| spec.coordinates[c.index()].name.as_str();
    let driven: Vec<Vec<usize>> = controlled
        .iter()
        .map(|c| joints_of(spec, name(*c)))
        .collect();
    if driven.iter().any(Vec::is_empty) {
        return None;
    }
    let below: Vec<BTreeSet<usize>> = driven
        .iter()
        .map(|js| js.iter().flat_map(|&j| subtree(spec, j)).collect())
        .collect();
    // union of the coordinates one of whose joints lies below another's
    let n = controlled.len();
    let mut group: Vec<usize> = (0..n).collect();
    for a in 0..n {
        for b in 0..n {
            if driven[b].iter().any(|j| below[a].contains(j)) {
                let (ga, gb) = (group[a], group[b]);
                for g in &mut group {
                    if *g == gb {
                        *g = ga;
                    }
                }
            }
        }
    }
    let ids: BTreeSet<usize> = group.iter().copied().collect();
    let mut out = Vec::new();
    let mut claimed: BTreeSet<usize> = BTreeSet::new();
    for id in ids {
        let members: Vec<usize> = (0..n).filter(|&k| group[k] == id).collect();
        let joints: BTreeSet<usize> = members.iter().flat_map(|&k| below[k].clone()).collect();
        if joints.iter().any(|j| claimed.contains(j)) {
            return None;
        }
        claimed.extend(joints.iter().copied());
        // the base: the parent of the joints whose parent is not in the chain
        let children: BTreeSet<&str> = joints
            .iter()
            .map(|&j| spec.joints[j].child.as_str())
            .collect();
        let bases: BTreeSet<&str> = joints
            .iter()
            .map(|&j| spec.joints[j].parent.as_str())
            .filter(|p| !children.contains(p))
            .collect();
        let [base] = bases.into_iter().collect::<Vec<_>>()[..] else {
            return None;
        };
        let mut coordinates: Vec<usize> = Vec::new();
        for &j in &joints {
            for a in &spec.joints[j].axes {
                if a.coordinate.is_empty() {
                    continue;
                }
                let c = sk.coordinate(&a.coordinate)?.index();
                if !coordinates.contains(&c) {
                    coordinates.push(c);
                }
            }
        }
        coordinates.sort_unstable();
        // a chain coordinate must not move anything outside the chain
        for &c in &coordinates {
            let cname = spec.coordinates[c].name.as_str();
            let outside = (0..spec.joints.len())
                .filter(|j| !joints.contains(j))
                .any(|j| spec.joints[j].axes.iter().any(|a| a.coordinate == cname));
            if outside {
                return None;
            }
        }
        let inside = |s: &str| coordinates.iter().any(|&c| spec.coordinates[c].name == s);
        let mut couplers = Vec::new();
        for cp in &spec.couplers {
            match (inside(&cp.dependent), inside(&cp.independent)) {
                (true, true) => couplers.push(cp.clone()),
                (false, false) => {}
                _ => return None,
            }
        }
        let mut segments = vec![SegmentSpec::new(base, MassSpec::None)];
        for &j in &joints {
            let child = &spec.joints[j].child;
            segments.push(spec.segments.iter().find(|s| &s.name == child)?.clone());
        }
        let sub = SkeletonSpec {
            segments,
            joints: joints.iter().map(|&j| spec.joints[j].clone()).collect(),
            coordinates: coordinates
                .iter()
                .map(|&c| spec.coordinates[c].clone())
                .collect(),
            couplers,
            landmarks: vec![],
        };
        let skeleton = Skeleton::new(sub).ok()?;
        let local = |c: CoordinateIndex| coordinates.iter().position(|&x| x == c.index());
        let controlled_local: Vec<CoordinateIndex> = members
            .iter()
            .map(|&k| local(controlled[k]).map(CoordinateIndex))
            .collect::<Option<_>>()?;
        let held = (0..coordinates.len())
            .map(CoordinateIndex)
            .filter(|c| !skeleton.is_coupled(*c) && !controlled_local.contains(c))
            .collect();
        out.push(Chain {
            skeleton,
            joints: members,
            controlled: controlled_local,
            held,
            full: coordinates,
        });
    }
    Some(out)
}

/// The measured joints split as [`crate::simulate`] splits them: one group
/// per independent chain (indices into `names`), or a single group when
/// the whole skeleton is simulated.
pub(crate) fn groups(
    model: &digitus_model::CompiledModel,
    names: &[String],
    pd: &crate::PdOptions,
) -> Vec<Vec<usize>> {
    let all = vec![(0..names.len()).collect()];
    if pd.passive || pd.method == crate::PdMethod::WholeSkeleton {
        return all;
    }
    let Some(controlled) = names
        .iter()
        .map(|n| model.coordinate(n).ok())
        .collect::<Option<Vec<_>>>()
    else {
        return all;
    };
    chains(&model.skeleton, &controlled).map_or(all, |c| c.into_iter().map(|c| c.joints).collect())
}
