//! The compensator's training laws, each checked against its own claim.
use super::*;
use crate::control::nn::Activation;

/// A compensator with these robust laws, no momentum unless given, η = 0.1.
fn comp(robust: RobustLaw, alpha: f64) -> Compensator<2> {
    comp_with(robust, alpha, 0)
}

/// [`comp`] with a training delay of `delay` periods.
fn comp_with(robust: RobustLaw, alpha: f64, delay: usize) -> Compensator<2> {
    let cfg = NnConfig {
        hidden: vec![8],
        activation: Activation::Sigmoid,
        eta: 0.1,
        alpha,
        kp_train_factor: 1.0,
        inputs: NnInputs::Desired,
        seed: 3,
        pause_when_saturated: true,
        train_delay_periods: delay,
        step_scale: 1.0,
        loop_kd_t: 0.0,
        period_s: 0.01,
        robust,
        input_scale: None,
    };
    let mut c = Compensator::new(cfg, &MatN::identity()).unwrap();
    // Non-zero output weights, so every law has something to act on.
    for (i, w) in c.net_mut().weights_mut().iter_mut().enumerate() {
        *w += 0.05 * ((i % 7) as f64 - 3.0);
    }
    c
}

fn des(t: f64) -> Desired<2> {
    Desired {
        x: VecN::<2>::new(1.2 + 0.1 * t.sin(), 1.1),
        xd: VecN::<2>::new(0.1 * t.cos(), 0.0),
        xdd: VecN::<2>::new(-0.1 * t.sin(), 0.0),
    }
}

/// Instant k with training signal v (the first instant only primes the net).
fn step(c: &mut Compensator<2>, k: usize, v: VecN<2>) {
    c.step(
        Some(&v),
        MatN::identity(),
        MatN::identity(),
        &des(k as f64 * 0.01),
        false,
    );
}

#[test]
fn with_v_zero_sigma_leakage_decays_the_weights_at_the_predicted_rate() {
    let sigma = 0.5;
    let mut c = comp(
        RobustLaw {
            sigma,
            ..RobustLaw::default()
        },
        0.0,
    );
    step(&mut c, 0, VecN::zeros());
    let w0 = c.net().weights().to_vec();
    for k in 1..=50 {
        step(&mut c, k, VecN::zeros());
    }
    // v = 0 makes ∂I/∂w = 0, so w_k = (1 − ησ)^k w_0 exactly (up to roundoff).
    let factor = (1.0f64 - 0.1 * sigma).powi(50);
    for (w, w0) in c.net().weights().iter().zip(&w0) {
        assert!(
            (w - factor * w0).abs() <= 1e-12 * w0.abs().max(1.0),
            "{w} vs {}",
            factor * w0
        );
    }
    // With momentum α the decay follows w_{k+1} = w_k − ηλ w_k + α(w_k − w_{k−1}).
    let mut c = comp(
        RobustLaw {
            sigma,
            ..RobustLaw::default()
        },
        0.9,
    );
    step(&mut c, 0, VecN::zeros());
    let (mut prev, mut now) = (c.net().weights()[0], c.net().weights()[0]);
    for k in 1..=50 {
        step(&mut c, k, VecN::zeros());
        let next = now - 0.1 * sigma * now + 0.9 * (now - prev);
        (prev, now) = (now, next);
    }
    assert!(
        (c.net().weights()[0] - now).abs() < 1e-12,
        "{} vs {now}",
        c.net().weights()[0]
    );
}

