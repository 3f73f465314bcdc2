//! The two-link arm's inertial parameters as one vector, and the directions the regressor can
//! never see, shared by the adaptive baselines' theory tests.

use armlab::arm::{Arm, LINK_PARAMS, Params};
use armlab::scenario::LINKS;
use nalgebra::{SMatrix, SVector};

/// Number of inertial parameters of the two-link arm.
pub const P: usize = LINK_PARAMS * LINKS;

/// A parameter set as one vector, link by link.
pub fn flat(a: &Params<LINKS>) -> SVector<f64, P> {
    SVector::from_iterator(a.iter().flatten().copied())
}

/// Σ YᵀY over random states: its null space is the regressor's own (the directions gradient
/// adaptation never moves), whatever the path.
pub fn null_space(arm: &Arm<LINKS>) -> SMatrix<f64, P, P> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut m = SMatrix::<f64, P, P>::zeros();
    for _ in 0..200 {
        let [q, qd, a, b] = [3.0, 3.0, 3.0, 10.0]
            .map(|s| SVector::<f64, LINKS>::from_fn(|_, _| rng.gen_range(-s..s)));
        let y = arm.regressor(&q, &qd, &a, &b);
        let cols: Vec<_> = y.cols.iter().flatten().copied().collect();
        let y = SMatrix::<f64, LINKS, P>::from_columns(&cols);
        m += y.transpose() * y;
    }
    m
}

/// The part of a parameter error the regressor can see: its projection off the null space.
pub fn identifiable(arm: &Arm<LINKS>, err: &SVector<f64, P>) -> f64 {
    let e = null_space(arm).symmetric_eigen();
    let top = e.eigenvalues.max();
    (0..P)
        .filter(|&i| e.eigenvalues[i] >= 1e-12 * top)
        .map(|i| e.eigenvectors.column(i).dot(err).powi(2))
        .sum::<f64>()
        .sqrt()
}
