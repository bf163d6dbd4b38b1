//! Symmetric banded matrices and their Cholesky factor: the discrete track's matrices
//! (docs/model.md §11 "Numerics"). A track of N unknowns with half-bandwidth p costs N·p² to
//! factorise and about 4·N·p per solve, so each time step is linear in the unknowns.

/// A symmetric matrix of half-bandwidth `p`, its lower band stored row by row: entry (i, i − k)
/// at `i * (p + 1) + k`, k = 0..=p.
#[derive(Debug, Clone, PartialEq)]
pub struct Banded {
    n: usize,
    p: usize,
    band: Vec<f64>,
}

impl Banded {
    pub fn zeros(n: usize, p: usize) -> Self {
        Self {
            n,
            p,
            band: vec![0.0; n * (p + 1)],
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    pub fn half_bandwidth(&self) -> usize {
        self.p
    }

    /// Adds `v` to entries (i, j) and (j, i). Panics when |i − j| exceeds the bandwidth: the
    /// assembly's numbering guarantees it does not.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let k = r - c;
        assert!(
            k <= self.p,
            "entry ({i}, {j}) is outside the band {}",
            self.p
        );
        self.band[r * (self.p + 1) + k] += v;
    }

    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let k = r - c;
        if k > self.p {
            0.0
        } else {
            self.band[r * (self.p + 1) + k]
        }
    }

    /// a·A + b·B, both of this shape.
    pub fn combined(&self, a: f64, other: &Self, b: f64) -> Self {
        assert_eq!((self.n, self.p), (other.n, other.p));
        Self {
            n: self.n,
            p: self.p,
            band: self
                .band
                .iter()
                .zip(&other.band)
                .map(|(x, y)| a * x + b * y)
                .collect(),
        }
    }

    /// y += A x.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        // The track's bandwidths unrolled (no index arrays, the band's zeros multiplied too);
        // any other in general.
        match self.p {
            3 => self.mul_add_fixed::<3>(x, y),
            4 => self.mul_add_fixed::<4>(x, y),
            5 => self.mul_add_fixed::<5>(x, y),
            6 => self.mul_add_fixed::<6>(x, y),
            _ => self.mul_add_any(x, y),
        }
    }

    fn mul_add_fixed<const P: usize>(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        if n <= P {
            return self.mul_add_any(x, y);
        }
        let w = P + 1;
        for i in 0..P {
            let row = &self.band[i * w..(i + 1) * w];
            let mut acc = row[0] * x[i];
            for k in 1..=i {
                acc += row[k] * x[i - k];
                y[i - k] += row[k] * x[i];
            }
            y[i] += acc;
        }
        for i in P..n {
            let row = &self.band[i * w..i * w + w];
            let xs = &x[i - P..=i];
            let xi = xs[P];
            let mut acc = row[0] * xi;
            let ys = &mut y[i - P..=i];
            for k in 1..=P {
                acc += row[k] * xs[P - k];
                ys[P - k] += row[k] * xi;
            }
            ys[P] += acc;
        }
    }

    fn mul_add_any(&self, x: &[f64], y: &mut [f64]) {
        let (n, p) = (self.n, self.p);
        let w = p + 1;
        for i in 0..n {
            let row = &self.band[i * w..(i + 1) * w];
            let mut acc = row[0] * x[i];
            let kmax = p.min(i);
            for k in 1..=kmax {
                let a = row[k];
                acc += a * x[i - k];
                // The upper triangle by symmetry: (i − k, i).
                y[i - k] += a * x[i];
            }
            y[i] += acc;
        }
    }

    /// The Cholesky factor L (A = L Lᵀ), or `None` when A is not positive definite.
    pub fn cholesky(&self) -> Option<Cholesky> {
        let (n, p) = (self.n, self.p);
        let w = p + 1;
        let mut l = self.band.clone();
        let mut inv_diag = vec![0.0; n];
        for i in 0..n {
            let j0 = i.saturating_sub(p);
            for j in j0..i {
                // L(i, j) = (A(i, j) − Σ_m L(i, m) L(j, m)) / L(j, j), m from max(i, j) − p.
                let mut s = l[i * w + (i - j)];
                let m0 = j0.max(j.saturating_sub(p));
                for m in m0..j {
                    s -= l[i * w + (i - m)] * l[j * w + (j - m)];
                }
                l[i * w + (i - j)] = s * inv_diag[j];
            }
            let mut d = l[i * w];
            for m in j0..i {
                let v = l[i * w + (i - m)];
                d -= v * v;
            }
            if d.is_nan() || d <= 0.0 || !d.is_finite() {
                return None;
            }
            let r = d.sqrt();
            l[i * w] = r;
            inv_diag[i] = 1.0 / r;
        }
        Some(Cholesky { n, p, l, inv_diag })
    }
}

/// The banded Cholesky factor of a [`Banded`] matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Cholesky {
    n: usize,
    p: usize,
    l: Vec<f64>,
    inv_diag: Vec<f64>,
}

impl Cholesky {
    /// Solves A x = b in place.
    pub fn solve(&self, b: &mut [f64]) {
        // The track's bandwidths, with the loops unrolled; any other in general.
        match self.p {
            3 => self.solve_fixed::<3>(b),
            4 => self.solve_fixed::<4>(b),
            5 => self.solve_fixed::<5>(b),
            6 => self.solve_fixed::<6>(b),
            _ => self.solve_any(b),
        }
    }

