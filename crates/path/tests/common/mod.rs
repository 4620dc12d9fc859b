//! Brute-force reference for shortest paths outside an obstacle, written
//! independently of `digitus_path::wrap` (it calls nothing in it).
//!
//! A string from `a` to `b` with `N` edges is relaxed to the minimiser of
//! the spring energy `E = Σ |xᵢ₊₁ − xᵢ|²` with every vertex outside the
//! obstacle (`F(x) ≥ 0`). In the limit `N → ∞` the minimiser is the
//! shortest path, traversed at constant speed.
//!
//! * Symmetric Gauss-Seidel: each vertex moved to the midpoint of its
//!   neighbours and, if that is inside, to its closest surface point (the
//!   exact minimiser of E over that vertex).
//! * Every fourth sweep a global step for the slow (long-wavelength)
//!   modes, which Gauss-Seidel alone would need ~N² sweeps for: the
//!   stationarity conditions of E with the current contact set frozen,
//!   ```text
//!   free vertex:     2xᵢ − xᵢ₋₁ − xᵢ₊₁ = 0
//!   contact vertex:  P(2xᵢ − xᵢ₋₁ − xᵢ₊₁) − f S (xᵢ − pᵢ) + n nᵀ (xᵢ − pᵢ) = 0
//!   ```
//!   (n the normal at the current point pᵢ, `P = I − n nᵀ`, `f = n·(2pᵢ −
//!   pᵢ₋₁ − pᵢ₊₁)` the normal pull, `S = P ∇²F P / |∇F|` the shape operator
//!   by central differences of F: the curvature term makes it Newton's step
//!   for sliding along the surface), one block-tridiagonal 3×3 solve,
//!   damped to half an edge and accepted only if E does not rise; contact
//!   vertices then projected back onto the surface.
//! * Coarse to fine: 16 edges first, then a midpoint inserted in every edge
//!   and the string relaxed again, up to 8192 edges. A level is converged
//!   when a sweep moves no vertex more than `1e-4 h²/L`, or the length
//!   changes by less than 1e-14 relative over two consecutive cycles.
//! * The polygon's length `L_N` (its chords cut slightly into the surface)
//!   converges as `L − c/N²`; Richardson extrapolation of the last two
//!   levels removes that term:
//!   ```text
//!   L ≈ L_2M + (L_2M − L_M) / 3        (M edges, then 2M)
//!   ```
//!   The correction is ~1e-9 relative at 8192 edges.
//!
//! Achieved accuracy (measured in `tests/wrap_sphere_cylinder.rs`):
//! against the planar sphere closed form derived by hand there, radii 2–10
//! mm and points 5–40 mm away, worst 1.7e-11 relative (typically 5e-13);
//! against the sphere and cylinder closed forms in 3-D (oblique helices,
//! both sides, wraps beyond 180°) worst 6e-12. The residual is not a
//! smooth power of 1/N (it comes from where the touchdown point falls
//! between two vertices, an `O(h³κ²)` term that oscillates with N), so
//! further extrapolation does not help; a finer string would. Run time
//! 20–250 ms per call at the dev profile's opt-level 1 (the long wraps
//! take the longest).
//!
//! Requirements: `project` must be the closest-point projection onto the
//! surface, for points slightly inside and (after a global step) slightly
//! outside. A projection along another direction (e.g. along the ray from
//! an ellipsoid's centre) makes the relaxed string's acceleration point
//! along that direction instead of the surface normal, and the string then
//! converges to a curve that is *not* a geodesic. `F` must be C² near the
//! contact (or at least C¹, like the capsule: its seams only slow the
//! global step down). The guide polyline fixes the homotopy class (e.g. the
//! side of a cylinder); for long wraps give a guide that goes around and
//! start with more edges (`Settings::start_edges` 128) so that no edge
//! spans the obstacle. Without one the straight line is used, its inside
//! points projected to their nearest surface points.
//!
//! Shapes as `(inside, project)` closures: [`sphere`], [`cylinder`],
//! [`capsule`], [`ellipsoid`], [`torus`] (in their local frames, like
//! `digitus_path::Shape`), all with closest-point projections.
#![allow(dead_code)]

use digitus_math::{Mat3, Vec3};

