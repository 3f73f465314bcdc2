//! `controllers.md`: every built-in controller, from its `ControllerSpec` in the registry (the
//! one place every fact about a controller lives).

use armlab::registry::Registry;

/// The page.
pub fn page() -> String {
    let reg = Registry::builtin();
    let mut out = super::header(
        "Controllers",
        "the built-in registry (`armlab::registry::Registry::builtin()`)",
    );
    out += "Every built-in controller, by the name that `--scheme`, `--schemes`, \
            `controller.scheme` and the Python API take. A controller's own table is \
            `[controller.KEY]` in a scenario (its keys are in the [scenario \
            reference](scenario.md)); its learning rate is the key that `armlab margins` and \
            `armlab tune` scan over the range shown (the other keys of the rate follow it in \
            proportion); Φ is in the unit shown. A controller of your own gets a row like these \
            when it is registered ([Rust](../tutorial-rust.md), [Python](../tutorial-python.md)); \
            `armlab controllers` lists what a program has registered.\n\n";
    out += "| controller | what it is | links | own table | learning rate (scan) | Φ unit | in the paper |\n\
            |---|---|---|---|---|---|---|\n";
    for s in reg.all() {
        let links: Vec<String> = s.links().iter().map(|n| n.to_string()).collect();
        let table = s.table().map_or("—".into(), |t| {
            format!("[`[controller.{0}]`](scenario.md#controller{0})", t.key())
        });
        let rate = s.rate().map_or("—".into(), |r| {
            let keys: Vec<String> = s.rate_keys().iter().map(|k| format!("`{k}`")).collect();
            format!(
                "{} = {} ({:e} to {:e})",
                r.symbol,
                keys.join(", "),
                r.lo,
                r.hi
            )
        });
        out += &format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            s.name(),
            super::cell(s.description()),
            links.join(", "),
            table,
            rate,
            // Φ is what a controller learns: one without a rate has none.
            if s.learns() {
                super::cell(s.phi_unit())
            } else {
                "—".into()
            },
            if s.is_in_paper() { "yes" } else { "no" }
        );
    }
    out
}
