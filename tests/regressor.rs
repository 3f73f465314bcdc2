//! The regressor Y(q, q̇, q̇_r, q̈_r) of src/arm/regressor.rs: Y a = D q̈_r + C q̇_r + g to
//! round-off, Ḋ − 2C skew, and the parameters no motion can excite.

mod common;
use common::arms::general_arm;

use armlab::arm::{Arm, VecN, paper_arm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec<const N: usize>(rng: &mut ChaCha8Rng, scale: f64) -> VecN<N> {
    VecN::from_fn(|_, _| rng.gen_range(-scale..scale))
}

/// The regressor identity Y a = D q̈_r + C q̇_r + g, at random states, to round-off; and the
/// C it uses reproduces the model's own h = C q̇ + g.
fn regressor_identity<const N: usize>(arm: &Arm<N>, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = arm.params();
    for _ in 0..200 {
        let q = random_vec::<N>(&mut rng, 3.0);
        let qd = random_vec::<N>(&mut rng, 4.0);
        let qd_r = random_vec::<N>(&mut rng, 4.0);
        let qdd_r = random_vec::<N>(&mut rng, 20.0);
        let g = arm.bias(&q, &VecN::zeros());
        let c = arm.coriolis_matrix(&q, &qd);
        let want = arm.mass_matrix(&q) * qdd_r + c * qd_r + g;
        let got = arm.regressor(&q, &qd, &qd_r, &qdd_r).apply(&a);
        let scale = want.amax().max(1.0);
        assert!(
            (got - want).amax() < 1e-12 * scale,
            "Y a = {got}, D q̈_r + C q̇_r + g = {want}"
        );
        let h = arm.bias(&q, &qd);
        assert!((c * qd + g - h).amax() < 1e-12 * h.amax().max(1.0));
    }
}

#[test]
fn regressor_times_parameters_is_d_qdd_r_plus_c_qd_r_plus_g_to_roundoff() {
    regressor_identity(&general_arm(), 1);
    regressor_identity(&paper_arm(), 2);
    regressor_identity(&Arm::uniform_rods([1.0, 0.7], [0.8, 2.4], 9.81), 3);
}

#[test]
fn d_dot_minus_two_c_is_skew_symmetric() {
    // Ḋ by central differences along q̇: truncation O(h²) ≈ 1e-10 and round-off
    // ≈ 1e-16 · |D| / h ≈ 1e-10 with h = 1e-5, so 1e-7 separates a wrong C by orders.
    let arm = general_arm();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let h = 1e-5;
    for _ in 0..100 {
        let q = random_vec::<3>(&mut rng, 3.0);
        let qd = random_vec::<3>(&mut rng, 4.0);
        let d_dot = (arm.mass_matrix(&(q + qd * h)) - arm.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let n = d_dot - arm.coriolis_matrix(&q, &qd) * 2.0;
        assert!((n + n.transpose()).amax() < 1e-7, "Ḋ − 2C = {n}");
        // xᵀ(Ḋ − 2C)x = 0 for any x: the property Slotine–Li's proof uses.
        let x = random_vec::<3>(&mut rng, 1.0);
        assert!(x.dot(&(n * x)).abs() < 1e-7);
    }
}

#[test]
fn first_link_mass_is_never_excited() {
    // Its centre of mass turns about the fixed base joint: only m c and Ī enter.
    let arm = general_arm();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let [q, qd, a, b] = [3.0, 4.0, 4.0, 20.0].map(|s| random_vec::<3>(&mut rng, s));
        assert_eq!(
            arm.regressor(&q, &qd, &a, &b).cols[0][0],
            VecN::<3>::zeros()
        );
    }
}
