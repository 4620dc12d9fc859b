//! The iteration matrix I − hγJ of the implicit (ESDIRK) and linearly
//! implicit (Rosenbrock-W) methods, factorised by Gaussian elimination with
//! partial pivoting (Golub & Van Loan, *Matrix Computations*, 4th ed.,
//! 2013, Alg. 3.4.1) in buffers kept across steps: no allocation per
//! factorisation or solve.
//!
//! A Jacobian of a second-order system in (positions, velocities),
//! J = [[0, I], [A, B]] (its upper half exactly that: a PD-controlled
//! chain's J̃), is solved through its half-size Schur complement: with
//! c = hγ, (I − cJ)(x, v) = (r, s) is
//!
//! ```text
//! (I − cB − c²A) v = s + cA r,   x = r + c v
//! ```
//!
//! an m × m factorisation (m = n/2) instead of n × n, 2m³/3 flops
//! against 2n³/3 = 16m³/3, and ~4m² per solve (cA r, then the two
//! triangles) against 2n² = 8m². On the PD fits' 6-state digits, about
//! 13 % less time per simulation (A/B runs).

use digitus_math::Real;
use nalgebra::DMatrix;

/// P M = LU of a square matrix M, row-major m × m, in place; false if a
/// pivot is zero or not finite.
fn lu_in_place(a: &mut [Real], m: usize, pivots: &mut [usize]) -> bool {
    for k in 0..m {
        let p = (k..m)
            .max_by(|&x, &y| a[x * m + k].abs().total_cmp(&a[y * m + k].abs()))
            .unwrap_or(k);
        let pivot = a[p * m + k];
        if pivot == 0.0 || !pivot.is_finite() {
            return false;
        }
        pivots[k] = p;
        if p != k {
            for j in 0..m {
                a.swap(k * m + j, p * m + j);
            }
        }
        let (upper, lower) = a.split_at_mut((k + 1) * m);
        let pivot_row = &upper[k * m + k + 1..(k + 1) * m];
        for row in lower.chunks_exact_mut(m) {
            let l = row[k] / pivot;
            row[k] = l;
            if l != 0.0 {
                for (x, u) in row[k + 1..].iter_mut().zip(pivot_row) {
                    *x -= l * u;
                }
            }
        }
    }
    true
}

/// Solve M x = b in place with [`lu_in_place`]'s factors.
fn lu_solve(a: &[Real], m: usize, pivots: &[usize], b: &mut [Real]) {
    for (k, &p) in pivots.iter().enumerate() {
        b.swap(k, p);
    }
    for (i, row) in a.chunks_exact(m).enumerate() {
        let s: Real = row[..i].iter().zip(&b[..i]).map(|(l, x)| l * x).sum();
        b[i] -= s;
    }
    for (i, row) in a.chunks_exact(m).enumerate().rev() {
        let s: Real = row[i + 1..]
            .iter()
            .zip(&b[i + 1..])
            .map(|(u, x)| u * x)
            .sum();
        b[i] = (b[i] - s) / row[i];
    }
}

/// Whether J's upper half is exactly [0, I] (n even).
fn second_order(jacobian: &DMatrix<Real>) -> bool {
    let n = jacobian.nrows();
    let m = n / 2;
    n % 2 == 0
        && n > 0
        && (0..m).all(|i| (0..n).all(|j| jacobian[(i, j)] == if j == m + i { 1.0 } else { 0.0 }))
}

/// The factors of I − hγJ for one step size, in place.
#[derive(Clone, Debug)]
pub(crate) struct IterationMatrix {
    n: usize,
    /// The LU (L unit below the diagonal, U on and above), row-major: of
    /// I − hγJ (n × n) or, for a second-order J, of its Schur complement
    /// (n/2 × n/2, the first entries).
    lu: Vec<Real>,
    /// Row exchanged with row k at elimination step k.
    pivots: Vec<usize>,
    /// hγ A for the Schur complement's right-hand side (n/2 × n/2).
    coupling: Vec<Real>,
    /// Factorised through the Schur complement.
    schur: bool,
    /// The hγ of the last factorisation, None when there is none (or it
    /// was singular).
    scale: Option<Real>,
}

