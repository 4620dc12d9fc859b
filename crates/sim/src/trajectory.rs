//! Prescribed coordinate trajectories q(t) with q̇ and q̈ consistent.
//!
//! A trajectory is a start value and a sequence of pieces: `Hold` (keep
//! the value for a duration), `Ramp` (move at a constant rate to a value)
//! and `Spline` (a cubic spline through time-value points, the Forsythe-
//! Malcolm-Moler spline OpenSim uses). Corners between holds and ramps are
//! rounded by a quintic blend of width `blend` centred on the corner,
//! matching position, velocity and zero acceleration at both ends, so that
//! the acceleration a forward simulation imposes stays finite (a true
//! corner would need an infinite one). With `blend` = 0 the corners are
//! sharp.

use digitus_math::Real;
use digitus_math::function::Spline;

/// One piece of a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub enum Piece {
    /// Keep the value for `duration` [s].
    Hold {
        /// [s]
        duration: Real,
    },
    /// Move at |`rate`| [unit/s] to `to`.
    Ramp {
        /// Speed, positive [rad/s or m/s].
        rate: Real,
        /// Target value [rad or m].
        to: Real,
    },
    /// A cubic spline through (time from the piece's start [s], value).
    Spline {
        /// Times from the start of the piece, increasing, the first 0 [s].
        times: Vec<Real>,
        /// Values; the first must equal the value reached so far.
        values: Vec<Real>,
    },
}

#[derive(Clone, Debug)]
enum Segment {
    /// q = q0 + v (t − t0) on [t0, t1].
    Line {
        t0: Real,
        t1: Real,
        q0: Real,
        v: Real,
    },
    /// A spline on [t0, t1], its own time from t0.
    Curve {
        t0: Real,
        t1: Real,
        spline: Box<Spline>,
    },
}

/// A compiled trajectory.
#[derive(Clone, Debug)]
pub struct Trajectory {
    segments: Vec<Segment>,
    blend: Real,
}

impl Trajectory {
    /// Build from a start value [rad or m], pieces and the corner blend
    /// width [s]; errors name the bad piece.
    pub fn new(start: Real, pieces: &[Piece], blend: Real) -> Result<Self, String> {
        if !(start.is_finite() && blend.is_finite() && blend >= 0.0) {
            return Err(format!(
                "start {start} and blend {blend} s must be finite, blend >= 0"
            ));
        }
        let (mut t, mut q) = (0.0, start);
        let mut segments = Vec::new();
        for (i, p) in pieces.iter().enumerate() {
            let n = i + 1;
            match p {
                Piece::Hold { duration } => {
                    if !(duration.is_finite() && *duration > 0.0) {
                        return Err(format!(
                            "piece {n} (hold): duration must be positive, got {duration} s"
                        ));
                    }
                    segments.push(Segment::Line {
                        t0: t,
                        t1: t + duration,
                        q0: q,
                        v: 0.0,
                    });
                    t += duration;
                }
                Piece::Ramp { rate, to } => {
                    if !(rate.is_finite() && *rate > 0.0 && to.is_finite()) {
                        return Err(format!(
                            "piece {n} (ramp): rate must be positive and the target finite, got {rate}, {to}"
                        ));
                    }
                    let duration = (to - q).abs() / rate;
                    if duration > 0.0 {
                        let v = (to - q).signum() * rate;
                        segments.push(Segment::Line {
                            t0: t,
                            t1: t + duration,
                            q0: q,
                            v,
                        });
                        t += duration;
                        q = *to;
                    }
                }
                Piece::Spline { times, values } => {
                    if times.first() != Some(&0.0)
                        || (values.first().copied().unwrap_or(Real::NAN) - q).abs() > 1e-9
                    {
                        return Err(format!(
                            "piece {n} (spline): its times must start at 0 and its values at the value reached so far ({q})"
                        ));
                    }
                    let spline = Spline::new(times.clone(), values.clone())
                        .map_err(|e| format!("piece {n} (spline): {e}"))?;
                    let d = times[times.len() - 1];
                    segments.push(Segment::Curve {
                        t0: t,
                        t1: t + d,
                        spline: Box::new(spline),
                    });
                    t += d;
                    q = values[values.len() - 1];
                }
            }
        }
        // every blend must fit within its neighbouring lines
        for w in segments.windows(2) {
            if let [
                Segment::Line { t0: a0, t1: a1, .. },
                Segment::Line { t0: b0, t1: b1, .. },
            ] = w
            {
                if blend > (a1 - a0).min(b1 - b0) {
                    return Err(format!(
                        "the corner blend of {blend} s is longer than the pieces at t = {a1} s ({} and {} s)",
                        a1 - a0,
                        b1 - b0
                    ));
                }
                let _ = b0;
            }
        }
        Ok(Self { segments, blend })
    }

    /// End time of the last piece [s]; the value stays constant after it.
    pub fn duration(&self) -> Real {
        self.segments.last().map_or(0.0, |s| match s {
            Segment::Line { t1, .. } | Segment::Curve { t1, .. } => *t1,
        })
    }

    fn line_at(&self, k: usize, t: Real) -> [Real; 3] {
        match &self.segments[k] {
            Segment::Line { t0, q0, v, .. } => [q0 + v * (t - t0), *v, 0.0],
            Segment::Curve { t0, spline, .. } => {
                let (y, y1, y2) = spline.eval(t - t0);
                [y, y1, y2]
            }
        }
    }