/// Parameters of the brute-force relaxation.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Edges of the first (coarsest) string.
    pub start_edges: usize,
    /// Edges of the finest string (the last level has at least this many).
    pub final_edges: usize,
    /// A level is converged when a symmetric sweep moves no vertex more
    /// than `tol` times the edge length h, squared over the path length
    /// (a length change of order tol·h²/L relative).
    pub tol: f64,
    /// ... or when the length changes by less than this (relative) over
    /// each of two consecutive cycles of four sweeps and a global step.
    pub length_tol: f64,
    /// Maximum symmetric sweeps per level.
    pub max_sweeps: usize,
}

/// The settings of [`brute_force_length`].
pub const DEFAULT_SETTINGS: Settings = Settings {
    start_edges: 16,
    final_edges: 8192,
    tol: 1e-4,
    length_tol: 1e-14,
    max_sweeps: 20_000,
};

/// A brute-force solution with diagnostics.
#[derive(Clone, Debug)]
pub struct BruteForce {
    /// Extrapolated length [m].
    pub length: f64,
    /// (edges, polygon length) of each level, coarse to fine.
    pub levels: Vec<(usize, f64)>,
    /// |L − L_finest|, the size of the Richardson correction [m] (an
    /// upper bound on the error of the finest level, not of `length`).
    pub correction: f64,
    /// Symmetric sweeps done, all levels.
    pub sweeps: usize,
    /// The finest string.
    pub polyline: Vec<Vec3>,
}

/// Length of the shortest path from `a` to `b` outside `{F < 0}` [m].
///
/// `inside(x)` is `F(x)` (negative inside), `project(x)` maps a point
/// near the surface (inside, or slightly outside) to its closest surface
/// point (see the module doc), `initial` an optional polyline
/// guess between `a` and `b` (exclusive) that fixes the homotopy class,
/// e.g. passing on the wanted side; empty: the straight line (whose inside
/// vertices are projected out, each to its nearest surface point).
pub fn brute_force_length(
    inside: &dyn Fn(&Vec3) -> f64,
    project: &dyn Fn(&Vec3) -> Vec3,
    a: Vec3,
    b: Vec3,
    initial: &[Vec3],
) -> f64 {
    brute_force(inside, project, a, b, initial, &DEFAULT_SETTINGS).length
}

/// [`brute_force_length`] with explicit settings and diagnostics.
pub fn brute_force(
    inside: &dyn Fn(&Vec3) -> f64,
    project: &dyn Fn(&Vec3) -> Vec3,
    a: Vec3,
    b: Vec3,
    initial: &[Vec3],
    settings: &Settings,
) -> BruteForce {
    let mut guide = Vec::with_capacity(initial.len() + 2);
    guide.push(a);
    guide.extend_from_slice(initial);
    guide.push(b);
    let mut x = resample(&guide, settings.start_edges.max(2));
    let out = |p: Vec3| if inside(&p) < 0.0 { project(&p) } else { p };
    for p in x.iter_mut().skip(1).take(settings.start_edges.max(2) - 1) {
        *p = out(*p);
    }
    let mut levels = Vec::new();
    let mut sweeps = 0;
    loop {
        sweeps += relax(&mut x, inside, project, settings);
        let edges = x.len() - 1;
        levels.push((edges, polygon_length(&x)));
        if edges >= settings.final_edges {
            break;
        }
        // insert midpoints
        let mut y = Vec::with_capacity(2 * x.len() - 1);
        for w in x.windows(2) {
            y.push(w[0]);
            y.push(out((w[0] + w[1]) * 0.5));
        }
        y.push(b);
        x = y;
    }
    let n = levels.len();
    let fine = levels[n - 1].1;
    let length = if n >= 2 {
        let coarse = levels[n - 2].1;
        fine + (fine - coarse) / 3.0
    } else {
        fine
    };
    BruteForce {
        length,
        correction: (length - fine).abs(),
        levels,
        sweeps,
        polyline: x,
    }
}

