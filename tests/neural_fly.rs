//! Neural-Fly's basis: `armlab train-basis` on the real binary reproduces the committed bases bit
//! for bit, trains the same bytes twice, and refuses a bad recipe by its key.

mod common;

use common::{armlab, tmp_dir};

/// A recipe small enough for the default test run: 4 conditions of 2 s, 20 epochs.
fn tiny_recipe(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string("bases/paper.toml")
        .unwrap()
        .replace("conditions = 48", "conditions = 4")
        .replace("duration_s = 8.0", "duration_s = 2.0")
        .replace("epochs = 400", "epochs = 20")
        .replace("holdout_every = 4", "holdout_every = 2")
        .replace(
            "scenario = \"../scenarios/paper.toml\"",
            &format!(
                "scenario = \"{}\"",
                std::fs::canonicalize("scenarios/paper.toml")
                    .unwrap()
                    .display()
            ),
        );
    assert!(text.contains("conditions = 4") && text.contains("epochs = 20"));
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn train_basis_writes_the_same_bytes_every_time_and_a_basis_the_controller_reads() {
    let d = tmp_dir("basis-twice");
    let recipe = tiny_recipe(&d);
    let out = |name: &str| {
        let path = d.join(name);
        let o = armlab(&[
            "train-basis",
            recipe.to_str().unwrap(),
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(path).unwrap()
    };
    let (a, b) = (out("a.json"), out("b.json"));
    assert_eq!(a, b, "two trainings of one recipe differ");
    // The file is a basis: the controller runs on it, and it carries its recipe and report.
    let basis =
        armlab::control::neural_fly::Basis::from_json(std::str::from_utf8(&a).unwrap(), "a.json")
            .unwrap();
    assert_eq!((basis.links, basis.dim()), (2, 12));
    assert!(basis.recipe.contains("conditions = 4"));
    assert_eq!(basis.report.conditions, 4);
    assert!(basis.report.fit_rms_after_nm < basis.report.residual_rms_nm);
    let path = d.join("a.json");
    let o = armlab(&[
        "run",
        "--controller",
        "neural_fly",
        "--set",
        &format!("controller.neural_fly.basis=\"{}\"", path.display()),
        "--set",
        "timing.duration_s=2.0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["diverged"], false);
}

#[test]
fn a_bad_recipe_or_basis_is_refused_by_its_key() {
    let d = tmp_dir("basis-bad");
    let recipe = tiny_recipe(&d);
    let text = std::fs::read_to_string(&recipe).unwrap();
    std::fs::write(
        &recipe,
        text.replace("mass_scale = [0.7, 1.3]", "mass_scale = [1.3, 0.7]"),
    )
    .unwrap();
    let o = armlab(&[
        "train-basis",
        recipe.to_str().unwrap(),
        "--out",
        d.join("x.json").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("vary.mass_scale"),
        "{err}"
    );
    assert!(!d.join("x.json").exists(), "a refused recipe left a file");
    // A basis file that is not one, named at its key.
    let bad = d.join("not_a_basis.json");
    std::fs::write(&bad, "{\"format\": \"something else\"}").unwrap();
    let o = armlab(&[
        "run",
        "--controller",
        "neural_fly",
        "--set",
        &format!("controller.neural_fly.basis=\"{}\"", bad.display()),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("controller.neural_fly.basis"),
        "{err}"
    );
}

#[test]
#[ignore = "trains both committed bases (about 30 s); .ci/run runs it"]
fn the_committed_bases_are_what_train_basis_writes_from_their_recipes() {
    let d = tmp_dir("basis-committed");
    for name in ["paper", "three_link"] {
        let out = d.join(format!("{name}.json"));
        let o = armlab(&[
            "train-basis",
            &format!("bases/{name}.toml"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        println!("{}", String::from_utf8_lossy(&o.stdout).trim());
        assert_eq!(
            std::fs::read(&out).unwrap(),
            std::fs::read(format!("bases/{name}.json")).unwrap(),
            "bases/{name}.json is not what `armlab train-basis bases/{name}.toml` writes"
        );
    }
}
