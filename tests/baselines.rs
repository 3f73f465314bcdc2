//! The two baselines from the field checked against their theory, on the RK4 analytic plant (the
//! model integrated, so that the only uncertainty is the one each test puts in).
//!
//! - Slotine–Li: with parameter error only, V = ½ sᵀ D s + ½ ãᵀ Γ⁻¹ ã does not increase beyond
//!   discretisation error, tracking converges, and on a persistently exciting path â converges to
//!   the true parameters (in the directions the regressor can see).
//! - Lewis et al.: with e-modification the weights stay bounded under a bounded disturbance, and
//!   without it they drift under sensor noise.

mod common;

use armlab::arm::Arm;
use armlab::control::SlotineLi;
use armlab::control::reference::JointReference;
use armlab::plant::{AnalyticArm, Plant, PlantView};
use armlab::scenario::{LINKS, Scenario};
use armlab::sim::{Runner, Step};
use common::paper;
use nalgebra::{SMatrix, SVector};

use common::params::{P, flat, null_space};

/// One control instant's V and the numbers beside it.
struct LyapunovSample {
    t_s: f64,
    v: f64,
    /// The continuous-time decrease over the coming period, T sᵀ K_D s.
    dissipation: f64,
    /// ‖q − q_d‖, in rad.
    q_err: f64,
    /// â at this instant.
    a_hat: SVector<f64, P>,
}

/// Slotine–Li on the RK4 plant of `sc` (parameter error only: the model's masses are wrong),
/// with V sampled at every control instant before the controller acts.
fn slotine_li_run(sc: &Scenario) -> Vec<LyapunovSample> {
    let truth = sc.true_arm::<2>();
    let a_true = flat(&truth.params());
    let mut plant = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
    let mut c: SlotineLi<LINKS> = armlab::registry::adaptive::controller(sc).unwrap();
    let traj = sc.trajectory::<2>();
    let cfg = sc.run_config::<2>(common::spec("adaptive").id());
    let mut runner = Runner::new(&cfg);
    let g = armlab::registry::adaptive::file(sc).unwrap();
    let (lambda, kd) = (
        SVector::<f64, LINKS>::from_column_slice(&g.lambda),
        SVector::<f64, LINKS>::from_column_slice(&g.kd),
    );
    // The controller's own reference: the same branch, continuity and singularity handling.
    let mut reference = JointReference::new(&sc.q0::<LINKS>(), sc.singularity());
    let mut out = Vec::new();
    loop {
        let t = plant.time_s();
        let (q, qd) = (plant.q(), plant.qd());
        let r = reference.sample(&truth, &traj.sample(t));
        let s = (qd - r.qd) + lambda.component_mul(&(q - r.q));
        let a_hat = flat(c.estimate());
        let a_err = a_hat - a_true;
        let v = 0.5 * s.dot(&(truth.mass_matrix(&q) * s)) + 0.5 * a_err.norm_squared() / g.gamma;
        out.push(LyapunovSample {
            t_s: t,
            v,
            dissipation: sc.timing.control_period_s * s.dot(&kd.component_mul(&s)),
            q_err: (q - r.q).norm(),
            a_hat,
        });
        match runner.step(&mut plant, &mut c, traj.as_ref(), &mut []) {
            Step::Continue => {}
            Step::Done => return out,
            Step::Diverged(why) => panic!("Slotine–Li diverged on the RK4 plant: {why}"),
        }
    }
}

/// The paper's arm on the RK4 plant, parameter error only, starting 0.1 and 0.2 rad off the path
/// at rest; control and physics at `period_s`.
fn lyapunov_scenario(period_s: f64, duration_s: f64) -> Scenario {
    paper(&[
        "arm.q0_rad=[0.4, 0.7]",
        &format!("timing.control_period_s={period_s}"),
        &format!("timing.physics_dt_s={period_s}"),
        &format!("timing.duration_s={duration_s}"),
        "controller.adaptive.gamma=5.0",
    ])
}

/// The largest rise of V over one period, and the total of all rises.
fn rises(run: &[LyapunovSample]) -> (f64, f64) {
    let mut worst: f64 = 0.0;
    let mut total = 0.0;
    for w in run.windows(2) {
        let dv = w[1].v - w[0].v;
        if dv > 0.0 {
            worst = worst.max(dv);
            total += dv;
        }
    }
    (worst, total)
}

