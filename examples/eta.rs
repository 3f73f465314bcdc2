use armlab::{experiment, report, scenario::Scenario};
fn main() {
    let mut sc = Scenario::paper();
    if let Some(d) = std::env::args().nth(1) {
        sc.timing.duration_s = d.parse().unwrap();
    }
    let grid = report::log_grid(1e-3, 10.0, 3);
    let pts = experiment::eta_sweep(&sc, &grid);
    print!("{}", report::eta_table(&pts, &grid));
}
