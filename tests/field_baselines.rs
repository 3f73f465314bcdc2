//! The field's newer baselines checked against their papers' claims, on the RK4 analytic plant
//! (the model integrated, so that the only uncertainty is the one each test puts in):
//!
//! - composite (Slotine & Li 1989): V = ½ sᵀDs + ½ ãᵀΓ⁻¹ã falls by the law's two dissipations,
//!   sᵀK_D s and ρ‖e‖², and the estimate converges faster than Slotine–Li's on the same path;
//! - concurrent (Chowdhary & Johnson 2010): the recorded stack meets the rank condition, and the
//!   model error on it falls, with no persistent excitation needed (the usual law alone leaves it);
//! - dnn_lyap (Patil et al. 2022): with a disturbance the network can represent exactly, V =
//!   ½ rᵀDr + ½ θ̃ᵀΓ⁻¹θ̃ falls by Σ T rᵀK_v r up to the Taylor remainder and the discretisation;
//! - neural_fly (O'Connell et al. 2022): with a residual exactly in the basis's span, Â converges
//!   to the true coefficients in every direction the path excites.

mod common;

use armlab::arm::VecN;
use armlab::control::Controller;
use armlab::control::reference::JointReference;
use armlab::plant::{AnalyticArm, JointFriction, Payload, Plant, PlantView};
use armlab::scenario::{LINKS, Scenario};
use armlab::sim::{Runner, Step};
use common::paper;
use common::params::{P, flat, identifiable};
use nalgebra::{DMatrix, DVector, SVector, Vector2};

/// The RK4 plant with a torque added to the controller's, a function of the time and the state
/// at the start of each control period (held with the torque).
struct Disturbed<F: FnMut(f64, &VecN<LINKS>, &VecN<LINKS>) -> VecN<LINKS>> {
    arm: AnalyticArm<LINKS>,
    disturbance: F,
}

impl<F: FnMut(f64, &VecN<LINKS>, &VecN<LINKS>) -> VecN<LINKS>> PlantView<LINKS> for Disturbed<F> {
    fn set_torque(&mut self, tau: &VecN<LINKS>) {
        let (t, q, qd) = (self.arm.time_s(), self.arm.q(), self.arm.qd());
        let d = (self.disturbance)(t, &q, &qd);
        self.arm.set_torque(&(tau + d));
    }
    fn time_s(&self) -> f64 {
        self.arm.time_s()
    }
    fn q(&self) -> VecN<LINKS> {
        self.arm.q()
    }
    fn qd(&self) -> VecN<LINKS> {
        self.arm.qd()
    }
    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position()
    }
    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_velocity()
    }
    fn set_payloads(&mut self, p: &[Payload]) {
        self.arm.set_payloads(p)
    }
    fn set_joint_friction(&mut self, j: usize, f: JointFriction) {
        self.arm.set_joint_friction(j, f)
    }
    fn set_external_force(&mut self, f: Vector2<f64>) {
        self.arm.set_external_force(f)
    }
}

impl<F: FnMut(f64, &VecN<LINKS>, &VecN<LINKS>) -> VecN<LINKS>> Plant<LINKS> for Disturbed<F> {
    fn step(&mut self, dt: f64) {
        self.arm.step(dt)
    }
}

/// Step `c` on `plant` through `sc`, calling `probe` before every control instant with the
/// plant's time, state and the controller (as it stands before it acts).
fn drive<C: Controller<LINKS>>(
    sc: &Scenario,
    name: &str,
    plant: &mut dyn Plant<LINKS>,
    c: &mut C,
    mut probe: impl FnMut(f64, &VecN<LINKS>, &VecN<LINKS>, &C),
) {
    let traj = sc.trajectory::<2>();
    let mut runner = Runner::new(&sc.run_config::<2>(common::spec(name).id()));
    loop {
        probe(plant.time_s(), &plant.q(), &plant.qd(), c);
        match runner.step(plant, c, traj.as_ref(), &mut []) {
            Step::Continue => {}
            Step::Done => return,
            Step::Diverged(why) => panic!("{name} diverged on the RK4 plant: {why}"),
        }
    }
}