    /// (q, q̇, q̈) at time t; before 0 and after the end, the end values
    /// held.
    pub fn at(&self, t: Real) -> [Real; 3] {
        let Some(last) = self.segments.len().checked_sub(1) else {
            return [0.0; 3];
        };
        let k = self.segments.iter().position(|s| match s {
            Segment::Line { t1, .. } | Segment::Curve { t1, .. } => t <= *t1,
        });
        let (k, t) = match k {
            Some(k) => (k, t),
            None => {
                let end = self.duration();
                let [q, _, _] = self.line_at(last, end);
                return [q, 0.0, 0.0];
            }
        };
        let (t0, t1) = match &self.segments[k] {
            Segment::Line { t0, t1, .. } | Segment::Curve { t0, t1, .. } => (*t0, *t1),
        };
        let t = t.max(0.0);
        let h = 0.5 * self.blend;
        // within a blend around a corner between two lines?
        let corner = if h > 0.0 && t - t0 < h && k > 0 {
            Some((k - 1, k, t0))
        } else if h > 0.0 && t1 - t < h && k < last {
            Some((k, k + 1, t1))
        } else {
            None
        };
        if let Some((a, b, tc)) = corner {
            if let (Segment::Line { .. }, Segment::Line { .. }) =
                (&self.segments[a], &self.segments[b])
            {
                return quintic_blend(
                    self.line_at(a, tc - h),
                    self.line_at(b, tc + h),
                    tc - h,
                    2.0 * h,
                    t,
                );
            }
        }
        if k == 0 && t <= t0 {
            let [q, _, _] = self.line_at(0, t0);
            return [q, 0.0, 0.0];
        }
        self.line_at(k, t)
    }
}

/// The quintic from (q, v) with zero acceleration at ta to (q, v) with zero
/// acceleration at ta + d, evaluated at t: (q, q̇, q̈).
fn quintic_blend(a: [Real; 3], b: [Real; 3], ta: Real, d: Real, t: Real) -> [Real; 3] {
    let s = ((t - ta) / d).clamp(0.0, 1.0);
    // Hermite quintic basis for value and first derivative (second = 0)
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
    let d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let d5 = 30.0 * s2 - 60.0 * s3 + 30.0 * s4;
    let e0 = -60.0 * s + 180.0 * s2 - 120.0 * s3;
    let e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3;
    let e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3;
    let e5 = 60.0 * s - 180.0 * s2 + 120.0 * s3;
    let q = h0 * a[0] + h1 * d * a[1] + h4 * d * b[1] + h5 * b[0];
    let v = (d0 * a[0] + d1 * d * a[1] + d4 * d * b[1] + d5 * b[0]) / d;
    let acc = (e0 * a[0] + e1 * d * a[1] + e4 * d * b[1] + e5 * b[0]) / (d * d);
    [q, v, acc]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 002's wrist: −60° held 1 s, then flexion at 20°/s to +60°.
    fn wrist(blend: Real) -> Trajectory {
        let d = Real::to_radians;
        Trajectory::new(
            d(-60.0),
            &[
                Piece::Hold { duration: 1.0 },
                Piece::Ramp {
                    rate: d(20.0),
                    to: d(60.0),
                },
            ],
            blend,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn hold_then_ramp_values() {
        let w = wrist(0.0);
        let d = Real::to_radians;
        assert_eq!(w.duration(), 7.0);
        assert!((w.at(0.5)[0] - d(-60.0)).abs() < 1e-15);
        assert!((w.at(4.0)[0] - d(0.0)).abs() < 1e-12);
        assert!((w.at(4.0)[1] - d(20.0)).abs() < 1e-15);
        assert!((w.at(9.0)[0] - d(60.0)).abs() < 1e-12 && w.at(9.0)[1] == 0.0);
    }

    /// The blended trajectory: velocity is the derivative of position and
    /// acceleration that of velocity (central differences), everywhere,
    /// corners included; outside the blends it is the sharp trajectory.
    #[test]
    fn blended_derivatives_are_consistent() {
        let (w, sharp) = (wrist(0.1), wrist(0.0));
        let h = 1e-6;
        for i in 0..7000 {
            let t = 0.001 * i as Real + 0.0003;
            let [q, v, a] = w.at(t);
            let fd_v = (w.at(t + h)[0] - w.at(t - h)[0]) / (2.0 * h);
            let fd_a = (w.at(t + h)[1] - w.at(t - h)[1]) / (2.0 * h);
            assert!((v - fd_v).abs() < 1e-6, "t {t}: {v} vs {fd_v}");
            assert!((a - fd_a).abs() < 1e-4, "t {t}: {a} vs {fd_a}");
            if (t - 1.0).abs() > 0.05 && (t - 7.0).abs() > 0.05 {
                assert!((q - sharp.at(t)[0]).abs() < 1e-12, "t {t}");
            }
        }
    }

    #[test]
    fn bad_pieces_are_errors() {
        assert!(Trajectory::new(0.0, &[Piece::Hold { duration: -1.0 }], 0.0).is_err());
        assert!(Trajectory::new(0.0, &[Piece::Ramp { rate: 0.0, to: 1.0 }], 0.0).is_err());
        assert!(
            Trajectory::new(
                0.0,
                &[
                    Piece::Hold { duration: 0.01 },
                    Piece::Ramp { rate: 1.0, to: 1.0 }
                ],
                0.1
            )
            .is_err()
        );
    }
}
