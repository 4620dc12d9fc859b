//! Mass properties of segments: explicit values or solids of given density.
//!
//! Every segment frame has its origin at the segment's proximal joint centre
//! and its Y axis along the long axis pointing proximally (ISB, Wu et al.
//! 2005), so a solid of length L occupies y ∈ [−L, 0].
//!
//! * Phalanges are frusta (seed 000, Sancho-Bru et al. style: "conical
//!   cylinders with density of 1.1 g/cm³", after Dempster 1955).
//! * The palm (carpals and metacarpals 2-5) is a set of cuboids (seed 001
//!   models the palm as one prismatic solid).

use digitus_math::{Mat3, Real, Vec3};

/// Density of hand segments, 1.1 g/cm³ = 1100 kg/m³ (seed 000 section 2.1,
/// after Dempster 1955).
pub const HAND_DENSITY: Real = 1100.0;

/// Mass, centre of mass and central inertia of a segment, in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Mass m [kg].
    pub mass: Real,
    /// Centre of mass c in the segment frame [m].
    pub com: Vec3,
    /// Inertia tensor about the centre of mass, segment axes [kg·m²].
    pub inertia: Mat3,
}

/// Gauss-Legendre nodes and weights on [0, 1], 3 points: exact for
/// polynomials up to degree 5.
const GAUSS3: [(Real, Real); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

impl MassProperties {
    /// No mass (a massless frame, or the fixed base).
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vec3::zeros(),
            inertia: Mat3::zeros(),
        }
    }

    /// Solid frustum (truncated cone) along −Y from the origin.
    ///
    /// ```text
    /// r(s) = r_p + (r_d − r_p)·s/L,   s ∈ [0, L] distance from the origin
    /// m    = ρπ ∫ r² ds
    /// c    = (0, −(ρπ/m) ∫ r² s ds, 0)
    /// I_yy = (ρπ/2) ∫ r⁴ ds                      (long axis)
    /// I_xx = I_zz = ρπ ∫ (r⁴/4 + r² s²) ds − m c_y²
    /// ```
    /// The integrands are polynomials of degree ≤ 4, so 3-point Gauss-Legendre
    /// quadrature is exact. Lengths in m, density in kg/m³.
    pub fn frustum(
        length: Real,
        proximal_radius: Real,
        distal_radius: Real,
        density: Real,
    ) -> Self {
        let (mut m, mut ms, mut iyy, mut ixx_o) = (0.0, 0.0, 0.0, 0.0);
        for (t, w) in GAUSS3 {
            let s = t * length;
            let r = proximal_radius + (distal_radius - proximal_radius) * t;
            let r2 = r * r;
            let dw = w * length * density * std::f64::consts::PI;
            m += dw * r2;
            ms += dw * r2 * s;
            iyy += dw * 0.5 * r2 * r2;
            ixx_o += dw * (0.25 * r2 * r2 + r2 * s * s);
        }
        let cy = if m > 0.0 { ms / m } else { 0.0 };
        let ixx = ixx_o - m * cy * cy;
        Self {
            mass: m,
            com: Vec3::new(0.0, -cy, 0.0),
            inertia: Mat3::from_diagonal(&Vec3::new(ixx, iyy, ixx)),
        }
    }

    /// Solid cuboid along −Y from the origin, centred on the Y axis:
    /// `length` along Y, `depth` along X (volar-dorsal), `width` along Z.
    ///
    /// ```text
    /// m = ρ L w d,  c = (0, −L/2, 0)
    /// I_xx = m(L² + w²)/12, I_yy = m(w² + d²)/12, I_zz = m(L² + d²)/12
    /// ```
    pub fn cuboid(length: Real, width: Real, depth: Real, density: Real) -> Self {
        let m = density * length * width * depth;
        let (l2, w2, d2) = (length * length, width * width, depth * depth);
        Self {
            mass: m,
            com: Vec3::new(0.0, -0.5 * length, 0.0),
            inertia: Mat3::from_diagonal(&Vec3::new(
                m * (l2 + w2) / 12.0,
                m * (w2 + d2) / 12.0,
                m * (l2 + d2) / 12.0,
            )),
        }
    }

    /// The mass properties after stretching the body by `s = (sx, sy, sz)`
    /// along the segment axes at constant density.
    ///
    /// ```text
    /// m' = m·sx·sy·sz,   c' = S c,   S = diag(s)
    /// Σ  = ½ tr(I)·1 − I              (central second moment ∫ r rᵀ dm)
    /// Σ' = (m'/m) S Σ S,   I' = tr(Σ')·1 − Σ'
    /// ```
    /// Exact for any mass distribution stretched affinely.
    pub fn scaled(&self, s: &Vec3) -> Self {
        let k = s.x * s.y * s.z;
        let sm = Mat3::from_diagonal(s);
        let sigma = Mat3::identity() * (0.5 * self.inertia.trace()) - self.inertia;
        let sigma2 = sm * sigma * sm * k;
        Self {
            mass: self.mass * k,
            com: self.com.component_mul(s),
            inertia: Mat3::identity() * sigma2.trace() - sigma2,
        }
    }

    /// Physical validity: finite, m ≥ 0, inertia symmetric with non-negative
    /// principal moments that obey the triangle inequality. Returns a reason
    /// when invalid.
    pub fn check(&self) -> Result<(), String> {
        let finite = self.mass.is_finite()
            && self.com.iter().all(|x| x.is_finite())
            && self.inertia.iter().all(|x| x.is_finite());
        if !finite {
            return Err("mass properties must be finite".into());
        }
        if self.mass < 0.0 {
            return Err(format!("mass must be non-negative, got {} kg", self.mass));
        }
        let asym = (self.inertia - self.inertia.transpose()).amax();
        let scale = self.inertia.amax().max(1e-30);
        if asym > 1e-9 * scale {
            return Err("inertia tensor must be symmetric".into());
        }
        let eig = self.inertia.symmetric_eigenvalues();
        let tol = 1e-9 * scale;
        if eig.iter().any(|&e| e < -tol) {
            return Err("inertia tensor must be positive semi-definite".into());
        }
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        if a + b < c - tol || a + c < b - tol || b + c < a - tol {
            return Err("principal moments of inertia violate the triangle inequality".into());
        }
        if self.mass == 0.0 && scale > 1e-30 && self.inertia.amax() > 0.0 {
            return Err("a massless segment cannot have inertia".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frustum_with_equal_radii_is_a_cylinder() {
        // closed forms: m = ρπr²L, I_axial = ½ m r², I_transverse = m(3r² + L²)/12
        let (l, r, rho) = (0.04, 0.009, 1100.0);
        let p = MassProperties::frustum(l, r, r, rho);
        let m = rho * std::f64::consts::PI * r * r * l;
        assert!((p.mass - m).abs() < 1e-15);
        assert!((p.com.y + l / 2.0).abs() < 1e-15);
        assert!((p.inertia[(1, 1)] - 0.5 * m * r * r).abs() < 1e-18);
        assert!((p.inertia[(0, 0)] - m * (3.0 * r * r + l * l) / 12.0).abs() < 1e-18);
    }

    #[test]
    fn frustum_with_zero_tip_is_a_cone() {
        // closed forms for a solid cone of base radius r, height h:
        // m = ρπr²h/3, centroid h/4 from the base, I_axial = 3/10 m r²,
        // I_transverse (centroid) = 3/20 m r² + 3/80 m h²
        let (h, r, rho) = (0.03, 0.01, 1000.0);
        let p = MassProperties::frustum(h, r, 0.0, rho);
        let m = rho * std::f64::consts::PI * r * r * h / 3.0;
        assert!((p.mass - m).abs() / m < 1e-14);
        assert!((p.com.y + h / 4.0).abs() < 1e-15);
        assert!((p.inertia[(1, 1)] - 0.3 * m * r * r).abs() / (m * r * r) < 1e-13);
        let it = 0.15 * m * r * r + 3.0 / 80.0 * m * h * h;
        assert!((p.inertia[(0, 0)] - it).abs() / it < 1e-13);
    }

    #[test]
    fn scaling_a_cuboid_equals_the_scaled_cuboid() {
        let a = MassProperties::cuboid(0.06, 0.02, 0.03, 1100.0);
        let s = Vec3::new(1.2, 0.9, 1.1);
        // cuboid depth is along X, length along Y, width along Z
        let b = MassProperties::cuboid(0.06 * 0.9, 0.02 * 1.1, 0.03 * 1.2, 1100.0);
        let c = a.scaled(&s);
        assert!((b.mass - c.mass).abs() < 1e-15);
        assert!((b.com - c.com).norm() < 1e-15);
        assert!((b.inertia - c.inertia).norm() < 1e-15);
    }

    #[test]
    fn check_rejects_unphysical_inertia() {
        let mut p = MassProperties::cuboid(0.05, 0.02, 0.02, 1100.0);
        assert!(p.check().is_ok());
        p.inertia[(0, 0)] = 10.0 * (p.inertia[(1, 1)] + p.inertia[(2, 2)]);
        assert!(p.check().is_err());
        p = MassProperties::cuboid(0.05, 0.02, 0.02, 1100.0);
        p.mass = -1.0;
        assert!(p.check().is_err());
    }
}