/// The paper's arm on the RK4 plant, parameter error only, starting 0.1 and 0.2 rad off the path
/// at rest; control and physics at `period_s`.
fn lyapunov_scenario(period_s: f64, duration_s: f64, extra: &[&str]) -> Scenario {
    let mut o = vec![
        "arm.q0_rad=[0.4, 0.7]".to_string(),
        format!("timing.control_period_s={period_s}"),
        format!("timing.physics_dt_s={period_s}"),
        format!("timing.duration_s={duration_s}"),
    ];
    o.extend(extra.iter().map(|s| s.to_string()));
    let o: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
    paper(&o)
}

/// One control instant of the composite law: V, and the dissipation over the coming period.
struct CompositeSample {
    v: f64,
    dissipation: f64,
    a_hat: SVector<f64, P>,
}

fn composite_run(sc: &Scenario) -> Vec<CompositeSample> {
    let truth = sc.true_arm::<2>();
    let a_true = flat(&truth.params());
    let g = armlab::registry::composite::file(sc).unwrap();
    let (lambda, kd) = (
        VecN::<LINKS>::from_column_slice(&g.lambda),
        VecN::<LINKS>::from_column_slice(&g.kd),
    );
    let mut c = armlab::registry::composite::controller::<2>(sc).unwrap();
    let mut plant = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
    let traj = sc.trajectory::<2>();
    let mut reference = JointReference::new(&sc.q0::<LINKS>(), sc.singularity());
    let t_ctl = sc.timing.control_period_s;
    let mut out = Vec::new();
    drive(sc, "composite", &mut plant, &mut c, |t, q, qd, c| {
        let r = reference.sample(&truth, &traj.sample(t));
        let s = (qd - r.qd) + lambda.component_mul(&(q - r.q));
        let a_hat = flat(c.estimate());
        let a_err = a_hat - a_true;
        let e = c.prediction_error();
        out.push(CompositeSample {
            v: 0.5 * s.dot(&(truth.mass_matrix(q) * s)) + 0.5 * a_err.norm_squared() / g.gamma,
            dissipation: t_ctl * (s.dot(&kd.component_mul(&s)) + g.rho * e.norm_squared()),
            a_hat,
        });
    });
    out
}

#[test]
fn composite_lyapunov_function_falls_by_both_dissipations() {
    // V̇ = −sᵀK_D s − ρ‖e‖² in continuous time (e = W ã exactly). Sampled at T = 1 ms with the
    // torque held and the filters and â stepped once a period, V may rise within a period only by
    // what the discretisation gets wrong; its fall matches the sum of both dissipations (a left
    // Riemann sum) to 10%, and the prediction term's share of it is not negligible.
    let sc = lyapunov_scenario(1e-3, 4.0, &["controller.composite.gamma=5.0"]);
    let run = composite_run(&sc);
    let (v0, end) = (run[0].v, run.last().unwrap().v);
    let dissipated: f64 = run[..run.len() - 1].iter().map(|x| x.dissipation).sum();
    let worst_rise = run
        .windows(2)
        .map(|w| w[1].v - w[0].v)
        .fold(0.0f64, f64::max);
    let g = armlab::registry::composite::file(&sc).unwrap();
    let tracking_only = {
        let rho0 = lyapunov_scenario(
            1e-3,
            4.0,
            &[
                "controller.composite.gamma=5.0",
                "controller.composite.rho=0.0",
            ],
        );
        let r = composite_run(&rho0);
        r[0].v - r.last().unwrap().v
    };
    println!(
        "composite: V {v0:.4e} → {end:.4e} (fall {:.4e}; Σ T(sᵀK_D s + ρ‖e‖²) {dissipated:.4e}); worst rise {worst_rise:.2e}; with ρ = 0 the fall is {tracking_only:.4e} (ρ = {})",
        v0 - end,
        g.rho
    );
    assert!(
        worst_rise < 1e-5 * v0,
        "V rose by {worst_rise:.3e} of {v0:.3e}"
    );
    let fall = v0 - end;
    assert!(
        (fall - dissipated).abs() < 0.1 * dissipated,
        "V fell by {fall:.4e}, the law dissipates {dissipated:.4e}"
    );
}

