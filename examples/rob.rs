use armlab::{experiment, report, scenario::Scenario};
fn main() {
    let scale: f64 = std::env::var("ETA_SCALE")
        .ok()
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let sc: Vec<Scenario> = std::env::args()
        .skip(1)
        .map(|f| {
            let mut s = Scenario::load(std::path::Path::new(&f), &[]).unwrap();
            let e = &mut s.controller.nn.eta;
            e.tau *= scale;
            e.force *= scale;
            e.u *= scale;
            e.xd *= scale;
            s
        })
        .collect();
    print!("{}", report::robustness_table(&experiment::robustness(&sc)));
}
