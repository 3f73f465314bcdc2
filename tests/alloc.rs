//! The closed loop allocates nothing per step beyond what the engine itself allocates, on two
//! and three links, with sinks attached, and handing a case's sinks to the runner (as the
//! batched path does at every control instant) allocates nothing: a counting global allocator
//! proves it.
//!
//! rapier2d 0.36 allocates 20 or more times per step of this arm on its own (its per-step working
//! sets, such as the modified-bodies list, are taken and rebuilt every step, and the count depends
//! on the state). So the claim tested is that everything else in the loop (sensing, the
//! controller, the network's training, the runner's bookkeeping) allocates exactly zero: the
//! counter is paused only inside the engine's step.

use armlab::arm::VecN;
use armlab::experiment::CaseSinks;
use armlab::plant::{JointFriction, Payload, Plant, PlantView};
use armlab::scenario::Scenario;
use armlab::sim::{Record, RunEvent, Runner, Sink, Step, Summary};
use nalgebra::Vector2;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static PAUSED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !PAUSED.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if !PAUSED.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A plant whose `step` is not counted; every other call is.
struct EngineUncounted<P>(P);

impl<const N: usize, P: Plant<N>> PlantView<N> for EngineUncounted<P> {
    fn set_torque(&mut self, tau: &VecN<N>) {
        self.0.set_torque(tau)
    }
    fn time_s(&self) -> f64 {
        self.0.time_s()
    }
    fn q(&self) -> VecN<N> {
        self.0.q()
    }
    fn qd(&self) -> VecN<N> {
        self.0.qd()
    }
    fn ee_position(&self) -> Vector2<f64> {
        self.0.ee_position()
    }
    fn ee_velocity(&self) -> Vector2<f64> {
        self.0.ee_velocity()
    }
    fn set_payloads(&mut self, p: &[Payload]) {
        self.0.set_payloads(p)
    }
    fn set_joint_friction(&mut self, j: usize, f: JointFriction) {
        self.0.set_joint_friction(j, f)
    }
    fn set_external_force(&mut self, f: Vector2<f64>) {
        self.0.set_external_force(f)
    }
}

impl<const N: usize, P: Plant<N>> Plant<N> for EngineUncounted<P> {
    fn step(&mut self, dt: f64) {
        PAUSED.store(true, Ordering::Relaxed);
        self.0.step(dt);
        PAUSED.store(false, Ordering::Relaxed);
    }
}

/// A sink that keeps a running sum of what it is given, allocating nothing.
#[derive(Default)]
struct Tally {
    records: u64,
    events: u64,
    error_sum: f64,
}

impl<const N: usize> Sink<N> for Tally {
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        self.records += 1;
        self.error_sum += rec.e.norm();
        Ok(())
    }
    fn event(&mut self, _t_s: f64, _event: &RunEvent) -> anyhow::Result<()> {
        self.events += 1;
        Ok(())
    }
    fn finish(&mut self, _summary: &Summary) -> anyhow::Result<()> {
        Ok(())
    }
}

/// First prove the counter counts (the claims below could pass with a broken one).
fn counter_counts() {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let v: Vec<u64> = std::hint::black_box((0..64).collect());
    assert!(ALLOCATIONS.load(Ordering::Relaxed) > before && v.len() == 64);
}

/// Every built-in that runs on N links, 2000 loop steps each after 100 to warm up, with and
/// without a sink: no allocation outside the engine's step.
fn no_allocation_per_step<const N: usize>(sc: &Scenario) {
    counter_counts();
    let reg = armlab::registry::Registry::builtin();
    let specs: Vec<_> = reg
        .all()
        .iter()
        .filter(|s| s.links().contains(&N))
        .collect();
    assert!(
        specs.len() >= 8,
        "{} controllers run on {N} links",
        specs.len()
    );
    for spec in specs {
        for with_sink in [false, true] {
            let name = spec.name();
            let mut plant = EngineUncounted(sc.rapier_plant::<N>());
            let mut controller = spec.build::<N>(sc).unwrap();
            let traj = sc.trajectory::<N>();
            let mut runner = Runner::new(&sc.run_config::<N>(spec.id()));
            let mut tally = Tally::default();
            let mut step = |runner: &mut Runner<N>, tally: &mut Tally| {
                let mut sinks: [&mut dyn Sink<N>; 1] = [tally];
                let sinks = &mut sinks[..usize::from(with_sink)];
                let before = ALLOCATIONS.load(Ordering::Relaxed);
                let s = runner.step(&mut plant, &mut controller, traj.as_ref(), sinks);
                let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
                (s, during)
            };
            for _ in 0..100 {
                assert_eq!(step(&mut runner, &mut tally).0, Step::Continue);
            }
            let mut during = 0;
            for _ in 0..2000 {
                let (s, d) = step(&mut runner, &mut tally);
                assert_eq!(s, Step::Continue);
                during += d;
            }
            println!(
                "{name} ({N} links, sink {with_sink}): {during} allocations outside the engine in 2000 loop steps"
            );
            assert_eq!(
                during, 0,
                "{name} on {N} links (sink {with_sink}) allocated {during} times in 2000 steps"
            );
            if with_sink {
                assert_eq!(tally.records, 2100, "{name}: the sink saw every instant");
                assert!(tally.error_sum.is_finite() && tally.error_sum > 0.0);
            }
        }
    }
}

// One test: the counter is global (an allocator cannot keep a thread-local count without
// allocating), so tests running in parallel threads would count each other's allocations.
#[test]
fn the_loop_and_the_batched_paths_sink_lists_make_no_heap_allocation_per_step() {
    // 1 kHz control with a 1 ms physics step: every physics step includes a controller call.
    no_allocation_per_step::<2>(&armlab::bench::scenario(4.0));
    no_allocation_per_step::<3>(&armlab::bench::three_link_scenario(4.0));
    handing_a_cases_sinks_to_the_runner_allocates_nothing();
}

fn handing_a_cases_sinks_to_the_runner_allocates_nothing() {
    // What the batched path does for every arm at every control instant (experiment/batch.rs):
    // a case's sinks as the runner's list, for the shapes the commands build.
    counter_counts();
    let mut one = Tally::default();
    let mut pair = (Tally::default(), Some(Tally::default()));
    let mut none = ();
    let mut lens = 0;
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..10_000 {
        lens += CaseSinks::<2>::sinks(&mut one).len();
        lens += CaseSinks::<2>::sinks(&mut pair).len();
        lens += CaseSinks::<3>::sinks(&mut none).len();
    }
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(lens, 10_000 * 3);
    assert_eq!(during, 0, "{during} allocations in 30 000 sink lists");
}