    fn solve_fixed<const P: usize>(&self, b: &mut [f64]) {
        let n = self.n;
        let w = P + 1;
        if n <= P {
            return self.solve_any(b);
        }
        let (l, inv) = (&self.l, &self.inv_diag);
        // Forward: L y = b.
        for i in 0..P {
            let mut s = b[i];
            for k in 1..=i {
                s -= l[i * w + k] * b[i - k];
            }
            b[i] = s * inv[i];
        }
        // The last P values ride in registers (`win[k]` is b[i − 1 − k]), so each row waits on
        // one product and one difference, not on a store and a load.
        let mut win = [0.0; P];
        for (k, v) in win.iter_mut().enumerate() {
            *v = b[P - 1 - k];
        }
        for i in P..n {
            let row = &l[i * w..i * w + w];
            let mut s = b[i];
            for k in (2..=P).rev() {
                s -= row[k] * win[k - 1];
            }
            let x = (s - row[1] * win[0]) * inv[i];
            b[i] = x;
            for k in (1..P).rev() {
                win[k] = win[k - 1];
            }
            win[0] = x;
        }
        // Backward: Lᵀ x = y, column by column; `win[k]` holds b[i − k] as updated so far.
        for (k, v) in win.iter_mut().enumerate() {
            *v = b[n - 1 - k];
        }
        for i in (P..n).rev() {
            let x = win[0] * inv[i];
            b[i] = x;
            let row = &l[i * w..i * w + w];
            for k in 0..P - 1 {
                win[k] = win[k + 1] - row[k + 1] * x;
            }
            win[P - 1] = b[i - P] - row[P] * x;
        }
        for (k, v) in win.iter().enumerate() {
            b[P - 1 - k] = *v;
        }
        for i in (0..P).rev() {
            let x = b[i] * inv[i];
            b[i] = x;
            for k in 1..=i {
                b[i - k] -= l[i * w + k] * x;
            }
        }
    }

    fn solve_any(&self, b: &mut [f64]) {
        let (n, p) = (self.n, self.p);
        let w = p + 1;
        for i in 0..n {
            let row = &self.l[i * w..(i + 1) * w];
            let mut s = b[i];
            for k in 1..=p.min(i) {
                s -= row[k] * b[i - k];
            }
            b[i] = s * self.inv_diag[i];
        }
        for i in (0..n).rev() {
            let x = b[i] * self.inv_diag[i];
            b[i] = x;
            // Subtract column i of Lᵀ: rows i − k of the forward system.
            let row = &self.l[i * w..(i + 1) * w];
            for k in 1..=p.min(i) {
                b[i - k] -= row[k] * x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense symmetric positive definite banded matrix, its product and its solve against a
    /// dense Gaussian elimination.
    #[test]
    fn solves_like_dense_elimination() {
        let (n, p) = (23, 4);
        let mut a = Banded::zeros(n, p);
        for i in 0..n {
            a.add(i, i, 10.0 + i as f64 * 0.1);
            for k in 1..=p {
                if i + k < n {
                    a.add(i, i + k, 1.0 / (1.0 + k as f64 + i as f64 * 0.05));
                }
            }
        }
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() + 0.2).collect();
        let mut b = vec![0.0; n];
        a.mul_add(&x, &mut b);
        // The product against the dense one.
        for i in 0..n {
            let dense: f64 = (0..n).map(|j| a.get(i, j) * x[j]).sum();
            assert!((dense - b[i]).abs() < 1e-12, "row {i}");
        }
        let f = a.cholesky().expect("positive definite");
        let mut y = b.clone();
        f.solve(&mut y);
        for i in 0..n {
            assert!((y[i] - x[i]).abs() < 1e-12, "x[{i}] {} vs {}", y[i], x[i]);
        }
    }

    /// Every unrolled bandwidth solves as the general loop does.
    #[test]
    fn every_bandwidth_solves() {
        for p in 1..=8 {
            let n = 31;
            let mut a = Banded::zeros(n, p);
            for i in 0..n {
                a.add(i, i, 20.0 + i as f64 * 0.1);
                for k in 1..=p {
                    if i + k < n {
                        a.add(i, i + k, 1.0 / (1.0 + k as f64 + i as f64 * 0.05));
                    }
                }
            }
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
            let mut b = vec![0.0; n];
            a.mul_add(&x, &mut b);
            for i in 0..n {
                let dense: f64 = (0..n).map(|j| a.get(i, j) * x[j]).sum();
                assert!((dense - b[i]).abs() < 1e-12, "p {p} row {i}");
            }
            a.cholesky().expect("positive definite").solve(&mut b);
            for i in 0..n {
                assert!((b[i] - x[i]).abs() < 1e-12, "p {p} x[{i}]");
            }
        }
    }

    #[test]
    fn refuses_an_indefinite_matrix() {
        let mut a = Banded::zeros(3, 1);
        a.add(0, 0, 1.0);
        a.add(1, 1, 1.0);
        a.add(2, 2, 1.0);
        a.add(0, 1, 2.0);
        assert!(a.cholesky().is_none());
    }
}
