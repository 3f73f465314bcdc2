//! Every figure renders, as well-formed and non-blank SVG and PNG, for a short paper run; the
//! reproduction writes its summary, report and figures; an MCAP log plots from the file alone.
//!
//! `cargo run --release -- reproduce --no-logs --out-dir docs/figures` regenerates
//! `docs/figures/` for the full built-in paper scenario.

mod common;

use armlab::experiment::Parallel;
use armlab::experiment::claims::{Judgement, judge};
use armlab::experiment::paper::{Recorded, evidence, record_all};
use armlab::plot::{self, Figure, Runs};
use armlab::scenario::Scenario;
use common::{reg, short_paper, tmp_dir};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// Every controller recorded on `sc`, and the claims judged on those runs.
fn recorded(sc: &Scenario) -> (Vec<Recorded>, Judgement) {
    let runs = record_all::<2, ()>(sc, reg().all(), Parallel::default(), |_| Ok(())).unwrap();
    let j = judge(&evidence(sc, &runs, None));
    (runs, j)
}

/// The figures of some runs, drawn into `dir`.
fn draw(sc: &Scenario, runs: &[Recorded], j: &Judgement, dir: &Path) -> Vec<Figure> {
    plot::paper_figures(
        &Runs {
            sc,
            runs,
            judgement: j,
        },
        dir,
    )
    .unwrap()
}

/// Decode a PNG, check its size, and that it is not blank: many colours, some ink, mostly paper.
/// Returns (width, height, RGB pixels).
fn check_png(path: &Path, min: (u32, u32)) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder
        .read_info()
        .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: unexpected colour type {other:?}", path.display()),
    };
    let (w, h) = (info.width, info.height);
    assert!(
        w >= min.0 && h >= min.1,
        "{}: {w}×{h} is smaller than {min:?}",
        path.display()
    );
    let px: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    assert_eq!(px.len(), (w * h) as usize);
    let colours: HashSet<[u8; 3]> = px.iter().copied().collect();
    assert!(
        colours.len() > 20,
        "{}: only {} distinct colours",
        path.display(),
        colours.len()
    );
    let ink = px
        .iter()
        .filter(|p| p.iter().map(|&c| c as u32).sum::<u32>() < 3 * 200)
        .count();
    let frac = ink as f64 / px.len() as f64;
    assert!(
        frac > 0.005 && frac < 0.6,
        "{}: {:.2}% dark pixels",
        path.display(),
        frac * 100.0
    );
    (w, h, px)
}

/// Check an SVG file is a non-trivial SVG document with drawn lines and text.
fn check_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let body = text.trim_start();
    assert!(
        body.starts_with("<svg") || (body.starts_with("<?xml") && body.contains("<svg")),
        "{}: does not start as an SVG document",
        path.display()
    );
    assert!(
        text.trim_end().ends_with("</svg>"),
        "{}: not closed",
        path.display()
    );
    assert!(
        text.contains("<polyline") || text.contains("<path"),
        "{}: no lines",
        path.display()
    );
    assert!(text.contains("<text"), "{}: no text", path.display());
    assert!(
        text.len() > 5_000,
        "{}: only {} bytes",
        path.display(),
        text.len()
    );
    // Crude well-formedness: every opened element is closed.
    let opens = text.matches('<').count();
    let closes = text.matches('>').count();
    assert_eq!(
        opens,
        closes,
        "{}: unbalanced angle brackets",
        path.display()
    );
}

/// Rows of a PNG with any dark pixel, as a fraction of the band [y0, y1).
fn ink_in_band(px: &[[u8; 3]], w: u32, y0: u32, y1: u32) -> usize {
    (y0..y1)
        .filter(|y| (0..w).any(|x| px[(y * w + x) as usize].iter().all(|&c| c < 100)))
        .count()
}