#[test]
fn composite_estimate_converges_faster_than_slotine_li_on_an_exciting_path() {
    // The composite law's point: the prediction error adds a dissipation of parameter error
    // itself, so â converges faster than with s alone at the same Γ (γ = 1, ρ = 0.5). The
    // exciting path of tests/baselines.rs, started on the path, 10 s at 0.5 ms; the error is
    // measured off the regressor's null space (which neither law moves). Both end on the floor
    // of the one direction this path excites 1e-5 as strongly as the rest (tests/baselines.rs).
    let (a1, w1, a2, w2) = (0.8, 5.0, 0.8, 3.1);
    let traj = format!(
        "trajectory.joints=[{{offset_rad=0.5, amplitude_rad={a1}, omega_radps={w1}}}, {{offset_rad=1.5, amplitude_rad={a2}, omega_radps={w2}}}]"
    );
    let qd0 = format!("arm.qd0_radps=[{}, {}]", a1 * w1, a2 * w2);
    let base = [
        traj.as_str(),
        "arm.q0_rad=[0.5, 1.5]",
        qd0.as_str(),
        "timing.control_period_s=0.0005",
        "timing.physics_dt_s=0.0005",
        "timing.duration_s=10.0",
    ];
    let base = [&base[..], &["controller.composite.gamma=1.0"]].concat();
    let error_after = |rho: &str| {
        let mut o = base.to_vec();
        o.push(rho);
        let sc = paper(&o);
        let truth = sc.true_arm::<2>();
        let a_true = flat(&truth.params());
        let run = composite_run(&sc);
        // The identifiable directions: the null space of Y never moves (both laws adapt along
        // Yᵀ and Wᵀ, and W a = F[Y a] has the same null space).
        let at = |t: f64| {
            let k = (t / sc.timing.control_period_s).round() as usize;
            identifiable(&truth, &(run[k.min(run.len() - 1)].a_hat - a_true))
        };
        (at(0.0), at(2.0), at(10.0))
    };
    let (c0, c2, c10) = error_after("controller.composite.rho=0.5");
    let (s0, s2, s10) = error_after("controller.composite.rho=0.0");
    println!(
        "|â − a|: composite {c0:.4} → {c2:.4} (2 s) → {c10:.4} (10 s); Slotine–Li (ρ = 0) {s0:.4} → {s2:.4} → {s10:.4}"
    );
    assert_eq!(c0, s0);
    assert!(c2 < 0.5 * s2, "composite not faster: {c2} vs {s2} at 2 s");
    assert!(c10 <= s10, "composite ends worse: {c10} vs {s10}");
}

#[test]
fn concurrent_stack_meets_the_rank_condition_and_its_model_error_falls_without_excitation() {
    // Chowdhary & Johnson's claim: once the recorded stack meets the rank condition, the weights
    // converge on it with no persistent excitation. On the paper's slow path (weakly exciting)
    // with the model's masses 10% wrong, 24 s: the stack reaches full rank, and the model error
    // on it falls well below the residual it records; the usual law alone (k_c = 0) fits it far
    // less well on the same stack.
    let fit = |kc: &str| {
        let sc = paper(&["timing.duration_s=24.0", kc]);
        let mut c = armlab::registry::concurrent::controller::<2>(&sc).unwrap();
        let mut plant = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
        drive(&sc, "concurrent", &mut plant, &mut c, |_, _, _, _| {});
        let (z, d) = c.stack();
        let err = z.transpose() * c.weights() - &d;
        let rms = |m: &DMatrix<f64>| (m.norm_squared() / m.len() as f64).sqrt();
        (c.min_singular_value(), rms(&d), rms(&err), z.ncols())
    };
    let (sv, delta, err, points) = fit("controller.concurrent.kc=0.1");
    let (_, delta0, err0, _) = fit("controller.concurrent.kc=0.0");
    println!(
        "concurrent: {points} points, σ_min(Z) {sv:.3e}; stack residual RMS {delta:.3} N·m, model error {err:.3} N·m (k_c = 0: {delta0:.3}, {err0:.3})"
    );
    assert!(
        sv > 1e-3,
        "the rank condition does not hold: σ_min = {sv:.3e}"
    );
    assert!(err < 0.1 * delta, "model error {err:.3} of {delta:.3}");
    assert!(err0 > 3.0 * err, "without k_c: {err0:.3} vs {err:.3}");
}

