//! Small dense linear algebra on row-major slices, in place, for the baselines whose sizes are
//! known only at run time (a stack of recorded points, a trained basis): the closed loop then
//! allocates nothing, as with the fixed-size types everywhere else.

/// Solve A X = B for symmetric positive-definite A (m × m, row-major), overwriting B
/// (m × `nrhs`, row-major) with X and A with its Cholesky factor. False (and A, B garbage) when A
/// is not positive definite.
pub fn cholesky_solve(a: &mut [f64], m: usize, b: &mut [f64], nrhs: usize) -> bool {
    for j in 0..m {
        let mut d = a[j * m + j];
        for k in 0..j {
            d -= a[j * m + k] * a[j * m + k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[j * m + j] = d;
        for i in j + 1..m {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= a[i * m + k] * a[j * m + k];
            }
            a[i * m + j] = s / d;
        }
    }
    for c in 0..nrhs {
        // L y = b, then Lᵀ x = y.
        for i in 0..m {
            let mut s = b[i * nrhs + c];
            for k in 0..i {
                s -= a[i * m + k] * b[k * nrhs + c];
            }
            b[i * nrhs + c] = s / a[i * m + i];
        }
        for i in (0..m).rev() {
            let mut s = b[i * nrhs + c];
            for k in i + 1..m {
                s -= a[k * m + i] * b[k * nrhs + c];
            }
            b[i * nrhs + c] = s / a[i * m + i];
        }
    }
    true
}

/// The eigenvalues of a symmetric m × m matrix (row-major, destroyed), ascending, into `out`:
/// cyclic Jacobi rotations until the off-diagonal part is below 1e-15 of the matrix's norm.
pub fn sym_eigenvalues(a: &mut [f64], m: usize, out: &mut [f64]) {
    let norm: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    for _sweep in 0..64 {
        let off: f64 = (0..m)
            .flat_map(|i| (0..m).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * m + j] * a[i * m + j])
            .sum::<f64>()
            .sqrt();
        if off <= 1e-15 * norm || off == 0.0 {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[p * m + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * m + q] - a[p * m + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..m {
                    let (akp, akq) = (a[k * m + p], a[k * m + q]);
                    a[k * m + p] = c * akp - s * akq;
                    a[k * m + q] = s * akp + c * akq;
                }
                for k in 0..m {
                    let (apk, aqk) = (a[p * m + k], a[q * m + k]);
                    a[p * m + k] = c * apk - s * aqk;
                    a[q * m + k] = s * apk + c * aqk;
                }
            }
        }
    }
    for (i, o) in out.iter_mut().enumerate().take(m) {
        *o = a[i * m + i];
    }
    out[..m].sort_by(f64::total_cmp);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_jacobi_finds_the_spectrum_of_a_known_matrix() {
        // A = Q diag(1, 4, 9) Qᵀ for a rotation Q: eigenvalues 1, 4, 9; A x = b checked by A x.
        let (c, s) = (0.6f64, 0.8f64);
        let q = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [1.0, 4.0, 9.0];
        let mut a = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                a[i * 3 + j] = (0..3).map(|k| q[i][k] * d[k] * q[j][k]).sum();
            }
        }
        let mut e = [0.0; 3];
        let mut work = a;
        sym_eigenvalues(&mut work, 3, &mut e);
        for (x, y) in e.iter().zip(d) {
            assert!((x - y).abs() < 1e-12, "{e:?}");
        }
        let b = [1.0, -2.0, 0.5, 3.0, 0.0, 1.0];
        let mut x = b;
        let mut f = a;
        assert!(cholesky_solve(&mut f, 3, &mut x, 2));
        for col in 0..2 {
            for i in 0..3 {
                let ax: f64 = (0..3).map(|k| a[i * 3 + k] * x[k * 2 + col]).sum();
                assert!((ax - b[i * 2 + col]).abs() < 1e-12);
            }
        }
        let mut not_pd = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_solve(&mut not_pd, 2, &mut [1.0, 1.0], 1));
    }
}