const EXPECTED: [&str; 16] = [
    "fig3_desired_path",
    "fig4_ct",
    "fig5a_tau",
    "fig5b_force",
    "fig5c_u",
    "fig5d_xd",
    "fig6_v",
    "extra_error_norm",
    "extra_phi",
    "extra_arm",
    "extra_adaptive",
    "extra_lewis",
    "extra_composite",
    "extra_concurrent",
    "extra_dnn_lyap",
    "extra_neural_fly",
];

fn check_figures(figs: &[Figure]) {
    let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, EXPECTED);
    for f in figs {
        check_svg(&f.svg);
        let (w, _, px) = check_png(&f.png, (800, 500));
        // The title is text drawn with the embedded font: the top band must have ink in it.
        assert!(
            ink_in_band(&px, w, 0, 45) >= 8,
            "{}: no title text drawn",
            f.png.display()
        );
        assert!(
            !f.caption.is_empty() && !f.verdict.is_empty(),
            "{}: empty caption or verdict",
            f.name
        );
    }
}

#[test]
fn every_figure_renders_for_a_short_paper_run_with_the_claims_verdicts() {
    let sc = short_paper();
    let (runs, j) = recorded(&sc);
    assert_eq!(
        runs.iter().map(|r| r.0.name()).collect::<Vec<_>>(),
        common::ALL
    );
    let dir = tmp_dir("figures-paper");
    let figs = draw(&sc, &runs, &j, &dir);
    check_figures(&figs);
    let fig = |name: &str| figs.iter().find(|f| f.name == name).unwrap();
    // The verdicts are the claims module's, not the figure code's own: each NN scheme's tracking
    // figure says "agrees" exactly when that scheme beats ct by the claims' bar.
    for (s, name) in [
        ("tau", "fig5a_tau"),
        ("force", "fig5b_force"),
        ("u", "fig5c_u"),
        ("xd", "fig5d_xd"),
    ] {
        let beats = j
            .beats_ct_alone(armlab::control::NnScheme::parse(s).unwrap())
            .unwrap();
        let v = &fig(name).verdict;
        assert_eq!(v.contains(": agrees with the paper"), beats, "{s}: {v}");
    }
    let ct_offset = j.ct_offset.as_ref().unwrap();
    let fig4 = &fig("fig4_ct").verdict;
    assert!(
        fig4.starts_with(&armlab::text::capitalise(&ct_offset.text)),
        "{fig4}"
    );
    assert!(
        fig4.contains(&armlab::text::capitalise(ct_offset.verdict.phrase())),
        "{fig4}"
    );
    assert!(fig("extra_phi").verdict == j.phi_x_smallest.as_ref().unwrap().sentence());
}