#[test]
fn e_modification_leaks_in_proportion_to_v_and_not_at_all_when_v_is_zero() {
    let mut c = comp(
        RobustLaw {
            e_mod: 2.0,
            ..RobustLaw::default()
        },
        0.0,
    );
    step(&mut c, 0, VecN::zeros());
    let w0 = c.net().weights().to_vec();
    for k in 1..=20 {
        step(&mut c, k, VecN::zeros());
    }
    assert_eq!(c.net().weights(), &w0[..], "leakage with ‖v‖ = 0");
    // The leakage is κ‖v‖: against plain descent with the same v, the difference after one
    // step is −η κ ‖v‖ w.
    let v = VecN::<2>::new(0.3, -0.4); // ‖v‖ = 0.5
    let mut plain = comp(RobustLaw::default(), 0.0);
    let mut emod = comp(
        RobustLaw {
            e_mod: 2.0,
            ..RobustLaw::default()
        },
        0.0,
    );
    for c in [&mut plain, &mut emod] {
        step(c, 0, VecN::zeros());
    }
    let w = emod.net().weights().to_vec();
    step(&mut plain, 1, v);
    step(&mut emod, 1, v);
    for ((e, p), w) in emod
        .net()
        .weights()
        .iter()
        .zip(plain.net().weights())
        .zip(&w)
    {
        assert!((e - p - (-0.1 * 2.0 * 0.5 * w)).abs() < 1e-14);
    }
}

#[test]
fn projection_never_lets_the_weights_past_their_bound() {
    let max = 3.0;
    let mut c = comp(
        RobustLaw {
            max_weight_norm: Some(max),
            ..RobustLaw::default()
        },
        0.9,
    );
    let mut hit = false;
    for k in 0..400 {
        // Large, changing signals that plain descent would ride far past the bound.
        let v = VecN::<2>::new(50.0 * (k as f64 * 0.37).sin(), 80.0);
        step(&mut c, k, v);
        let n = c.net().weight_norm();
        assert!(n <= max * (1.0 + 1e-12), "‖w‖ = {n} at k = {k}");
        hit |= n > 0.999 * max;
    }
    assert!(
        hit,
        "the bound was never reached, so the test tested nothing"
    );
}

#[test]
fn below_the_dead_zone_nothing_changes_and_above_it_learning_goes_on() {
    let mut c = comp(
        RobustLaw {
            dead_zone_mps2: 0.1,
            ..RobustLaw::default()
        },
        0.9,
    );
    step(&mut c, 0, VecN::zeros());
    let w0 = c.net().weights().to_vec();
    for k in 1..50 {
        step(&mut c, k, VecN::<2>::new(0.06, -0.07)); // ‖v‖ ≈ 0.092 < 0.1
    }
    assert_eq!(c.net().weights(), &w0[..]);
    step(&mut c, 50, VecN::<2>::new(0.2, 0.0));
    assert_ne!(c.net().weights(), &w0[..]);
}

/// ‖a − b‖₂.
fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The weight change of one training step: prime with `g0` on inputs scaled by `input`, then
/// train on v.
fn one_step(c: &mut Compensator<2>, g0: MatN<2>, input: f64, v: VecN<2>) -> Vec<f64> {
    let mut d = des(0.0);
    d.x *= input;
    d.xd *= input;
    d.xdd *= input;
    c.step(None, g0, g0, &d, false);
    let before = c.net().weights().to_vec();
    c.step(
        Some(&v),
        MatN::identity(),
        MatN::identity(),
        &des(0.01),
        false,
    );
    c.net()
        .weights()
        .iter()
        .zip(&before)
        .map(|(a, b)| a - b)
        .collect()
}

#[test]
fn the_clipped_step_is_bounded_whatever_the_size_of_the_signal_and_shrinks_for_large_ones() {
    let mu = 4.0;
    let law = RobustLaw {
        clip_mu: mu,
        ..RobustLaw::default()
    };
    // Without momentum ‖Δw‖ = η‖g‖/(1 + μ‖g‖²) ≤ η/(2√μ) = 0.025, for v of any size.
    let mut per_v = Vec::new();
    for scale in [1e-3, 1.0, 1e3, 1e6, 1e9] {
        let v = VecN::<2>::new(scale, -scale);
        let dw = one_step(&mut comp(law, 0.0), MatN::identity(), 1.0, v);
        let n = dist(&dw, &vec![0.0; dw.len()]);
        assert!(
            n <= 0.1 / (2.0 * mu.sqrt()) * (1.0 + 1e-12),
            "scale {scale}: {n}"
        );
        assert!(n > 0.0);
        per_v.push(n / v.norm());
    }
    // It is not the literature's normalisation: the step per unit of error falls as the
    // error grows (by more than 10⁶ from ‖v‖ = 1 to 10⁹).
    assert!(per_v[4] < 1e-6 * per_v[1], "{per_v:?}");
}