/// The DNN's input x = [e, ė, q_d, q̇_d, q̈_d] as dnn_lyap forms it.
fn dnn_input(r: &armlab::arm::JointMotion<LINKS>, q: &VecN<LINKS>, qd: &VecN<LINKS>) -> Vec<f64> {
    let (e, ed) = (r.q - q, r.qd - qd);
    [e, ed, r.q, r.qd, r.qdd]
        .iter()
        .flat_map(|v| v.iter().copied())
        .collect()
}

#[test]
fn dnn_lyap_lyapunov_function_falls_with_a_representable_disturbance() {
    // Patil et al.: with ideal weights θ (Φ(x, θ) the function to learn), V = ½ rᵀDr +
    // ½ ‖θ − θ̂‖²/γ has V̇ = −rᵀK_v r + rᵀR₂, R₂ the Taylor remainder. The test makes Φ(·, θ)
    // exact: the model is exact, and the plant adds −Φ(x, θ) with θ the controller's own start
    // with a non-zero output layer (so θ̃ starts in the output layer, where Φ is linear, and the
    // inner layers only move as far as learning takes them). At T = 1 ms, 4 s.
    let sc = lyapunov_scenario(
        1e-3,
        4.0,
        &[
            "model.mass_factors=[1.0, 1.0]",
            "model.inertia_factors=[1.0, 1.0]",
            "controller.dnn_lyap.gamma=20.0",
        ],
    );
    let f = armlab::registry::dnn_lyap::file(&sc).unwrap();
    let mut c = armlab::registry::dnn_lyap::controller::<2>(&sc).unwrap();
    let mut ideal = c.net().clone();
    let n = ideal.weights().len();
    let n_out = 2 * (f.hidden.last().unwrap() + 1);
    for (i, w) in ideal.weights_mut()[n - n_out..].iter_mut().enumerate() {
        *w = 1.5 * ((i as f64) * 1.7).sin();
    }
    let theta = ideal.weights().to_vec();
    let truth = sc.true_arm::<2>();
    let traj = sc.trajectory::<2>();
    let mut plant_ref = JointReference::new(&sc.q0::<LINKS>(), sc.singularity());
    let mut net = ideal.clone();
    let traj2 = sc.trajectory::<2>();
    let mut plant = Disturbed {
        arm: AnalyticArm::new(sc.arm_spec::<2>()).unwrap(),
        disturbance: |t: f64, q: &VecN<2>, qd: &VecN<2>| {
            let r = plant_ref.sample(&truth, &traj2.sample(t));
            -VecN::from_column_slice(net.forward(&dnn_input(&r, q, qd)))
        },
    };
    let (lambda, kv) = (
        VecN::<LINKS>::from_column_slice(&f.lambda),
        VecN::<LINKS>::from_column_slice(&f.kv),
    );
    let mut reference = JointReference::new(&sc.q0::<LINKS>(), sc.singularity());
    let mut vs: Vec<(f64, f64)> = Vec::new();
    drive(&sc, "dnn_lyap", &mut plant, &mut c, |t, q, qd, c| {
        let r = reference.sample(&truth, &traj.sample(t));
        let rr = (r.qd - qd) + lambda.component_mul(&(r.q - q));
        let err: f64 = c
            .net()
            .weights()
            .iter()
            .zip(&theta)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        let v = 0.5 * rr.dot(&(truth.mass_matrix(q) * rr)) + 0.5 * err / f.gamma;
        vs.push((v, 1e-3 * rr.dot(&kv.component_mul(&rr))));
    });
    let (v0, end) = (vs[0].0, vs.last().unwrap().0);
    let dissipated: f64 = vs[..vs.len() - 1].iter().map(|x| x.1).sum();
    let rises: f64 = vs.windows(2).map(|w| (w[1].0 - w[0].0).max(0.0)).sum();
    println!(
        "dnn_lyap: V {v0:.4e} → {end:.4e} (fall {:.4e}, Σ T rᵀK_v r {dissipated:.4e}); all rises {rises:.2e}",
        v0 - end
    );
    assert!(
        rises < 1e-3 * v0,
        "V rose by {rises:.3e} in all, of {v0:.3e}"
    );
    let fall = v0 - end;
    assert!(
        (fall - dissipated).abs() < 0.1 * dissipated,
        "V fell by {fall:.4e}, the law dissipates {dissipated:.4e}"
    );
}