/// Sum of the edge lengths of a polyline [m].
pub fn polygon_length(x: &[Vec3]) -> f64 {
    x.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Resample a polyline to `edges` edges equally spaced in arc length.
fn resample(guide: &[Vec3], edges: usize) -> Vec<Vec3> {
    let total = polygon_length(guide);
    let mut out = Vec::with_capacity(edges + 1);
    out.push(guide[0]);
    let mut seg = 0;
    let mut start = 0.0; // arc length at guide[seg]
    for k in 1..edges {
        let s = total * k as f64 / edges as f64;
        while seg + 1 < guide.len() - 1 && start + (guide[seg + 1] - guide[seg]).norm() < s {
            start += (guide[seg + 1] - guide[seg]).norm();
            seg += 1;
        }
        let len = (guide[seg + 1] - guide[seg]).norm();
        let t = if len > 0.0 {
            ((s - start) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(guide[seg] + (guide[seg + 1] - guide[seg]) * t);
    }
    out.push(guide[guide.len() - 1]);
    out
}

/// One symmetric Gauss-Seidel sweep (forward, then backward): each vertex
/// to the midpoint of its neighbours, projected out if inside. Returns the
/// largest move [m].
fn sweep(x: &mut [Vec3], inside: &dyn Fn(&Vec3) -> f64, project: &dyn Fn(&Vec3) -> Vec3) -> f64 {
    let n = x.len();
    let mut moved: f64 = 0.0;
    let mut step = |x: &mut [Vec3], i: usize| {
        let m = (x[i - 1] + x[i + 1]) * 0.5;
        let m = if inside(&m) < 0.0 { project(&m) } else { m };
        moved = moved.max((m - x[i]).norm());
        x[i] = m;
    };
    for i in 1..n - 1 {
        step(x, i);
    }
    for i in (1..n - 1).rev() {
        step(x, i);
    }
    moved
}

/// A global step for the slow modes: the energy minimiser with the current
/// contact set frozen, contact vertices confined to their tangent planes
/// (block-tridiagonal 3×3 solve), then inside vertices projected out.
///
/// Stationarity of E: free vertex `2xᵢ − xᵢ₋₁ − xᵢ₊₁ = 0`; contact vertex
/// (normal n, current point p) `P(2xᵢ − xᵢ₋₁ − xᵢ₊₁) + n nᵀ (xᵢ − p) = 0`
/// with `P = I − n nᵀ`.
fn global_step(x: &mut [Vec3], inside: &dyn Fn(&Vec3) -> f64, project: &dyn Fn(&Vec3) -> Vec3) {
    let n = x.len();
    let m = n - 2; // unknowns x[1..n-1]
    let mut in_contact = Vec::with_capacity(m);
    let mut a_blk = Vec::with_capacity(m);
    let mut off = Vec::with_capacity(m); // B = C (symmetric rows)
    let mut rhs = Vec::with_capacity(m);
    let h = polygon_length(x) / (n - 1) as f64;
    for i in 1..n - 1 {
        let mid = (x[i - 1] + x[i + 1]) * 0.5;
        let d = x[i] - mid;
        let contact = inside(&mid) < 0.0 && d.norm() > 0.0;
        in_contact.push(contact);
        if contact {
            let nn = d / d.norm();
            let nnt = nn * nn.transpose();
            let p = Mat3::identity() - nnt;
            let f_n = 2.0 * d.norm();
            let k = p * shape_operator(inside, &x[i], h) * p * f_n;
            a_blk.push(p * 2.0 - k + nnt);
            off.push(-p);
            rhs.push((nnt - k) * x[i]);
        } else {
            a_blk.push(Mat3::identity() * 2.0);
            off.push(-Mat3::identity());
            rhs.push(Vec3::zeros());
        }
    }
    rhs[0] -= off[0] * x[0];
    rhs[m - 1] -= off[m - 1] * x[n - 1];
    // block Thomas: rows k = 0..m: B_k y_{k-1} + A_k y_k + C_k y_{k+1} = r_k
    let mut g = Vec::with_capacity(m);
    let mut y = Vec::with_capacity(m);
    for k in 0..m {
        let (d, r) = if k == 0 {
            (a_blk[0], rhs[0])
        } else {
            (a_blk[k] - off[k] * g[k - 1], rhs[k] - off[k] * y[k - 1])
        };
        let Some(inv) = d.try_inverse() else { return };
        g.push(inv * off[k]);
        y.push(inv * r);
    }
    for k in (0..m - 1).rev() {
        let next = y[k + 1];
        y[k] -= g[k] * next;
    }
    // damped to half an edge, so that no vertex jumps across the obstacle
    // while the string is still far from equilibrium
    let largest = (0..m).map(|k| (y[k] - x[k + 1]).norm()).fold(0.0, f64::max);
    let beta = if largest > 0.5 * h {
        0.5 * h / largest
    } else {
        1.0
    };
    // accepted only if it does not raise the energy (the linear model
    // freezes the contact set and may be poor on a coarse string): full
    // step, a quarter step, or none
    let e0 = energy(x);
    let start = x.to_vec();
    for fraction in [1.0, 0.25] {
        for k in 0..m {
            let p = start[k + 1] + (y[k] - start[k + 1]) * (beta * fraction);
            // contact vertices back from their tangent planes onto the surface
            x[k + 1] = if in_contact[k] || inside(&p) < 0.0 {
                project(&p)
            } else {
                p
            };
        }
        // (up to rounding: near convergence the slow modes change E by
        // less than its rounding error)
        if energy(x) <= e0 * (1.0 + 1e-12) {
            return;
        }
    }
    x.copy_from_slice(&start);
}

/// The spring energy `Σ |xᵢ₊₁ − xᵢ|²` [m²].
fn energy(x: &[Vec3]) -> f64 {
    x.windows(2).map(|w| (w[1] - w[0]).norm_squared()).sum()
}

/// `H / |∇F|` at x by central differences of F with step `eps` (its
/// tangential part is the shape operator S: `dn = S dx` along the surface).
fn shape_operator(f: &dyn Fn(&Vec3) -> f64, x: &Vec3, eps: f64) -> Mat3 {
    let e = |k: usize| {
        let mut v = Vec3::zeros();
        v[k] = eps;
        v
    };
    let f0 = f(x);
    let mut g = Vec3::zeros();
    let mut hess = Mat3::zeros();
    for j in 0..3 {
        let (fp, fm) = (f(&(x + e(j))), f(&(x - e(j))));
        g[j] = (fp - fm) / (2.0 * eps);
        hess[(j, j)] = (fp - 2.0 * f0 + fm) / (eps * eps);
        for k in 0..j {
            let v = (f(&(x + e(j) + e(k))) - f(&(x + e(j) - e(k))) - f(&(x - e(j) + e(k)))
                + f(&(x - e(j) - e(k))))
                / (4.0 * eps * eps);
            hess[(j, k)] = v;
            hess[(k, j)] = v;
        }
    }
    let gn = g.norm();
    if gn > 0.0 { hess / gn } else { Mat3::zeros() }
}

/// Relax until converged; returns the symmetric sweeps done.
///
/// Cycles of four symmetric Gauss-Seidel sweeps (which settle the contact
/// set and the fast modes) and one [`global_step`] (the slow ones).
/// Converged when a sweep moves no vertex more than `tol·h²/L`, or when
/// the length after two consecutive cycles changes by less than
/// `settings.length_tol` relative.
fn relax(
    x: &mut [Vec3],
    inside: &dyn Fn(&Vec3) -> f64,
    project: &dyn Fn(&Vec3) -> Vec3,
    settings: &Settings,
) -> usize {
    let n = x.len();
    if n < 3 {
        return 0;
    }
    let len = polygon_length(x).max(1e-300);
    let h = len / (n - 1) as f64;
    let tol = settings.tol * h * h / len;
    let mut last = f64::INFINITY;
    let mut quiet = 0;
    for sweep_no in 1..=settings.max_sweeps {
        let moved = sweep(x, inside, project);
        if moved < tol {
            return sweep_no;
        }
        if sweep_no % 4 == 0 {
            global_step(x, inside, project);
            let l = polygon_length(x);
            quiet = if (l - last).abs() < settings.length_tol * l {
                quiet + 1
            } else {
                0
            };
            if quiet >= 2 {
                return sweep_no;
            }
            last = l;
        }
    }
    settings.max_sweeps
}

/// Sphere of radius r at the origin: `F = |x|² − r²`, radial projection
/// (the closest point).
pub fn sphere(r: f64) -> (impl Fn(&Vec3) -> f64, impl Fn(&Vec3) -> Vec3) {
    (
        move |x: &Vec3| x.norm_squared() - r * r,
        move |x: &Vec3| radial(x, r),
    )
}

/// Infinite cylinder of radius r about Z: `F = x² + y² − r²`, projection
/// perpendicular to the axis.
pub fn cylinder(r: f64) -> (impl Fn(&Vec3) -> f64, impl Fn(&Vec3) -> Vec3) {
    (
        move |x: &Vec3| x.x * x.x + x.y * x.y - r * r,
        move |x: &Vec3| {
            let rho = x.x.hypot(x.y);
            if rho > 0.0 {
                Vec3::new(x.x * r / rho, x.y * r / rho, x.z)
            } else {
                Vec3::new(r, 0.0, x.z)
            }
        },
    )
}

/// Capsule of radius r about Z, straight for |z| ≤ h, hemispherical caps:
/// `F = |x − c(x)|² − r²` with `c(x) = (0, 0, clamp(z, −h, h))`, projection
/// away from c(x).
pub fn capsule(r: f64, h: f64) -> (impl Fn(&Vec3) -> f64, impl Fn(&Vec3) -> Vec3) {
    let c = move |x: &Vec3| Vec3::new(0.0, 0.0, x.z.clamp(-h, h));
    (
        move |x: &Vec3| (x - c(x)).norm_squared() - r * r,
        move |x: &Vec3| c(x) + radial(&(x - c(x)), r),
    )
}

/// Torus about Z, ring radius R, tube radius r: `F = (ρ − R)² + z² − r²`,
/// projection along the normal from the nearest point of the ring circle.
pub fn torus(ring: f64, tube: f64) -> (impl Fn(&Vec3) -> f64, impl Fn(&Vec3) -> Vec3) {
    let c = move |x: &Vec3| {
        let rho = x.x.hypot(x.y);
        if rho > 0.0 {
            Vec3::new(x.x * ring / rho, x.y * ring / rho, 0.0)
        } else {
            Vec3::new(ring, 0.0, 0.0)
        }
    };
    (
        move |x: &Vec3| (x.x.hypot(x.y) - ring).powi(2) + x.z * x.z - tube * tube,
        move |x: &Vec3| c(x) + radial(&(x - c(x)), tube),
    )
}

/// Ellipsoid with semi-axes (a, b, c) along X, Y, Z:
/// `F = (x/a)² + (y/b)² + (z/c)² − 1`, closest-point projection.
///
/// The closest surface point to m is `xᵢ = mᵢ aᵢ² / (aᵢ² + λ)` with λ the
/// root of `Σ (mᵢ aᵢ / (aᵢ² + λ))² = 1` (λ ∈ (−a_min², 0] for m inside,
/// λ > 0 outside), found by bisection-safeguarded Newton. Not the projection along the
/// ray from the centre: see the module doc.
pub fn ellipsoid(semi: Vec3) -> (impl Fn(&Vec3) -> f64, impl Fn(&Vec3) -> Vec3) {
    (
        move |x: &Vec3| x.component_div(&semi).norm_squared() - 1.0,
        move |m: &Vec3| ellipsoid_closest(m, &semi),
    )
}

fn ellipsoid_closest(m: &Vec3, s: &Vec3) -> Vec3 {
    let s2 = s.component_mul(s);
    let g = |l: f64| -> (f64, f64) {
        let mut v = -1.0;
        let mut d = 0.0;
        for i in 0..3 {
            let q = m[i] * s[i] / (s2[i] + l);
            v += q * q;
            d -= 2.0 * q * q / (s2[i] + l);
        }
        (v, d)
    };
    // g is decreasing on (−a_min², ∞): bracket the root on the side of m
    let (mut lo, mut hi) = if g(0.0).0 > 0.0 {
        (0.0, m.norm() * s.max() + s2.max()) // outside: λ > 0 (g(hi) < 0)
    } else {
        (-s2.min(), 0.0) // inside: λ ∈ (−a_min², 0]
    };
    let mut l: f64 = 0.0;
    for _ in 0..200 {
        let (v, d) = g(l);
        if v > 0.0 {
            lo = l;
        } else {
            hi = l;
        }
        if v.abs() < 1e-15 || hi - lo < 1e-18 * s2.max() {
            break;
        }
        let newton = l - v / d;
        l = if d < 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
    }
    let x = Vec3::new(
        m.x * s2.x / (s2.x + l),
        m.y * s2.y / (s2.y + l),
        m.z * s2.z / (s2.z + l),
    );
    // polish onto the surface (a scaling by 1 + O(ε))
    let f = x.component_div(s).norm();
    if f.is_finite() && f > 0.0 {
        x / f
    } else {
        radial(m, s.min())
    }
}

fn radial(x: &Vec3, r: f64) -> Vec3 {
    let n = x.norm();
    if n > 0.0 {
        x * (r / n)
    } else {
        Vec3::new(r, 0.0, 0.0)
    }
}