/// C = max_l c_l of eq. (R1) for the 6-8-2 sigmoid net: max(1, ‖W_out‖_F / 4).
fn c_bound(c: &Compensator<2>) -> f64 {
    let w = c.net().weights();
    let out = &w[8 * 7..];
    let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
    (0.25 * norm).max(1.0)
}

#[test]
fn the_normalised_step_is_proportional_to_v_and_bounded_by_it_for_any_input_and_g() {
    let (eta, mu) = (0.1, 4.0);
    let law = RobustLaw {
        regressor_mu: mu,
        ..RobustLaw::default()
    };
    let v = VecN::<2>::new(0.3, -0.4);
    for input in [1e-3, 1.0, 1e3, 1e6, 1e9] {
        for gs in [1e-3, 1.0, 1e3, 1e6] {
            let g = MatN::<2>::new(gs, 0.3 * gs, -0.2 * gs, 0.7 * gs);
            let c0 = comp(law, 0.0);
            let bound = eta * c_bound(&c0) / (2.0 * mu.sqrt());
            let dw = one_step(&mut c0.clone(), g, input, v);
            let n = dist(&dw, &vec![0.0; dw.len()]);
            // ‖Δw‖ ≤ η‖v‖C/(2√μ), whatever the size of the inputs and of G...
            assert!(
                n <= bound * v.norm() * (1.0 + 1e-12) && n > 0.0,
                "input {input}, G {gs}: ‖Δw‖ = {n}, bound {}",
                bound * v.norm()
            );
            // ...and the step is linear in v: 1000 v gives 1000 Δw (the normaliser holds no v),
            // to the roundoff of w + Δw − w with |w| < 1 (about 1e-16 absolute, then × 1000).
            let big = one_step(&mut c0.clone(), g, input, v * 1e3);
            for (b, d) in big.iter().zip(&dw) {
                assert!(
                    (b - 1e3 * d).abs() <= 1e-9 * (1e3 * d).abs() + 1e-12,
                    "input {input}, G {gs}: {b} vs 1000 × {d}"
                );
            }
        }
    }
}

#[test]
fn with_momentum_the_normalised_step_stays_under_its_geometric_bound() {
    let (eta, mu, alpha) = (0.1, 4.0, 0.9);
    let mut c = comp(
        RobustLaw {
            regressor_mu: mu,
            ..RobustLaw::default()
        },
        alpha,
    );
    // Signals up to ‖v‖ = V on inputs from 1e-2 to 1e4: ‖Δw(t)‖ ≤ η V C/(2√μ(1 − α)).
    let big_v = 50.0;
    let (mut c_max, mut worst) = (c_bound(&c), 0.0f64);
    let mut prev = c.net().weights().to_vec();
    for k in 0..300 {
        let mut d = des(k as f64 * 0.01);
        d.x *= 10f64.powi(k % 7 - 2);
        let v = VecN::<2>::new(big_v * (k as f64 * 0.37).sin(), 0.6 * big_v);
        c.step(
            Some(&v.cap_magnitude(big_v)),
            MatN::identity() * 0.1,
            MatN::identity() * 0.1,
            &d,
            false,
        );
        let w = c.net().weights().to_vec();
        c_max = c_max.max(c_bound(&c));
        worst = worst.max(dist(&w, &prev) / c_max);
        prev = w;
    }
    let bound = eta * big_v / (2.0 * mu.sqrt() * (1.0 - alpha));
    assert!(worst <= bound, "‖Δw‖/C = {worst} > {bound}");
    // The momentum matters: the steps do add up beyond the momentum-free bound.
    assert!(worst > eta * big_v / (2.0 * mu.sqrt()), "{worst}");
}