#[test]
fn captions_come_from_the_scenario_that_was_run() {
    let paper = short_paper();
    // The paper setup on a circle, with the model's masses 20% low.
    let mut other = common::paper(&[
        "timing.duration_s=2.0",
        "trajectory.kind=\"circle\"",
        "trajectory.center_m=[1.0, 1.0]",
        "trajectory.radius_m=0.3",
        "trajectory.period_s=4.0",
        "model.mass_factors=[0.8, 0.8]",
    ]);
    other.name = "circle".into();
    for (sc, path, model) in [
        (&paper, "sin(0.25πt)", "masses +10%"),
        (
            &other,
            "a circle of radius 0.3 m about (1, 1) m",
            "masses -20%",
        ),
    ] {
        let (runs, j) = recorded(sc);
        let dir = tmp_dir(&format!("figures-captions-{}", sc.name));
        let figs = draw(sc, &runs, &j, &dir);
        let fig = |name: &str| figs.iter().find(|f| f.name == name).unwrap();
        assert!(
            fig("fig3_desired_path").caption.contains(path),
            "{}",
            fig("fig3_desired_path").caption
        );
        assert!(
            fig("fig4_ct").caption.contains(model),
            "{}",
            fig("fig4_ct").caption
        );
        assert!(
            fig("fig4_ct").verdict.contains(model),
            "{}",
            fig("fig4_ct").verdict
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn missing_runs_leave_their_figures_out() {
    let sc = short_paper();
    let (all, _) = recorded(&sc);
    let runs: Vec<_> = all.into_iter().filter(|(s, _)| s.name() == "ct").collect();
    let j = judge(&evidence(&sc, &runs, None));
    let dir = tmp_dir("figures-ct-only");
    let figs = draw(&sc, &runs, &j, &dir);
    let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "fig3_desired_path",
            "fig4_ct",
            "extra_error_norm",
            "extra_arm"
        ]
    );
    for f in &figs {
        check_svg(&f.svg);
        check_png(&f.png, (800, 500));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_writes_summary_figures_and_a_report_whose_claims_are_the_judged_ones() {
    let sc = short_paper();
    let dir = tmp_dir("figures-reproduce");
    let summaries = armlab::output::reproduce::reproduce::<2, _>(
        &sc,
        reg().all(),
        &dir,
        Parallel::default(),
        |_| Ok(()),
    )
    .unwrap();
    assert_eq!(
        summaries.iter().map(|s| s.controller).collect::<Vec<_>>(),
        common::ALL
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), common::ALL.len());
    assert_eq!(json[0]["controller"], "ct");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("| controller |"), "no comparison table");
    for name in EXPECTED {
        let link = format!("]({name}.png)");
        assert!(md.contains(&link), "report.md does not embed {name}.png");
        assert!(dir.join(format!("{name}.png")).is_file());
        assert!(dir.join(format!("{name}.svg")).is_file());
    }
    assert_eq!(md.matches("**Against the paper:**").count(), EXPECTED.len());
    // The claims section states, claim by claim, the verdicts of the claims module on the same
    // runs (with the shared-η comparison the report runs too).
    let runs = record_all::<2, ()>(&sc, reg().all(), Parallel::default(), |_| Ok(())).unwrap();
    let shared = armlab::experiment::paper::shared_eta(
        &sc,
        armlab::experiment::paper::SHARED_ETA,
        Parallel::default(),
    )
    .unwrap();
    let j = judge(&evidence(&sc, &runs, Some(shared)));
    for (name, c) in j.paper_claims() {
        let c = c.unwrap();
        let line = format!("- {name} **{}**: {}.", c.verdict.word(), c.text);
        assert!(md.contains(&line), "report.md lacks: {line}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Write a small MCAP log by hand: `/arm/cartesian` as JSON, the end effector closing on a circle.
fn write_mcap(path: &Path, with_topic: bool) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let schema = serde_json::json!({
        "type": "object",
        "properties": {
            "t": {"type": "number"},
            "x": {"type": "array", "items": {"type": "number"}},
            "x_des": {"type": "array", "items": {"type": "number"}},
            "e_norm": {"type": "number"},
            "nonfinite": {"type": "array", "items": {"type": "string"}}
        }
    });
    let sid = w
        .add_schema(
            "armlab.Cartesian",
            "jsonschema",
            schema.to_string().as_bytes(),
        )
        .unwrap();
    let topic = if with_topic {
        "/arm/cartesian"
    } else {
        "/other"
    };
    let ch = w.add_channel(sid, topic, "json", &BTreeMap::new()).unwrap();
    for k in 0..400u32 {
        let t = k as f64 * 0.01;
        let des = [1.4 + 0.2 * (t).cos(), 1.2 + 0.2 * (t).sin()];
        let gap = 0.3 * (-3.0 * t).exp() + 1e-4;
        let x = [des[0] - gap, des[1] - gap * 0.5];
        let e = ((des[0] - x[0]).powi(2) + (des[1] - x[1]).powi(2)).sqrt();
        // Instant 7 holds a non-finite ‖E‖: left out and named, as armlab writes it.
        let msg = if k == 7 {
            serde_json::json!({"t": t, "x": x, "x_des": des, "nonfinite": ["e_norm"]})
        } else {
            serde_json::json!({"t": t, "x": x, "x_des": des, "e_norm": e, "nonfinite": []})
        };
        let ns = (t * 1e9).round() as u64;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: k,
                log_time: ns,
                publish_time: ns,
            },
            msg.to_string().as_bytes(),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// The README's regeneration command, run into a fresh folder, writes exactly the committed
/// `docs/figures/` (every file it writes, byte for byte), so the documented round trip leaves
/// `git status` clean. About a minute in release (the margins scan of the robustness suite).
#[test]
#[ignore = "the full reproduction with margins, about a minute in release; .ci/run runs it"]
fn the_committed_docs_figures_are_what_the_regeneration_command_writes() {
    let d = tmp_dir("docs-figures");
    let out = d.to_str().unwrap();
    let o = common::armlab(&[
        "reproduce",
        "--no-logs",
        "--margins",
        "scenarios/robustness",
        "--out-dir",
        out,
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/figures");
    let mut written: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert!(
        written.len() > 20 && written.contains(&"report.md".to_string()),
        "{written:?}"
    );
    let stale: Vec<&String> = written
        .iter()
        .filter(|f| std::fs::read(d.join(f)).ok() != std::fs::read(docs.join(f)).ok())
        .collect();
    assert!(
        stale.is_empty(),
        "docs/figures is not what `reproduce --no-logs --margins scenarios/robustness --out-dir \
         docs/figures` writes: {stale:?} differ (regenerate and commit them)"
    );
}

#[test]
fn plot_log_draws_an_mcap_file_as_svg_or_png() {
    let dir = tmp_dir("figures-mcap");
    let log = dir.join("run.mcap");
    write_mcap(&log, true);
    plot::plot_log(&log, &dir.join("run.png")).unwrap();
    let (w, _, px) = check_png(&dir.join("run.png"), (800, 500));
    assert!(ink_in_band(&px, w, 0, 45) >= 8, "no title text");
    plot::plot_log(&log, &dir.join("run.svg")).unwrap();
    check_svg(&dir.join("run.svg"));
    // A wrong extension and a file without the topic are errors that say what is wrong.
    let e = plot::plot_log(&log, &dir.join("run.jpg")).unwrap_err();
    assert!(format!("{e:#}").contains(".svg or .png"), "{e:#}");
    let other = dir.join("other.mcap");
    write_mcap(&other, false);
    let e = plot::plot_log(&other, &dir.join("other.png")).unwrap_err();
    assert!(format!("{e:#}").contains("/arm/cartesian"), "{e:#}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `armlab plot` of a real log with an event: the event is marked (a legend entry of its kind,
/// a line at its time) and the title names the controller and the scenario.
#[test]
fn plot_marks_the_scenarios_events_and_names_the_controller() {
    let dir = tmp_dir("figures-plot-events");
    let log = dir.join("payload.mcap");
    let svg = dir.join("payload.svg");
    let plot_of = |set: &[&str]| -> String {
        let mut args = vec!["run", "scenarios/payload_step.toml", "--controller", "u"];
        for s in set {
            args.extend(["--set", s]);
        }
        args.extend(["--out", log.to_str().unwrap()]);
        let o = common::armlab(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let o = common::armlab(&[
            "plot",
            log.to_str().unwrap(),
            "--out",
            svg.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        std::fs::read_to_string(&svg).unwrap()
    };
    let text = plot_of(&["timing.duration_s=9"]);
    assert!(
        text.contains("event: attach_payload"),
        "no event in the legend"
    );
    assert!(
        text.contains("u on payload_step"),
        "the title does not name the controller"
    );
    // The same run cut before its event (at 8 s) has no mark.
    let text = plot_of(&["timing.duration_s=7", "events=[]"]);
    assert!(!text.contains("event:"), "a mark without an event");
    assert!(text.contains("u on payload_step"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn foxglove_layout_shows_the_arm_and_the_signals() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("foxglove/armlab_layout.json");
    let d: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for key in [
        "configById",
        "layout",
        "globalVariables",
        "userNodes",
        "playbackConfig",
    ] {
        assert!(d.get(key).is_some(), "layout has no `{key}`");
    }
    // Every leaf of the split tree is a configured panel, and every panel is placed.
    fn leaves(n: &serde_json::Value, out: &mut Vec<String>) {
        match n {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Object(o) => {
                assert!(matches!(o["direction"].as_str(), Some("row" | "column")));
                assert!(
                    o["splitPercentage"]
                        .as_f64()
                        .is_some_and(|p| p > 0.0 && p < 100.0)
                );
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            other => panic!("bad layout node {other}"),
        }
    }
    let mut placed = Vec::new();
    leaves(&d["layout"], &mut placed);
    let cfg = d["configById"].as_object().unwrap();
    let mut ids: Vec<String> = cfg.keys().cloned().collect();
    placed.sort();
    ids.sort();
    assert_eq!(placed, ids);
    let three_d = cfg
        .iter()
        .find(|(k, _)| k.starts_with("3D!"))
        .expect("a 3D panel")
        .1;
    assert_eq!(three_d["followTf"], "world");
    // Framed on the arm: following `world`, the view is centred at `targetOffset` (its `target`
    // is replaced by the followed frame's origin); that centre is the middle of the box holding
    // the base and the paper's desired path, and the view distance is between one and three
    // half-diagonals of that box.
    let cam = &three_d["cameraState"];
    assert_eq!(three_d["followMode"], "follow-pose");
    let sc = armlab::scenario::Scenario::paper();
    let traj = sc.trajectory::<2>();
    let (mut lo, mut hi) = ([0.0f64; 2], [0.0f64; 2]);
    for i in 0..=200 {
        let x = traj.sample(sc.timing.duration_s * i as f64 / 200.0).x;
        for d in 0..2 {
            lo[d] = lo[d].min(x[d]);
            hi[d] = hi[d].max(x[d]);
        }
    }
    let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let off = &cam["targetOffset"];
    let gap = ((off[0].as_f64().unwrap() - centre[0]).powi(2)
        + (off[1].as_f64().unwrap() - centre[1]).powi(2))
    .sqrt();
    assert!(
        gap < 0.3,
        "view centre {off} is {gap:.2} m from the arm's box {lo:?}..{hi:?}"
    );
    let half_diagonal = 0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
    let distance = cam["distance"].as_f64().unwrap();
    assert!(
        (half_diagonal..=3.0 * half_diagonal).contains(&distance),
        "view distance {distance} for a box of half-diagonal {half_diagonal:.2} m"
    );
    for topic in [armlab::log::topics::TF, armlab::log::topics::SCENE] {
        assert_eq!(
            three_d["topics"][topic]["visible"], true,
            "{topic} not shown in 3D"
        );
    }
    for frame in ["world", "link1", "link2", "ee"] {
        assert!(
            three_d["transforms"]
                .get(format!("frame:{frame}"))
                .is_some(),
            "frame {frame}"
        );
    }
    let plotted: Vec<&str> = cfg
        .iter()
        .filter(|(k, _)| k.starts_with("Plot!"))
        .flat_map(|(_, v)| {
            v["paths"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["value"].as_str().unwrap())
        })
        .collect();
    let c = armlab::log::topics::CARTESIAN;
    let k = armlab::log::topics::CONTROLLER;
    for want in [
        format!("{c}.e_norm"),
        format!("{k}.v[0]"),
        format!("{k}.v[1]"),
        format!("{k}.phi[0]"),
        format!("{k}.phi[1]"),
        // The φ components of a three-link arm (empty in a two-link log).
        format!("{k}.v[2]"),
        format!("{k}.phi[2]"),
    ] {
        assert!(
            plotted.contains(&want.as_str()),
            "{want} is not plotted: {plotted:?}"
        );
    }
}