#[test]
fn neural_fly_coefficients_converge_where_the_path_excites_the_basis() {
    // O'Connell et al.: with the residual in the basis's span, the composite law drives Ã to zero
    // (to a ball set by the representation error and the drift the law allows for, Q and λ, both
    // zero here for a constant A*). The test makes the residual exact:
    // the model is exact, the basis is the committed one with its acceleration inputs cut (so that
    // φ depends on q and q̇ only and the plant can add −A*ᵀφ(q, q̇) without an algebraic loop),
    // and A* is fixed. On the paper's path, 24 s: Â converges to A* along every direction of
    // Σ φφᵀ the path excites to within 1e-4 of its strongest.
    let sc = paper(&[
        "timing.duration_s=24.0",
        "model.mass_factors=[1.0, 1.0]",
        "model.inertia_factors=[1.0, 1.0]",
    ]);
    let mut basis = (*armlab::registry::neural_fly::basis("paper").unwrap()).clone();
    let n_in = basis.sizes[0];
    for row in basis.weights[..basis.sizes[1] * (n_in + 1)].chunks_mut(n_in + 1) {
        row[2 * LINKS..3 * LINKS].iter_mut().for_each(|w| *w = 0.0);
    }
    let h = basis.dim();
    let a_star = DMatrix::from_fn(h, LINKS, |i, n| 0.5 * ((i * 2 + n) as f64 * 1.3).cos());
    let f = armlab::registry::neural_fly::file(&sc).unwrap();
    let cfg = armlab::control::neural_fly::NeuralFlyConfig {
        // A constant A*: no drift to allow for (Q = 0, λ = 0), and a confident start.
        p0: 100.0,
        q: 0.0,
        r: f.r,
        damping: 0.0,
        filter_hz: 0.0,
        lambda: VecN::from_column_slice(&f.lambda),
        kd: VecN::from_column_slice(&f.kd),
        pause_when_saturated: true,
    };
    let mut c = armlab::control::neural_fly::NeuralFly::<2>::new(
        cfg,
        &basis,
        sc.nominal_arm(),
        &sc.q0(),
        sc.singularity(),
        sc.timing.control_period_s,
    )
    .unwrap();
    let mut feats = armlab::control::neural_fly::Features::new(&basis).unwrap();
    let mut phi = vec![0.0; h];
    let mut excitation = DMatrix::<f64>::zeros(h, h);
    let mut feats2 = armlab::control::neural_fly::Features::new(&basis).unwrap();
    let mut phi2 = vec![0.0; h];
    let a2 = a_star.clone();
    let mut plant = Disturbed {
        arm: AnalyticArm::new(sc.arm_spec::<2>()).unwrap(),
        disturbance: |_t: f64, q: &VecN<2>, qd: &VecN<2>| {
            feats2.eval(q, qd, &VecN::zeros(), &mut phi2);
            -VecN::from_iterator(
                (a2.transpose() * DVector::from_column_slice(&phi2))
                    .iter()
                    .copied(),
            )
        },
    };
    let mut first = None;
    drive(&sc, "neural_fly", &mut plant, &mut c, |_, q, qd, c| {
        feats.eval(q, qd, &VecN::zeros(), &mut phi);
        let v = DVector::from_column_slice(&phi);
        excitation += &v * v.transpose();
        first.get_or_insert_with(|| c.coefficients() - &a_star);
    });
    let (e0, e1) = (first.unwrap(), c.coefficients() - &a_star);
    let eig = excitation.symmetric_eigen();
    let top = eig.eigenvalues.max();
    let (mut before, mut after) = (0.0, 0.0);
    let mut excited = 0;
    for i in 0..h {
        if eig.eigenvalues[i] >= 1e-4 * top {
            excited += 1;
            let v = eig.eigenvectors.column(i);
            before += (v.transpose() * &e0).norm_squared();
            after += (v.transpose() * &e1).norm_squared();
        }
    }
    let (before, after) = (before.sqrt(), after.sqrt());
    println!(
        "neural_fly: {excited} of {h} directions excited; |Ã| there {before:.4} → {after:.4}; in all {:.4} → {:.4}",
        e0.norm(),
        e1.norm()
    );
    assert!(excited >= h / 2, "only {excited} of {h} directions excited");
    assert!(after < 0.05 * before, "Ã {before:.4} → {after:.4}");
}
