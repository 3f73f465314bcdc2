//! Embeds the repository's `scenarios/` folder (every `.toml`, with its relative path) and its
//! `benchmarks/` folder (the protocols and their reference values) in the module, so that an
//! installed package has the paper's suites and the benchmark without the checkout.

use std::path::{Path, PathBuf};

fn walk(dir: &Path, root: &Path, exts: &[&str], out: &mut Vec<(String, PathBuf)>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a folder entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, root, exts, out);
        } else if p.extension().is_some_and(|x| exts.iter().any(|e| x == *e)) {
            let rel = p.strip_prefix(root).expect("under the root");
            let rel = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy())
                .collect::<Vec<_>>();
            out.push((rel.join("/"), p.canonicalize().expect("an existing file")));
        }
    }
}

/// The code of a constant `name` holding every file under `../folder` with one of `exts`.
fn embed(folder: &str, exts: &[&str], name: &str, doc: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(folder);
    println!("cargo:rerun-if-changed={}", root.display());
    let mut files = Vec::new();
    walk(&root, &root, exts, &mut files);
    let mut code = format!("/// {doc}\npub const {name}: &[(&str, &str)] = &[\n");
    for (rel, abs) in &files {
        println!("cargo:rerun-if-changed={}", abs.display());
        code.push_str(&format!(
            "    ({rel:?}, include_str!({:?})),\n",
            abs.display().to_string()
        ));
    }
    code.push_str("];\n");
    code
}

fn main() {
    let code = embed(
        "scenarios",
        &["toml"],
        "FILES",
        "Every scenario file of the repository: (path under scenarios/, text).",
    ) + &embed(
        "benchmarks",
        &["toml", "json"],
        "BENCHMARK_FILES",
        "Every benchmark protocol and reference file: (path under benchmarks/, text).",
    );
    let out =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("scenarios.rs");
    std::fs::write(out, code).expect("OUT_DIR is writable");
}