#[test]
fn slotine_li_lyapunov_function_does_not_rise_beyond_discretisation_error() {
    // In continuous time V̇ = −sᵀ K_D s ≤ 0. Sampled at T with the torque held and â stepped by
    // Euler, V may rise within a period by what the hold and the Euler step get wrong, which
    // vanishes faster than T; the fall itself matches Σ T sᵀ K_D s to first order in T (a
    // left Riemann sum of the dissipation). The bars: every rise is below 1e-6 V(0) at T = 1 ms
    // (measured 5e-8), halving T shrinks the worst rise at least 4× (second order; measured 13×),
    // and the fall is within 10% of the dissipation (measured 5%).
    let coarse = slotine_li_run(&lyapunov_scenario(2e-3, 4.0));
    let fine = slotine_li_run(&lyapunov_scenario(1e-3, 4.0));
    let mut worst_rises = Vec::new();
    for run in [&coarse, &fine] {
        let (worst, total) = rises(run);
        let (v0, end) = (run[0].v, run.last().unwrap());
        let dissipated: f64 = run[..run.len() - 1].iter().map(|x| x.dissipation).sum();
        println!(
            "T = {:.0e} s: V {v0:.4e} → {:.4e} (fall {:.4e}, Σ T sᵀK_D s {dissipated:.4e}); worst rise {worst:.2e}, all rises {total:.2e}",
            run[1].t_s,
            end.v,
            v0 - end.v
        );
        worst_rises.push(worst);
        if std::ptr::eq(run, &fine) {
            assert!(worst < 1e-6 * v0, "V rose by {worst:.3e} of {v0:.3e}");
            assert!(total < 1e-5 * v0, "V rose by {total:.3e} in all");
            let fall = v0 - end.v;
            assert!(
                (fall - dissipated).abs() < 0.1 * dissipated,
                "V fell by {fall:.4e}, the law dissipates {dissipated:.4e}"
            );
        }
    }
    assert!(
        worst_rises[0] > 4.0 * worst_rises[1],
        "halving T shrank the worst rise only from {:.3e} to {:.3e}",
        worst_rises[0],
        worst_rises[1]
    );
}

#[test]
fn slotine_li_tracking_converges_with_parameter_error_only() {
    // Barbalat: V̇ = −sᵀK_D s and bounded signals give s → 0, hence q → q_d, whatever â ends at.
    let run = slotine_li_run(&lyapunov_scenario(1e-3, 8.0));
    let at = |t: f64| run.iter().find(|x| x.t_s >= t - 1e-9).unwrap().q_err;
    let late = run
        .iter()
        .filter(|x| x.t_s >= 6.0)
        .map(|x| x.q_err)
        .fold(0.0, f64::max);
    println!(
        "|q − q_d|: {:.3e} rad at 0 s, {:.3e} at 1 s, at most {late:.3e} over 6–8 s",
        at(0.0),
        at(1.0)
    );
    assert!(late < 1e-3 * at(0.0), "|q − q_d| still {late:.3e} rad late");
}

/// Σ Yᵀ Y along the desired path of `sc` (q = q_d, q̇_r = q̇_d, q̈_r = q̈_d) at the control
/// instants: its range is what the path excites.
fn excitation(sc: &Scenario, arm: &Arm<LINKS>) -> SMatrix<f64, P, P> {
    let traj = sc.trajectory::<2>();
    let mut reference = JointReference::new(&sc.q0::<LINKS>(), sc.singularity());
    let mut m = SMatrix::<f64, P, P>::zeros();
    let n = (sc.timing.duration_s / sc.timing.control_period_s).round() as usize;
    for k in 0..n {
        let r = reference.sample(arm, &traj.sample(k as f64 * sc.timing.control_period_s));
        let y = arm.regressor(&r.q, &r.qd, &r.qd, &r.qdd);
        let cols: Vec<_> = y.cols.iter().flatten().copied().collect();
        let y = SMatrix::<f64, LINKS, P>::from_columns(&cols);
        m += y.transpose() * y;
    }
    m
}

