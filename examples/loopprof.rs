//! Profile target: the xd closed loop at 1 kHz for 60 s of simulated time.
use armlab::{
    control::Scheme,
    sim::{Runner, Step},
};
fn main() {
    let scheme = Scheme::parse(&std::env::args().nth(1).unwrap_or("xd".into())).unwrap();
    let sc = armlab::bench::scenario(
        std::env::args()
            .nth(2)
            .map(|s| s.parse().unwrap())
            .unwrap_or(60.0),
    );
    let traj = sc.trajectory();
    let mut plant = sc.rapier_plant();
    let mut c = sc.controller(scheme);
    let mut r = Runner::new(&sc.run_config());
    while r.step(&mut plant, &mut c, traj.as_ref(), &mut []) == Step::Continue {}
}
