use armlab::{experiment, report, scenario::Scenario};
fn main() {
    for f in std::env::args().skip(1) {
        let sc = Scenario::load(std::path::Path::new(&f), &[]).unwrap();
        println!("{f}");
        print!("{}", report::summary_table(&experiment::compare(&sc)));
    }
}