impl IterationMatrix {
    /// Buffers for an n × n system, nothing factorised.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            lu: vec![0.0; n * n],
            pivots: vec![0; n],
            coupling: vec![0.0; n * n / 4],
            schur: false,
            scale: None,
        }
    }

    /// The hγ whose matrix is factorised, if any.
    pub fn scale(&self) -> Option<Real> {
        self.scale
    }

    /// Forget the factorisation (the Jacobian changed).
    pub fn clear(&mut self) {
        self.scale = None;
    }

    /// Factorise I − `scale`·J (through the Schur complement when J is
    /// second-order); false (and nothing factorised) if a pivot is zero or
    /// not finite.
    pub fn factorise(&mut self, jacobian: &DMatrix<Real>, scale: Real) -> bool {
        let n = self.n;
        self.scale = None;
        self.schur = second_order(jacobian);
        let ok = if self.schur {
            // S = I − cB − c²A, and cA kept
            let m = n / 2;
            for i in 0..m {
                for j in 0..m {
                    let (a, b) = (jacobian[(m + i, j)], jacobian[(m + i, m + j)]);
                    self.coupling[i * m + j] = scale * a;
                    self.lu[i * m + j] = -scale * b - scale * scale * a;
                }
                self.lu[i * m + i] += 1.0;
            }
            lu_in_place(&mut self.lu[..m * m], m, &mut self.pivots[..m])
        } else {
            for i in 0..n {
                for j in 0..n {
                    self.lu[i * n + j] = -scale * jacobian[(i, j)];
                }
                self.lu[i * n + i] += 1.0;
            }
            lu_in_place(&mut self.lu, n, &mut self.pivots)
        };
        if ok {
            self.scale = Some(scale);
        }
        ok
    }

    /// Solve (I − hγJ) x = b in place (b becomes x); false if nothing is
    /// factorised.
    pub fn solve(&self, b: &mut [Real]) -> bool {
        let Some(c) = self.scale else {
            return false;
        };
        let n = self.n;
        if !self.schur {
            lu_solve(&self.lu, n, &self.pivots, b);
            return true;
        }
        let m = n / 2;
        let (r, s) = b.split_at_mut(m);
        for (si, row) in s.iter_mut().zip(self.coupling.chunks_exact(m)) {
            *si += row.iter().zip(r.iter()).map(|(a, x)| a * x).sum::<Real>();
        }
        lu_solve(&self.lu[..m * m], m, &self.pivots[..m], s);
        for (x, v) in r.iter_mut().zip(s.iter()) {
            *x += c * v;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against nalgebra's LU on a matrix that needs pivoting (a zero
    /// leading entry of I − hγJ).
    #[test]
    fn solves_as_a_reference_lu() {
        let n = 4;
        let j = DMatrix::from_fn(n, n, |i, k| {
            (1.0 + i as Real) * (0.3 + k as Real).sin() + if i == k { 2.0 } else { 0.0 }
        });
        // hγ so that the (0, 0) entry 1 − hγ J₀₀ vanishes
        let scale = 1.0 / j[(0, 0)];
        let mut m = IterationMatrix::new(n);
        assert!(m.factorise(&j, scale));
        let mut a = -scale * &j;
        for i in 0..n {
            a[(i, i)] += 1.0;
        }
        assert!(a[(0, 0)].abs() < 1e-15);
        let b: Vec<Real> = (0..n).map(|i| 1.0 - 0.5 * i as Real).collect();
        let mut x = b.clone();
        assert!(m.solve(&mut x));
        let reference = a
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&b))
            .unwrap_or_else(|| panic!("singular"));
        for i in 0..n {
            assert!((x[i] - reference[i]).abs() < 1e-12, "{x:?} vs {reference}");
        }
        // and the residual of the system itself
        let r = &a * nalgebra::DVector::from_column_slice(&x);
        for i in 0..n {
            assert!((r[i] - b[i]).abs() < 1e-12);
        }
    }

    /// A second-order J = [[0, I], [A, B]] through the Schur complement
    /// against the full system's solution by nalgebra.
    #[test]
    fn a_second_order_jacobian_solves_through_its_schur_complement() {
        let m = 3;
        let n = 2 * m;
        let mut j = DMatrix::<Real>::zeros(n, n);
        for i in 0..m {
            j[(i, m + i)] = 1.0;
            for k in 0..m {
                j[(m + i, k)] = -400.0 * (1.0 + (i + 2 * k) as Real).cos();
                j[(m + i, m + k)] = -30.0 * (0.5 + (2 * i + k) as Real).sin();
            }
        }
        assert!(second_order(&j));
        let scale = 0.02;
        let mut it = IterationMatrix::new(n);
        assert!(it.factorise(&j, scale));
        assert!(it.schur);
        let mut a = -scale * &j;
        for i in 0..n {
            a[(i, i)] += 1.0;
        }
        let b: Vec<Real> = (0..n).map(|i| (1.7 * i as Real).sin()).collect();
        let mut x = b.clone();
        assert!(it.solve(&mut x));
        let reference = a
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&b))
            .unwrap_or_else(|| panic!("singular"));
        for i in 0..n {
            assert!(
                (x[i] - reference[i]).abs() < 1e-12 * reference.amax(),
                "{x:?} vs {reference}"
            );
        }
        // an upper half not exactly [0, I]: the full factorisation
        j[(0, m)] = 1.0 + 1e-15;
        assert!(!second_order(&j));
        assert!(it.factorise(&j, scale));
        assert!(!it.schur);
    }

    #[test]
    fn a_singular_matrix_is_refused() {
        // J = I/hγ: I − hγJ = 0
        let j = DMatrix::<Real>::identity(3, 3) * 4.0;
        let mut m = IterationMatrix::new(3);
        assert!(!m.factorise(&j, 0.25));
        assert_eq!(m.scale(), None);
        let mut b = [1.0, 2.0, 3.0];
        assert!(!m.solve(&mut b));
    }
}
