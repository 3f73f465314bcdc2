//! The arm view of structural logs (`armlab plot` of a log with hidden states): a third panel
//! that draws the structure, and the committed pictures in docs/figures/structural, which
//! scripts/structural_figures.sh writes.

mod common;

use common::{armlab, stderr, tmp_dir};
use std::collections::HashSet;
use std::path::Path;

/// A PNG's width, height and pixels.
fn pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("colour type {other:?}"),
    };
    let px = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

/// Run `scenario` with ct for `seconds` and plot its log; the picture's path.
fn plotted(dir: &Path, scenario: &str, seconds: u32) -> std::path::PathBuf {
    let stem = Path::new(scenario)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let log = dir.join(format!("{stem}.mcap"));
    let png = dir.join(format!("{stem}.png"));
    let o = armlab(&[
        "run",
        scenario,
        "--controller",
        "ct",
        "--set",
        &format!("timing.duration_s={seconds}.0"),
        "--out",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = armlab(&[
        "plot",
        log.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    png
}

#[test]
fn the_plot_of_a_structural_log_draws_the_arm_with_its_structure() {
    let dir = tmp_dir("structural-plot");
    // A rigid log keeps its two panels; a structural one gets the arm view as a third.
    let rigid = plotted(&dir, "scenarios/paper.toml", 2);
    let every = plotted(&dir, "scenarios/structural_demo/everything.toml", 6);
    let (w_rigid, _, _) = pixels(&rigid);
    let (w, h, px) = pixels(&every);
    assert_eq!((w_rigid, w), (1700, 2550));
    // The arm view, the right third, holds the colours of the rotor marks (green), the pendulum
    // (amber) and the contact force (magenta), each in a blob of pixels, not a stray one.
    let third: HashSet<[u8; 3]> = px
        .iter()
        .enumerate()
        .filter(|(i, _)| (*i as u32 % w) > 2 * w / 3)
        .map(|(_, c)| *c)
        .collect();
    let count = |c: [u8; 3]| {
        px.iter()
            .enumerate()
            .filter(|(i, p)| (*i as u32 % w) > 2 * w / 3 && **p == c)
            .count()
    };
    for (what, c) in [
        ("rotor marks", [30, 150, 60]),
        ("pendulum", [190, 120, 20]),
        ("contact force", [200, 20, 140]),
        ("wall", [110, 110, 120]),
    ] {
        assert!(third.contains(&c), "no {what} in the arm view");
        assert!(count(c) > 50, "{what}: {} pixels", count(c));
    }
    // And none of them in a rigid arm's plot.
    let (_, _, rigid_px) = pixels(&rigid);
    assert!(!rigid_px.contains(&[190, 120, 20]));
    assert!(h >= 700);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
#[ignore = "runs and draws every structural effect (about 10 s); .ci/run runs it"]
fn the_committed_structural_figures_are_what_the_script_writes() {
    let dir = tmp_dir("structural-figures");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new("bash")
        .arg(root.join("scripts/structural_figures.sh"))
        .arg(env!("CARGO_BIN_EXE_armlab"))
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let committed = root.join("docs/figures/structural");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut shipped: Vec<String> = std::fs::read_dir(&committed)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    shipped.sort();
    assert_eq!(names, shipped);
    assert_eq!(names.len(), 8, "{names:?}");
    let stale: Vec<&String> = names
        .iter()
        .filter(|f| std::fs::read(dir.join(f)).ok() != std::fs::read(committed.join(f)).ok())
        .collect();
    assert!(
        stale.is_empty(),
        "docs/figures/structural is not what scripts/structural_figures.sh writes: {stale:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
