//! Small dense complex linear algebra for the vehicle (≤ a few dozen DOFs) and the interaction
//! matrix (one row per axle). Gaussian elimination with partial pivoting is exact enough at
//! these sizes and keeps a heavy linear-algebra dependency out of the build.

use num_complex::Complex64;

/// A row-major square complex matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct CMatrix {
    pub n: usize,
    pub data: Vec<Complex64>,
}

impl CMatrix {
    pub fn zeros(n: usize) -> Self {
        Self {
            n,
            data: vec![Complex64::new(0.0, 0.0); n * n],
        }
    }

    #[inline]
    pub fn get(&self, i: usize, j: usize) -> Complex64 {
        self.data[i * self.n + j]
    }

    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: Complex64) {
        self.data[i * self.n + j] = v;
    }

    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: Complex64) {
        self.data[i * self.n + j] += v;
    }

    /// Solves `self · X = B` for the columns of `b` (each of length n), in place of `b`.
    /// Returns `None` when the matrix is singular to working precision.
    pub fn solve_columns(&self, b: &mut [Vec<Complex64>]) -> Option<()> {
        let n = self.n;
        let mut a = self.data.clone();
        let scale = a.iter().map(|v| v.norm()).fold(0.0_f64, f64::max);
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let mut perm: Vec<usize> = (0..n).collect();
        for col in 0..n {
            let (piv, piv_abs) =
                (col..n)
                    .map(|r| (r, a[r * n + col].norm()))
                    .fold(
                        (col, -1.0),
                        |best, cur| if cur.1 > best.1 { cur } else { best },
                    );
            if piv_abs <= scale * 1e-15 {
                return None;
            }
            if piv != col {
                for j in 0..n {
                    a.swap(col * n + j, piv * n + j);
                }
                perm.swap(col, piv);
            }
            let d = a[col * n + col];
            for r in col + 1..n {
                let f = a[r * n + col] / d;
                if f == Complex64::new(0.0, 0.0) {
                    continue;
                }
                a[r * n + col] = f;
                for j in col + 1..n {
                    let t = a[col * n + j];
                    a[r * n + j] -= f * t;
                }
            }
        }
        for rhs in b.iter_mut() {
            let mut x: Vec<Complex64> = perm.iter().map(|&p| rhs[p]).collect();
            for i in 0..n {
                let mut s = x[i];
                for j in 0..i {
                    s -= a[i * n + j] * x[j];
                }
                x[i] = s;
            }
            for i in (0..n).rev() {
                let mut s = x[i];
                for j in i + 1..n {
                    s -= a[i * n + j] * x[j];
                }
                x[i] = s / a[i * n + i];
            }
            *rhs = x;
        }
        Some(())
    }

    /// Columns `indices` of the inverse: the solutions for unit right-hand sides.
    pub fn inverse_columns(&self, indices: &[usize]) -> Option<Vec<Vec<Complex64>>> {
        let mut cols: Vec<Vec<Complex64>> = indices
            .iter()
            .map(|&j| {
                let mut e = vec![Complex64::new(0.0, 0.0); self.n];
                e[j] = Complex64::new(1.0, 0.0);
                e
            })
            .collect();
        self.solve_columns(&mut cols)?;
        Some(cols)
    }

    /// The inverse, or `None` when singular.
    pub fn inverse(&self) -> Option<CMatrix> {
        let n = self.n;
        let cols = self.inverse_columns(&(0..n).collect::<Vec<_>>())?;
        let mut inv = CMatrix::zeros(n);
        for (j, col) in cols.iter().enumerate() {
            for (i, v) in col.iter().enumerate() {
                inv.set(i, j, *v);
            }
        }
        Some(inv)
    }

    /// `self · x`.
    pub fn mul_vec(&self, x: &[Complex64]) -> Vec<Complex64> {
        (0..self.n)
            .map(|i| (0..self.n).map(|j| self.get(i, j) * x[j]).sum())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system() {
        // A = [[2, i], [1, 3]], x = [1, -1+i] → b = A x.
        let mut a = CMatrix::zeros(2);
        a.set(0, 0, Complex64::new(2.0, 0.0));
        a.set(0, 1, Complex64::new(0.0, 1.0));
        a.set(1, 0, Complex64::new(1.0, 0.0));
        a.set(1, 1, Complex64::new(3.0, 0.0));
        let x = vec![Complex64::new(1.0, 0.0), Complex64::new(-1.0, 1.0)];
        let mut b = vec![a.mul_vec(&x)];
        a.solve_columns(&mut b).unwrap();
        for (got, want) in b[0].iter().zip(&x) {
            assert!((got - want).norm() < 1e-14);
        }
    }

    #[test]
    fn refuses_a_singular_matrix() {
        let mut a = CMatrix::zeros(2);
        a.set(0, 0, Complex64::new(1.0, 0.0));
        a.set(0, 1, Complex64::new(2.0, 0.0));
        a.set(1, 0, Complex64::new(2.0, 0.0));
        a.set(1, 1, Complex64::new(4.0, 0.0));
        assert!(a.inverse().is_none());
    }
}