#[test]
fn the_stability_bound_caps_the_step_at_its_share_of_g_star_over_the_tight_bound() {
    let law = RobustLaw {
        stable_step: 0.5,
        ..RobustLaw::default()
    };
    let g = MatN::<2>::new(2.0, 0.5, -0.3, 1.5);
    let v = VecN::<2>::new(0.3, -0.4);
    let mut capped = comp(law, 0.9);
    capped.cfg.eta = 1e3; // far above the bound
    // The tight bound of the pass that v will train, eq. (R3): the one primed with g, whose
    // G pair is (g, g), with no K_D T here.
    let mut probe = capped.clone();
    probe.step(None, g, g, &des(0.0), false);
    let g2 = (g.transpose() * g).symmetric_eigenvalues().max();
    // (at least the same with every layer's inputs counted unscaled, eq. R1's sum).
    let lambda = g2
        * probe
            .net()
            .jacobian_bound()
            .max(probe.net().layer_input_norm2());
    let eta_max = 0.5 * stable_gain(0.9, 0) / lambda;
    let dw = one_step(&mut capped, g, 1.0, v);
    let mut plain = comp(RobustLaw::default(), 0.9);
    plain.cfg.eta = eta_max;
    let want = one_step(&mut plain, g, 1.0, v);
    assert!(dist(&dw, &want) <= 1e-12 * dist(&want, &vec![0.0; want.len()]));
    // Below the bound η is left alone.
    let mut slow = comp(law, 0.9);
    slow.cfg.eta = 0.5 * eta_max;
    let mut plain = comp(RobustLaw::default(), 0.9);
    plain.cfg.eta = 0.5 * eta_max;
    assert_eq!(
        one_step(&mut slow, g, 1.0, v),
        one_step(&mut plain, g, 1.0, v)
    );
}

#[test]
fn the_step_scale_multiplies_the_effective_step_after_the_cap() {
    let g = MatN::<2>::new(2.0, 0.5, -0.3, 1.5);
    let v = VecN::<2>::new(0.3, -0.4);
    let capped = |scale: f64| {
        let mut c = comp(
            RobustLaw {
                stable_step: 0.5,
                ..RobustLaw::default()
            },
            0.0,
        );
        c.cfg.eta = 1e3; // far above the cap, so η itself no longer matters
        c.cfg.step_scale = scale;
        one_step(&mut c, g, 1.0, v)
    };
    let (one, three) = (capped(1.0), capped(3.0));
    // The cap binds at both: without momentum one step is exactly linear in the step.
    for (a, b) in three.iter().zip(&one) {
        // To the roundoff of w + Δw − w (|w| < 1).
        assert!(
            (a - 3.0 * b).abs() <= 1e-9 * b.abs() + 1e-15,
            "{a} vs 3 × {b}"
        );
    }
    // Plain descent: a scale of k is a rate of kη, bit for bit.
    let mut scaled = comp(RobustLaw::default(), 0.9);
    scaled.cfg.step_scale = 4.0;
    let mut plain = comp(RobustLaw::default(), 0.9);
    plain.cfg.eta = 0.4;
    assert_eq!(
        one_step(&mut scaled, g, 1.0, v),
        one_step(&mut plain, g, 1.0, v)
    );
}

#[test]
fn with_a_training_delay_v_is_paired_with_the_g_of_the_instant_it_measures() {
    // d = 1: v at instant 2 measures the Φ of instant 0, so it trains with G₀ (2I), not
    // G₁ (5I): a run whose G is 2I throughout ends with the same weights.
    let with_delay = || comp_with(RobustLaw::default(), 0.9, 1);
    let v = VecN::<2>::new(0.3, -0.4);
    let (mut a, mut b) = (with_delay(), with_delay());
    for (k, g) in [(0, 2.0), (1, 5.0), (2, 7.0)] {
        a.step(
            Some(&v),
            MatN::identity() * g,
            MatN::identity() * g,
            &des(k as f64 * 0.01),
            false,
        );
        b.step(
            Some(&v),
            MatN::identity() * 2.0,
            MatN::identity() * 2.0,
            &des(k as f64 * 0.01),
            false,
        );
    }
    assert_eq!(a.net().weights(), b.net().weights());
    let fresh = with_delay();
    assert_ne!(
        a.net().weights(),
        fresh.net().weights(),
        "no training happened"
    );
}