#[test]
fn slotine_li_estimate_converges_to_the_true_parameters_on_an_exciting_path() {
    // A faster, wider joint-sine path than the paper's, started on the path with its velocity
    // (s(0) = 0, so V(0) = ½ ãᵀΓ⁻¹ã and ã can only shrink). Control at 0.5 ms.
    let (a1, w1, a2, w2) = (0.8, 5.0, 0.8, 3.1);
    let sc = paper(&[
        &format!(
            "trajectory.joints=[{{offset_rad=0.5, amplitude_rad={a1}, omega_radps={w1}}}, {{offset_rad=1.5, amplitude_rad={a2}, omega_radps={w2}}}]"
        ),
        "arm.q0_rad=[0.5, 1.5]",
        &format!("arm.qd0_radps=[{}, {}]", a1 * w1, a2 * w2),
        "timing.control_period_s=0.0005",
        "timing.physics_dt_s=0.0005",
        "timing.duration_s=20.0",
        "controller.adaptive.gamma=5.0",
    ]);
    let truth = sc.true_arm::<2>();
    let a_true = flat(&truth.params());
    let null = null_space(&truth).symmetric_eigen();
    let n_max = null.eigenvalues.max();
    let steps = sc.timing.duration_s / sc.timing.control_period_s;
    let path = (excitation(&sc, &truth) / steps).symmetric_eigen();
    let p_max = path.eigenvalues.max();
    let run = slotine_li_run(&sc);
    let (first, last) = (&run[0], run.last().unwrap());
    let (e0, e1) = (first.a_hat - a_true, last.a_hat - a_true);
    // The regressor's null space (the first link's mass, and the second link's mass beyond what
    // the first link's moment and inertia absorb): â never moves there.
    let mut nulls = 0;
    for i in 0..P {
        if null.eigenvalues[i] < 1e-12 * n_max {
            nulls += 1;
            let v = null.eigenvectors.column(i);
            assert!(
                (v.dot(&e1) - v.dot(&e0)).abs() < 1e-9,
                "â moved in the null space"
            );
        }
    }
    assert_eq!(
        nulls, 2,
        "the two-link arm has 6 identifiable parameter combinations of 8"
    );
    // Along every direction the path excites to within 1e-3 of its strongest, the error falls.
    let (mut before, mut after, mut weak) = (0.0, 0.0, Vec::new());
    for i in 0..P {
        let (l, v) = (path.eigenvalues[i], path.eigenvectors.column(i));
        if l >= 1e-3 * p_max {
            before += v.dot(&e0).powi(2);
            after += v.dot(&e1).powi(2);
        } else if l > 1e-12 * p_max {
            weak.push((l / p_max, v.dot(&e0), v.dot(&e1)));
        }
    }
    let (before, after) = (before.sqrt(), after.sqrt());
    println!(
        "excited directions: |ã| {before:.3e} → {after:.3e} in {} s; weakly excited (relative eigenvalue, ã before, after): {weak:?}",
        sc.timing.duration_s
    );
    assert!(
        after < 0.1 * before,
        "â did not converge: {before:.3e} → {after:.3e}"
    );
    // The weakly excited direction (link 1's inertia against its gravity moment) may not
    // converge in 20 s, but it cannot grow: |ã| is bounded by V.
    for (_, b, a) in &weak {
        assert!(
            a.abs() <= b.abs() * 1.5 + 1e-3,
            "a weakly excited direction grew: {b} → {a}"
        );
    }
}

/// A plant with a bounded disturbance torque added to whatever the controller applies.
struct Disturbed(AnalyticArm<LINKS>, f64);

impl PlantView<LINKS> for Disturbed {
    fn set_torque(&mut self, tau: &SVector<f64, LINKS>) {
        let t = self.0.time_s();
        let d = SVector::<f64, LINKS>::new(
            self.1 * (2.3 * t).sin() + self.1 * (0.7 * t).cos().signum(),
            0.5 * self.1 * (1.7 * t).cos(),
        );
        self.0.set_torque(&(tau + d));
    }
    fn time_s(&self) -> f64 {
        self.0.time_s()
    }
    fn q(&self) -> SVector<f64, LINKS> {
        self.0.q()
    }
    fn qd(&self) -> SVector<f64, LINKS> {
        self.0.qd()
    }
    fn ee_position(&self) -> nalgebra::Vector2<f64> {
        self.0.ee_position()
    }
    fn ee_velocity(&self) -> nalgebra::Vector2<f64> {
        self.0.ee_velocity()
    }
    fn set_payloads(&mut self, p: &[armlab::plant::Payload]) {
        self.0.set_payloads(p)
    }
    fn set_joint_friction(&mut self, j: usize, f: armlab::plant::JointFriction) {
        self.0.set_joint_friction(j, f)
    }
    fn set_external_force(&mut self, f: nalgebra::Vector2<f64>) {
        self.0.set_external_force(f)
    }
}

