//! Small dense real matrices (row-major): the vehicles' Newmark matrices and the contact
//! systems of one vehicle's wheels (a few to a few tens of unknowns).

/// The inverse of the n×n matrix `a` by Gauss–Jordan elimination with partial pivoting, or `None`
/// when it is singular.
pub fn inverse(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for col in 0..n {
        let pivot =
            (col..n).max_by(|&x, &y| m[x * n + col].abs().total_cmp(&m[y * n + col].abs()))?;
        let p = m[pivot * n + col];
        if p.abs() < 1e-300 || !p.is_finite() {
            return None;
        }
        if pivot != col {
            for j in 0..n {
                m.swap(pivot * n + j, col * n + j);
                inv.swap(pivot * n + j, col * n + j);
            }
        }
        let r = 1.0 / p;
        for j in 0..n {
            m[col * n + j] *= r;
            inv[col * n + j] *= r;
        }
        for i in 0..n {
            let f = m[i * n + col];
            if i != col && f != 0.0 {
                for j in 0..n {
                    m[i * n + j] -= f * m[col * n + j];
                    inv[i * n + j] -= f * inv[col * n + j];
                }
            }
        }
    }
    Some(inv)
}

/// Solves a x = b (n×n, row-major) in place of `b` by elimination with partial pivoting; `false`
/// when a is singular. `a` is overwritten.
pub fn solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for col in 0..n {
        let Some(pivot) =
            (col..n).max_by(|&x, &y| a[x * n + col].abs().total_cmp(&a[y * n + col].abs()))
        else {
            return false;
        };
        let p = a[pivot * n + col];
        if p.abs() < 1e-300 || !p.is_finite() {
            return false;
        }
        if pivot != col {
            for j in 0..n {
                a.swap(pivot * n + j, col * n + j);
            }
            b.swap(pivot, col);
        }
        for i in col + 1..n {
            let f = a[i * n + col] / p;
            if f != 0.0 {
                for j in col..n {
                    a[i * n + j] -= f * a[col * n + j];
                }
                b[i] -= f * b[col];
            }
        }
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

/// y = A x (n×n, row-major).
pub fn mul(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = x.len();
    for (i, out) in y.iter_mut().enumerate() {
        *out = a[i * n..(i + 1) * n]
            .iter()
            .zip(x)
            .map(|(p, q)| p * q)
            .sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_solve_agree_with_the_matrix() {
        let n = 4;
        let a = [
            4.0, 1.0, 0.0, 2.0, //
            1.0, 0.0, 3.0, 1.0, //
            0.0, 2.0, 5.0, 0.0, //
            2.0, 1.0, 0.0, 6.0,
        ];
        let inv = inverse(&a, n).expect("regular");
        for i in 0..n {
            for j in 0..n {
                let p: f64 = (0..n).map(|k| a[i * n + k] * inv[k * n + j]).sum();
                assert!((p - if i == j { 1.0 } else { 0.0 }).abs() < 1e-13);
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut b = [0.0; 4];
        mul(&a, &x, &mut b);
        let mut m = a;
        assert!(solve(&mut m, &mut b, n));
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-13);
        }
        assert!(inverse(&[1.0, 2.0, 2.0, 4.0], 2).is_none());
    }
}