/// Law A with these changes over its defaults (μ = 1, no momentum, η = 1).
fn law_a(delay: usize, f: impl FnOnce(&mut RobustLaw)) -> Compensator<2> {
    let mut r = RobustLaw {
        tight_mu: 1.0,
        ..RobustLaw::default()
    };
    f(&mut r);
    let mut c = comp_with(r, 0.0, delay);
    c.cfg.eta = 1.0;
    c
}

#[test]
fn law_a_steps_by_mu_over_the_tight_bound_of_the_pass() {
    // Eq. (A1) with the bound of eq. (R3): Δw = μ ξᵀv/(c + λ̂), λ̂ = (1 + K_D T)‖GᵀG‖₂ B(net),
    // which is plain descent at η = μ/(c + λ̂), here with K_D T = 0.2 and G ≠ Gᵀ.
    let g = MatN::<2>::new(0.8, 0.2, -0.1, 0.5);
    let v = VecN::<2>::new(0.3, -0.4);
    let mut a = law_a(0, |r| r.tight_c = 1e-3);
    a.cfg.loop_kd_t = 0.2;
    let mut probe = a.clone();
    probe.step(None, g, g, &des(0.0), false);
    let gg = (g.transpose() * g).symmetric_eigenvalues().max();
    let lambda = 1.2 * gg * probe.net().jacobian_bound();
    let mut plain = comp(RobustLaw::default(), 0.0);
    plain.cfg.eta = 1.0 / (1e-3 + lambda);
    let (dw, want) = (one_step_g(&mut a, g, v), one_step_g(&mut plain, g, v));
    assert!(dist(&dw, &want) <= 1e-12 * dist(&want, &vec![0.0; want.len()]));
}

/// One step on v after priming with G = `g` for both the training and the loop.
fn one_step_g(c: &mut Compensator<2>, g: MatN<2>, v: VecN<2>) -> Vec<f64> {
    c.step(None, g, g, &des(0.0), false);
    let before = c.net().weights().to_vec();
    c.step(Some(&v), g, g, &des(0.01), false);
    c.net()
        .weights()
        .iter()
        .zip(&before)
        .map(|(a, b)| a - b)
        .collect()
}

#[test]
fn the_exact_gain_is_the_largest_eigenvalue_of_the_updates_effect_on_v() {
    // tight_exact: λ̂ = (1 + K_D T)‖G J Jᵀ Gᵀ‖₂, and one step of μ/λ̂ along ξᵀv changes the
    // network's GΦ at that pass by exactly μ/(1 + K_D T) of v when v lies along the top
    // eigenvector of ξξᵀ (first order: the output layer is linear, the hidden layer nearly so at
    // this small step).
    let g = MatN::<2>::new(0.8, 0.2, -0.1, 0.5);
    let mut c = law_a(0, |r| {
        r.tight_exact = true;
        r.tight_mu = 1e-4;
    });
    c.cfg.loop_kd_t = 0.2;
    c.step(None, g, g, &des(0.0), false);
    // J's rows at the primed pass, and the top eigenvector of M = G J Jᵀ Gᵀ.
    let mut rows = Vec::new();
    for n in 0..2 {
        let mut e = [0.0; 2];
        e[n] = 1.0;
        c.net.backward(&e);
        rows.push(c.net().gradient().to_vec());
    }
    let jj = MatN::<2>::from_fn(|a, b| rows[a].iter().zip(&rows[b]).map(|(x, y)| x * y).sum());
    let m = g * jj * g.transpose();
    let eig = m.symmetric_eigen();
    let i = if eig.eigenvalues[0] > eig.eigenvalues[1] {
        0
    } else {
        1
    };
    let v = eig.eigenvectors.column(i).into_owned() * 0.1;
    let phi0 = VecN::<2>::from_column_slice(c.net().outputs_of_last_forward());
    let mut probe = c.clone();
    probe.learning = false;
    c.step(Some(&v), g, g, &des(0.01), false);
    // Φ at the trained pass after the update: redo its forward pass.
    let x = probe.input.clone();
    let phi1 = VecN::<2>::from_column_slice(c.net.forward(&x));
    let moved = g * (phi1 - phi0);
    let want = v * (1e-4 / 1.2);
    assert!(
        (moved - want).norm() < 1e-3 * want.norm(),
        "GΔΦ = {moved}, want {want}"
    );
}