impl Plant<LINKS> for Disturbed {
    fn step(&mut self, dt: f64) {
        // The disturbance is held over the control period with the torque.
        self.0.step(dt)
    }
}

/// ‖Ẑ‖_F = √(‖Ŵ‖² + ‖V̂‖²) of Lewis's controller every `every_s` seconds of a run on `plant`.
fn lewis_weights(sc: &Scenario, plant: &mut dyn Plant<LINKS>, every_s: f64) -> Vec<(f64, f64)> {
    let mut c = armlab::registry::lewis::controller(sc).unwrap();
    let traj = sc.trajectory::<2>();
    let mut runner = Runner::new(&sc.run_config::<2>(common::spec("lewis").id()));
    let every = (every_s / sc.timing.control_period_s).round() as usize;
    let mut out = Vec::new();
    for k in 0.. {
        if k % every == 0 {
            let (w, v) = c.weight_norms();
            out.push((plant.time_s(), (w * w + v * v).sqrt()));
        }
        match runner.step(plant, &mut c, traj.as_ref(), &mut []) {
            Step::Continue => {}
            Step::Done => break,
            // A lost run ends the record with an infinite norm.
            Step::Diverged(_) => {
                out.push((plant.time_s(), f64::INFINITY));
                break;
            }
        }
    }
    out
}

#[test]
fn lewis_weights_stay_bounded_under_a_bounded_disturbance_with_e_modification() {
    // Lewis et al.'s theorem: with κ > 0 the weights are uniformly ultimately bounded whatever
    // the (bounded) disturbance, with no persistent excitation; ‖Ẑ‖ is pulled back toward a ball
    // of radius about ‖σ‖/κ. A 5 N·m sine-and-square disturbance for 200 s: with κ = 0.1 the
    // weights stay within a few times their clean size and do not trend; without κ they grow
    // until the run diverges.
    let sc = |kappa: f64| {
        paper(&[
            "timing.duration_s=200.0",
            &format!("controller.lewis.kappa={kappa}"),
        ])
    };
    let run = |kappa: f64| {
        let sc = sc(kappa);
        let mut p = Disturbed(AnalyticArm::new(sc.arm_spec::<2>()).unwrap(), 5.0);
        lewis_weights(&sc, &mut p, 25.0)
    };
    let with = run(0.1);
    let without = run(0.0);
    println!(
        "κ = 0.1: ‖Ẑ‖ {:?}",
        with.iter()
            .map(|x| format!("{:.0} s {:.2}", x.0, x.1))
            .collect::<Vec<_>>()
    );
    println!(
        "κ = 0:   ‖Ẑ‖ {:?}",
        without
            .iter()
            .map(|x| format!("{:.0} s {:.2}", x.0, x.1))
            .collect::<Vec<_>>()
    );
    assert!(
        with.last().unwrap().1.is_finite(),
        "the run with e-modification diverged"
    );
    let early = with
        .iter()
        .filter(|x| x.0 <= 100.0)
        .map(|x| x.1)
        .fold(0.0, f64::max);
    let late = with
        .iter()
        .filter(|x| x.0 > 100.0)
        .map(|x| x.1)
        .fold(0.0, f64::max);
    assert!(
        early < 20.0 && late < 2.0 * early,
        "‖Ẑ‖ grew: at most {early:.2} to 100 s, {late:.2} after"
    );
    assert!(
        without.last().unwrap().1 > 10.0 * late,
        "without κ the weights did not run away: {:?}",
        without.last()
    );
}

