//! criterion benchmarks: the model, the plants, the network, the controllers and the closed loop.
//!
//! Run with `cargo bench`. Compare items within one run (ratios), not across machines.

use armlab::arm::{Singularity, VecN, paper_arm};
use armlab::control::nn::{Activation, Mlp};
use armlab::control::{Controller, Sensed};
use armlab::log::McapSink;
use armlab::plant::{
    AnalyticArm, ArmSpec, Plant, PlantView, RapierArm, RapierBatch, RapierSettings, WorldKey,
};
use armlab::registry::{ControllerSpec, Registry};
use armlab::scenario::Scenario;
use armlab::sim::{Runner, Sink, Step};
use armlab::trajectory::Trajectory;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

fn model(c: &mut Criterion) {
    let arm = paper_arm();
    let q = VecN::<2>::new(0.5, 0.6);
    let qd = VecN::<2>::new(0.1, -0.2);
    let sing = Singularity::default();
    c.bench_function("model/mass_matrix+bias+jacobian", |b| {
        b.iter(|| {
            (
                arm.mass_matrix(black_box(&q)),
                arm.bias(black_box(&q), &qd),
                arm.jacobian(&q),
            )
        })
    });
    c.bench_function("model/cartesian (eq. 4)", |b| {
        b.iter(|| arm.cartesian(black_box(&q), &qd, &sing))
    });
}

fn plants(c: &mut Criterion) {
    let spec = ArmSpec::new(paper_arm(), VecN::<2>::new(0.0, 1.2));
    let hold = paper_arm().bias(&spec.q0, &VecN::zeros());
    let mut rk4 = AnalyticArm::new(spec).unwrap();
    rk4.set_torque(&hold);
    c.bench_function("plant/rk4 step", |b| b.iter(|| rk4.step(1e-3)));
    for substeps in [4, 1] {
        let mut r = RapierArm::new(
            spec,
            RapierSettings {
                substeps,
                pgs_iterations: 1,
            },
        );
        r.set_torque(&hold);
        c.bench_function(&format!("plant/rapier step, {substeps} substeps"), |b| {
            b.iter(|| r.step(1e-3))
        });
    }
    // The three-link arm of scenarios/three_link.toml, holding its start pose, beside them.
    let sc3 = armlab::bench::three_link_scenario(1.0);
    let spec3 = sc3.arm_spec::<3>();
    let hold3 = sc3.true_arm::<3>().bias(&spec3.q0, &VecN::zeros());
    let mut rk4_3 = AnalyticArm::new(spec3).unwrap();
    rk4_3.set_torque(&hold3);
    c.bench_function("plant/rk4 step, 3 links", |b| b.iter(|| rk4_3.step(1e-3)));
    let mut r3 = RapierArm::new(spec3, RapierSettings::default());
    r3.set_torque(&hold3);
    c.bench_function("plant/rapier step, 4 substeps, 3 links", |b| {
        b.iter(|| r3.step(1e-3))
    });
    // Batched: 32 three-link arms in one world, per arm-step.
    let mut g = c.benchmark_group("plant/arm-steps, 4 substeps, 3 links");
    let mut batch = RapierBatch::new(sc3.world_key());
    for i in 0..32 {
        let mut s = spec3;
        s.q0[0] += 0.05 * i as f64;
        let id = batch.insert(s);
        batch.arm(id).expect("inserted").set_torque(&hold3);
    }
    g.throughput(Throughput::Elements(32));
    g.bench_function("32 arms in one world", |b| b.iter(|| batch.step()));
    g.finish();
}

/// The batched plant against a world per arm: B arms stepped in one world, per arm-step
/// (criterion's throughput), for B from 1 to 256, and 16 arms each in a world of its own.
fn batched_plant(c: &mut Criterion) {
    let settings = RapierSettings::default();
    let arm = paper_arm();
    let spec = |i: usize| ArmSpec::new(arm, VecN::<2>::new(0.05 * i as f64, 1.2));
    let hold = |s: &ArmSpec<2>| arm.bias(&s.q0, &VecN::zeros());
    let mut g = c.benchmark_group("plant/arm-steps, 4 substeps");
    let alone = 16;
    let mut worlds: Vec<RapierArm<2>> = (0..alone)
        .map(|i| {
            let mut r = RapierArm::new(spec(i), settings);
            r.set_torque(&hold(&spec(i)));
            r
        })
        .collect();
    g.throughput(Throughput::Elements(alone as u64));
    g.bench_function(format!("{alone} arms, a world each"), |b| {
        b.iter(|| worlds.iter_mut().for_each(|r| r.step(1e-3)))
    });
    for arms in [1, 4, 16, 32, 64, 256] {
        let mut batch = RapierBatch::new(WorldKey::new(settings, 1e-3, arm.gravity_mps2));
        for i in 0..arms {
            let id = batch.insert(spec(i));
            batch.arm(id).expect("inserted").set_torque(&hold(&spec(i)));
        }
        g.throughput(Throughput::Elements(arms as u64));
        g.bench_function(format!("{arms} arms in one world"), |b| {
            b.iter(|| batch.step())
        });
    }
    g.finish();
}

fn network(c: &mut Criterion) {
    let mut net = Mlp::new(&[6, 8, 2], Activation::Sigmoid, 1).unwrap();
    let x = [1.4, 1.3, 0.1, -0.2, 0.3, 0.1];
    c.bench_function("nn/forward+backward+update 6-8-2", |b| {
        b.iter(|| {
            let phi = net.forward(black_box(&x));
            let g = [phi[0] - 0.1, phi[1] + 0.2];
            net.backward(&g);
            net.update(0.01, 0.9);
        })
    });
}