#[test]
fn the_augmented_error_removes_a_known_delay_from_the_error_equation() {
    // Eq. (A2): with d = 1, v̂_k = v_k − G(Φ(w_k; x_{k−2}) − Φ_{k−2}). Feed v as a plant with that
    // delay would (v_k = d − GΦ_{k−2}, d fixed): the corrected error equals d − GΦ(w_k; x_{k−2}),
    // what v would be had the current weights acted, so the law converges as an undelayed one:
    // at μ = 1.5 (above the delayed edge g*(0, 1) = 1, below the undelayed 2) it converges with
    // v̂ and diverges without it.
    let run = |augmented: bool| {
        let mut c = law_a(1, |r| {
            r.tight_exact = true;
            r.tight_mu = 1.5;
            r.augmented_error = augmented;
        });
        let target = VecN::<2>::new(0.5, -0.3);
        let g = MatN::<2>::identity();
        let mut outputs: Vec<VecN<2>> = Vec::new();
        let mut last = 0.0;
        for k in 0..400 {
            let v = (k >= 2).then(|| target - g * outputs[k - 2]);
            let phi = c.step(v.as_ref(), g, g, &des(0.0), false);
            outputs.push(phi);
            if let Some(v) = v {
                last = v.norm();
            }
        }
        last
    };
    let (with, without) = (run(true), run(false));
    assert!(with < 1e-6, "with v̂: |v| = {with:e}");
    assert!(
        !(without < 1.0),
        "without v̂ it converged: |v| = {without:e}"
    );
}

#[test]
fn switching_sigma_leaks_only_outside_its_ball() {
    // Eq. (A4): σ = 0 up to M₀, σ₀(‖w‖/M₀ − 1) to 2M₀, σ₀ beyond; with v = 0 the weights then
    // shrink by exactly that factor per step outside the ball and not at all inside.
    let s = crate::control::laws::SwitchingSigma {
        m0: 1.0,
        sigma0: 0.1,
    };
    assert_eq!(
        (s.at(0.5), s.at(1.0), s.at(1.5), s.at(3.0)),
        (0.0, 0.0, 0.05, 0.1)
    );
    for (scale, leak) in [(0.1, 0.0), (100.0, 0.1)] {
        let mut c = law_a(0, |r| r.switching_sigma = Some(s));
        for w in c.net_mut().weights_mut() {
            *w *= scale;
        }
        c.step(None, MatN::identity(), MatN::identity(), &des(0.0), false);
        let (w0, n0) = (c.net().weights().to_vec(), c.net().weight_norm());
        assert!((scale < 1.0) == (n0 < 1.0), "{n0}");
        c.step(
            Some(&VecN::zeros()),
            MatN::identity(),
            MatN::identity(),
            &des(0.01),
            false,
        );
        for (w, w0) in c.net().weights().iter().zip(&w0) {
            assert!(
                (w - (1.0 - leak) * w0).abs() <= 1e-12 * w0.abs().max(1e-300),
                "{w} vs {w0}"
            );
        }
    }
}
