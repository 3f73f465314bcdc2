use armlab::{experiment, report, scenario::Scenario};

fn main() {
    let sc = Scenario::paper();
    let rows = experiment::compare(&sc);
    print!("{}", report::summary_table(&rows));
}
