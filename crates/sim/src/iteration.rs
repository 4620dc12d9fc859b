//! The iteration matrix I − hγJ of the implicit (ESDIRK) and linearly
//! implicit (Rosenbrock-W) methods, factorised by Gaussian elimination with
//! partial pivoting (Golub & Van Loan, *Matrix Computations*, 4th ed.,
//! 2013, Alg. 3.4.1) in buffers kept across steps: no allocation per
//! factorisation or solve.

use digitus_math::Real;
use nalgebra::DMatrix;

/// P(I − hγJ) = LU of one step size, in place.
#[derive(Clone, Debug)]
pub(crate) struct IterationMatrix {
    n: usize,
    /// L (unit diagonal, below) and U (on and above), row-major n × n.
    lu: Vec<Real>,
    /// Row exchanged with row k at elimination step k.
    pivots: Vec<usize>,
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

    /// Factorise I − `scale`·J; false (and nothing factorised) if a pivot
    /// is zero or not finite.
    pub fn factorise(&mut self, jacobian: &DMatrix<Real>, scale: Real) -> bool {
        let n = self.n;
        let a = &mut self.lu;
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = -scale * jacobian[(i, j)];
            }
            a[i * n + i] += 1.0;
        }
        self.scale = None;
        for k in 0..n {
            let p = (k..n)
                .max_by(|&x, &y| a[x * n + k].abs().total_cmp(&a[y * n + k].abs()))
                .unwrap_or(k);
            let pivot = a[p * n + k];
            if pivot == 0.0 || !pivot.is_finite() {
                return false;
            }
            self.pivots[k] = p;
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
            }
            let (upper, lower) = a.split_at_mut((k + 1) * n);
            let pivot_row = &upper[k * n + k + 1..(k + 1) * n];
            for row in lower.chunks_exact_mut(n) {
                let l = row[k] / pivot;
                row[k] = l;
                if l != 0.0 {
                    for (x, u) in row[k + 1..].iter_mut().zip(pivot_row) {
                        *x -= l * u;
                    }
                }
            }
        }
        self.scale = Some(scale);
        true
    }

    /// Solve (I − hγJ) x = b in place (b becomes x); false if nothing is
    /// factorised.
    pub fn solve(&self, b: &mut [Real]) -> bool {
        if self.scale.is_none() {
            return false;
        }
        let n = self.n;
        for (k, &p) in self.pivots.iter().enumerate() {
            b.swap(k, p);
        }
        for (i, row) in self.lu.chunks_exact(n).enumerate() {
            let s: Real = row[..i].iter().zip(&b[..i]).map(|(l, x)| l * x).sum();
            b[i] -= s;
        }
        for (i, row) in self.lu.chunks_exact(n).enumerate().rev() {
            let s: Real = row[i + 1..]
                .iter()
                .zip(&b[i + 1..])
                .map(|(u, x)| u * x)
                .sum();
            b[i] = (b[i] - s) / row[i];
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