fn controllers(c: &mut Criterion) {
    let sc = armlab::bench::scenario(60.0);
    let traj = sc.trajectory::<2>();
    let reg = Registry::builtin();
    for spec in reg.all() {
        let id = spec.name();
        let mut ctl = spec.build::<2>(&sc).unwrap();
        let mut t = 0.0;
        c.bench_function(&format!("controller/{id}"), |b| {
            b.iter(|| {
                t += 1e-3;
                let s = Sensed {
                    t_s: t,
                    q: VecN::<2>::new(0.5 + 0.01 * t.sin(), 0.5),
                    qd: VecN::<2>::new(0.1, 0.0),
                    saturated: false,
                };
                black_box(ctl.control(&s, &traj.sample(t)))
            })
        });
    }
}

/// One closed-loop run of the benchmark scenario, with or without an MCAP log.
struct LoopRun<const N: usize> {
    plant: RapierArm<N>,
    ctl: Box<dyn Controller<N> + Send>,
    runner: Runner<N>,
    sink: Option<McapSink<N>>,
}

impl<const N: usize> LoopRun<N> {
    /// A fresh run, logged to `log` if given.
    fn new(sc: &Scenario, spec: &ControllerSpec, log: Option<&Path>) -> Self {
        Self {
            plant: sc.rapier_plant::<N>(),
            ctl: spec
                .build::<N>(sc)
                .expect("the benchmark scenario builds every controller"),
            runner: Runner::new(&sc.run_config::<N>(spec.id())),
            sink: log.map(|p| McapSink::<N>::create(p, sc, spec.id(), 1).expect("a temporary log")),
        }
    }

    /// One physics step; false when the run has ended.
    fn step(&mut self, traj: &dyn Trajectory<N>) -> bool {
        let sinks: &mut [&mut dyn Sink<N>] = match &mut self.sink {
            Some(s) => &mut [s],
            None => &mut [],
        };
        self.runner
            .step(&mut self.plant, &mut self.ctl, traj, sinks)
            == Step::Continue
    }

    /// Finalise the log, if there is one.
    fn finish(mut self) {
        if let Some(mut s) = self.sink.take() {
            let _ = s.finish(&self.runner.summary(false, 0.0));
        }
    }
}

/// The closed loop, one physics step (at 1 kHz control, a control instant) per iteration, on
/// the two-link paper arm and (`loop3/…`) the three-link arm.
///
/// Runs are the benchmark scenario's 60 s: when one ends (criterion may ask for more steps than
/// that), a fresh one starts, and only the steps are timed, never building or finalising a run.
fn closed_loop(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("armlab-criterion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    loops::<2>(c, &armlab::bench::scenario(60.0), "loop", &dir);
    loops::<3>(c, &armlab::bench::three_link_scenario(60.0), "loop3", &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every controller's closed loop on `sc`, an arm of N links, named `prefix/NAME`.
fn loops<const N: usize>(c: &mut Criterion, sc: &Scenario, prefix: &str, dir: &Path) {
    let traj = sc.trajectory::<N>();
    let reg = Registry::builtin();
    for spec in reg.all() {
        let id = spec.name();
        for logged in [false, true] {
            if logged && id != "u" && id != "ct" {
                continue;
            }
            let log = logged.then(|| dir.join(format!("{prefix}_{id}.mcap")));
            let name = format!("{prefix}/{id}{}", if logged { " + MCAP" } else { "" });
            let mut run = Some(LoopRun::<N>::new(sc, spec, log.as_deref()));
            c.bench_function(&name, |b| {
                b.iter_custom(|iters| {
                    let mut spent = Duration::ZERO;
                    let mut done = 0;
                    while done < iters {
                        let r = run.get_or_insert_with(|| LoopRun::new(sc, spec, log.as_deref()));
                        let start = Instant::now();
                        let mut more = true;
                        while done < iters && more {
                            more = r.step(traj.as_ref());
                            done += 1;
                        }
                        spent += start.elapsed();
                        if !more && let Some(ended) = run.take() {
                            ended.finish();
                        }
                    }
                    spent
                })
            });
            if let Some(r) = run.take() {
                r.finish();
            }
        }
    }
}

/// The MCAP sink fed records faster than its writer thread can encode, compress and write them:
/// the time per record is the writer's throughput (the loop's own cost per record is the gap
/// between `loop/u` and `loop/u + MCAP`).
fn mcap_writer(c: &mut Criterion) {
    let mut sc = armlab::bench::scenario(2.0);
    sc.timing.duration_s = 2.0;
    let mut rec = armlab::sim::Recorder::<2>::default();
    let u = Registry::builtin().get("u").unwrap().clone();
    armlab::experiment::run_scenario(&sc, &u, &mut [&mut rec], None).unwrap();
    let dir = std::env::temp_dir().join(format!("armlab-criterion-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut sink = McapSink::<2>::create(&dir.join("writer.mcap"), &sc, u.id(), 1).unwrap();
    let mut i = 0;
    c.bench_function("log/record, writer saturated", |b| {
        b.iter(|| {
            sink.record(black_box(&rec.records[i % rec.records.len()]))
                .unwrap();
            i += 1;
        })
    });
    let _ = sink.finish(rec.summary.as_ref().unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group! {
    name = benches;
    // No HTML plots: criterion's plotters backend needs system fonts, which armlab does not assume.
    config = Criterion::default().without_plots();
    targets = model, plants, batched_plant, network, controllers, closed_loop, mcap_writer
}
criterion_main!(benches);