#[test]
fn lewis_weights_drift_under_sensor_noise_without_e_modification() {
    // Sensor noise (the robustness suite's σ = 1e-4 rad and 1e-2 rad/s) enters r, and r drives
    // every tuning term: without κ nothing pulls the weights back and ‖Ẑ‖ grows until the arm is
    // lost, although without noise the same weights settle; with κ = 0.1 they stay bounded.
    // Slow tuning (F = G = I, the paper scenario's is 215 I) lets the drift be watched growing.
    let run = |kappa: f64, noise: bool| {
        let mut o = vec![
            "timing.duration_s=30.0".to_string(),
            format!("controller.lewis.kappa={kappa}"),
            "controller.lewis.f=1.0".into(),
            "controller.lewis.g=1.0".into(),
        ];
        if noise {
            o.extend([
                "io.q_noise_rad=1e-4".into(),
                "io.qd_noise_radps=1e-2".into(),
            ]);
        }
        let o: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
        let sc = paper(&o);
        let mut p = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
        lewis_weights(&sc, &mut p, 2.0)
    };
    let (drift, clean, bounded) = (run(0.0, true), run(0.0, false), run(0.1, true));
    let show = |w: &[(f64, f64)]| {
        w.iter()
            .map(|x| format!("{:.0} s {:.2}", x.0, x.1))
            .collect::<Vec<_>>()
    };
    println!("κ = 0, noise:   ‖Ẑ‖ {:?}", show(&drift));
    println!("κ = 0, clean:   ‖Ẑ‖ {:?}", show(&clean));
    println!("κ = 0.1, noise: ‖Ẑ‖ {:?}", show(&bounded));
    // The drift grows: the largest ‖Ẑ‖ of each 6 s window is above the last window's, by more
    // each time, until the run is lost.
    let z: Vec<f64> = drift.iter().map(|x| x.1).collect();
    let peaks: Vec<f64> = z
        .chunks(3)
        .map(|w| w.iter().copied().fold(0.0, f64::max))
        .collect();
    let finite: Vec<f64> = peaks.iter().copied().filter(|p| p.is_finite()).collect();
    assert!(finite.len() >= 4, "lost too early to watch: {peaks:?}");
    let rises: Vec<f64> = finite.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(
        rises.windows(2).all(|w| w[0] > 0.0 && w[1] > w[0]),
        "the drift did not grow: {peaks:?}"
    );
    assert!(
        !z.last().unwrap().is_finite(),
        "the drifting run was not lost in 30 s"
    );
    let clean_max = clean.iter().map(|x| x.1).fold(0.0, f64::max);
    let bounded_max = bounded.iter().map(|x| x.1).fold(0.0, f64::max);
    assert!(clean_max < 5.0, "without noise ‖Ẑ‖ reached {clean_max:.2}");
    assert!(
        bounded.last().unwrap().1.is_finite() && bounded_max < 20.0,
        "with κ ‖Ẑ‖ reached {bounded_max:.2}"
    );
}

#[test]
fn lewis_kappa_of_the_paper_scenario_is_the_smallest_that_keeps_the_weights_off_the_e_mod_bound() {
    // scenarios/paper.toml's κ, on the grid 0.001, 0.003, 0.01, 0.1: over 200 s on the RK4 plant
    // at the paper's tuning rates, a smaller κ lets ‖Ẑ‖ run out toward the e-modification bound
    // (‖Ẑ‖ κ of order 1, the hidden units saturated), with sensor noise at the robustness suite's
    // level and already without it (the start transient drives it there); the chosen κ keeps
    // ‖Ẑ‖ within a few times its start.
    let paper_kappa = armlab::registry::lewis::file(&paper(&[])).unwrap().kappa;
    let peak = |kappa: f64, noise: bool| {
        let k = format!("controller.lewis.kappa={kappa}");
        let mut o = vec!["timing.duration_s=200.0", k.as_str()];
        if noise {
            o.extend(["io.q_noise_rad=1e-4", "io.qd_noise_radps=1e-2"]);
        }
        let sc = paper(&o);
        let mut p = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
        lewis_weights(&sc, &mut p, 5.0)
            .iter()
            .map(|x| x.1)
            .fold(0.0, f64::max)
    };
    for kappa in [0.001, 0.003, 0.01] {
        let (noisy, clean) = (peak(kappa, true), peak(kappa, false));
        println!(
            "κ = {kappa}: peak ‖Ẑ‖ {noisy:.1} with noise (‖Ẑ‖ κ = {:.2}), {clean:.1} without",
            noisy * kappa
        );
        assert!(
            noisy * kappa > 0.5 && clean > 50.0,
            "κ = {kappa} kept ‖Ẑ‖ at {noisy:.1}, {clean:.1}"
        );
    }
    let (noisy, clean) = (peak(paper_kappa, true), peak(paper_kappa, false));
    println!("κ = {paper_kappa} (paper.toml): peak ‖Ẑ‖ {noisy:.1} with noise, {clean:.1} without");
    assert!(
        noisy < 10.0 && clean < 10.0,
        "peak ‖Ẑ‖ {noisy:.1}, {clean:.1}"
    );
}
