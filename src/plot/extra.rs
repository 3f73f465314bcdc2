//! The figures beyond the paper: ‖E‖ of every controller, the network outputs Φ, and the arm
//! drawn along its path.

use super::chart::{Chart, Note, Panel, Series};
use super::figures::{Drawn, Runs, xy};
use super::geometry::{bbox, fit_equal, pad, thin};
use super::style::{Dash, INK, Mark, Pen, controller_pen};
use crate::control::NnScheme;
use crate::registry::ControllerSpec;
use crate::sim::{CONVERGE_THRESHOLD_M, Record, Recorder};
use crate::text::{mm, sig3};
use plotters::prelude::{RGBColor, SeriesLabelPosition};

/// Beyond the paper: ‖E‖ against time for every controller.
pub(super) fn error_norm<const N: usize>(r: &Runs<'_, N>) -> Option<Drawn> {
    if r.runs.is_empty() {
        return None;
    }
    let duration = r.sc.timing.duration_s;
    let mut p = Panel::new("", "time t (s)", "‖E‖ = ‖X_d − X‖ (m), log scale");
    p.log_y = true;
    for (i, (s, rec)) in r.runs.iter().enumerate() {
        let pts = rec.records.iter().map(|x| (x.t_s, x.e_norm)).collect();
        p.series.push(
            Series::new(s.label(r.sc), thin(pts, 4000), controller_pen(s))
                .marks(10, (0.1 + 0.13 * i as f64) % 1.0),
        );
    }
    p.series.push(Series::new(
        format!("{} mm convergence threshold", CONVERGE_THRESHOLD_M * 1e3),
        vec![
            (0.0, CONVERGE_THRESHOLD_M),
            (duration, CONVERGE_THRESHOLD_M),
        ],
        Pen::line(RGBColor(60, 60, 60), 1, Dash::Long),
    ));
    let j = r.judgement;
    let mut verdict: Vec<String> = [&j.beats_ct, &j.faster, &j.same_3_4]
        .into_iter()
        .flatten()
        .map(|c| c.sentence())
        .collect();
    if let Some(c) = &j.below_oracle {
        verdict.push(format!(
            "Beyond the paper: {} — the oracle's model is exact for the analytic arm, not for the sampled rapier plant (zero-order hold, solver), and the networks learn part of that residual too.",
            c.text
        ));
    }
    Some(Drawn {
        name: "extra_error_norm".into(),
        chart: Chart::single(
            (1400, 820),
            "Tracking error ‖E‖ against time, every controller",
            p,
        ),
        caption: format!(
            "Beyond the paper: the Cartesian tracking error ‖E‖ against time for every controller on a log axis, with the {} mm threshold the summaries use for convergence.",
            CONVERGE_THRESHOLD_M * 1e3
        ),
        verdict: verdict.join(" "),
    })
}

/// One scheme's Φ panel; its y axis clips the start transient when that dwarfs the rest.
fn phi_panel<const N: usize>(spec: &ControllerSpec, rec: &Recorder<N>, t_clip: f64) -> Panel {
    let (unit, title) = match NnScheme::parse(spec.name()) {
        Some(NnScheme::Tau) => ("Φ_τ (N·m)", "scheme 1, tau: Φ_τ at τ"),
        Some(NnScheme::Force) => ("Φ_f (N)", "scheme 2, force: Φ_f at F"),
        Some(NnScheme::U) => ("Φ_u (m/s²)", "scheme 3, u: Φ_u at U"),
        Some(NnScheme::Xd) => ("Φ_x (m)", "scheme 4, xd: Φ_x at X_d"),
        None => ("Φ", spec.name()),
    };
    let mut p = Panel::new(title, "time t (s)", unit);
    let all: Vec<(f64, f64)> = rec
        .records
        .iter()
        .flat_map(|x| {
            [
                (x.t_s, x.cmd.phi[0]),
                (x.t_s, x.cmd.phi[1]),
                (x.t_s, x.cmd.phi.norm()),
            ]
        })
        .collect();
    let late: Vec<(f64, f64)> = all.iter().copied().filter(|q| q.0 >= t_clip).collect();
    if let (Some(full), Some(settled)) = (
        bbox([all.as_slice()], false),
        bbox([late.as_slice()], false),
    ) {
        let (fs, ss) = (full.1.1 - full.1.0, (settled.1.1 - settled.1.0).max(1e-12));
        if fs > 2.0 * ss {
            p.y_range = Some(pad(settled.1, 0.3));
            p.x_range = Some((full.0.0, full.0.1));
            let peak = rec
                .records
                .iter()
                .map(|x| x.cmd.phi.norm())
                .fold(0.0, f64::max);
            p.title = format!(
                "{title} (start peak {} {} clipped)",
                sig3(peak),
                spec.phi_unit()
            );
        }
    }
    let col = |f: &dyn Fn(&Record<N>) -> f64| {
        thin(rec.records.iter().map(|x| (x.t_s, f(x))).collect(), 3000)
    };
    p.series
        .push(Series::new("‖Φ‖", col(&|x| x.cmd.phi.norm()), controller_pen(spec)).marks(8, 0.5));
    p.series.push(Series::new(
        "Φ₁ (x)",
        col(&|x| x.cmd.phi[0]),
        Pen::line(RGBColor(70, 70, 70), 1, Dash::Long),
    ));
    p.series.push(Series::new(
        "Φ₂ (y)",
        col(&|x| x.cmd.phi[1]),
        Pen::line(RGBColor(70, 70, 70), 1, Dash::Dot),
    ));
    p.legend = SeriesLabelPosition::LowerRight;
    p
}

/// Beyond the paper: the network outputs Φ, one panel per scheme (units differ).
pub(super) fn phi<const N: usize>(r: &Runs<'_, N>) -> Option<Drawn> {
    let nn_runs = r.nn_runs();
    if nn_runs.is_empty() {
        return None;
    }
    // The start transient of Φ is many times its settled size: clip it, and say so.
    let t_clip = (r.sc.timing.duration_s / 4.0).min(1.0);
    let panels: Vec<Panel> = nn_runs
        .iter()
        .map(|(s, rec)| phi_panel(s, rec, t_clip))
        .collect();
    let chart = Chart {
        size: (1700, if panels.len() > 2 { 1150 } else { 620 }),
        cols: if panels.len() > 1 { 2 } else { 1 },
        title: Some("Network outputs Φ of the four schemes".into()),
        panels,
    };
    let verdict = match &r.judgement.phi_x_smallest {
        Some(c) => c.sentence(),
        None => "Not every scheme ran, so the paper's claim that Φ_x is the smallest output is not checked.".into(),
    };
    Some(Drawn {
        name: "extra_phi".into(),
        chart,
        caption: format!(
            "Beyond the paper: each scheme's network output Φ (norm and components) against time, in its own panel because the units differ (Φ_τ in N·m, Φ_f in N, Φ_u in m/s², Φ_x in m). The output layer starts at zero, so every Φ starts at zero; where the start transient dwarfs the settled output, the y axis is fitted to t ≥ {t_clip:.2} s and the panel title gives the clipped peak."
        ),
        verdict,
    })
}

/// A label for the instant `t` near the end effector `ee`, where it collides with no earlier one.
pub(super) fn instant_note(notes: &[Note], ee: (f64, f64), t: f64) -> Note {
    let offsets = [
        (0.03, -0.03),
        (0.03, 0.07),
        (0.03, -0.11),
        (0.03, 0.15),
        (0.03, -0.19),
        (-0.28, 0.0),
    ];
    let free = |q: (f64, f64)| {
        notes
            .iter()
            .all(|n| (n.at.0 - q.0).abs() > 0.22 || (n.at.1 - q.1).abs() > 0.07)
    };
    let at = offsets
        .iter()
        .map(|o| (ee.0 + o.0, ee.1 + o.1))
        .find(|q| free(*q))
        .unwrap_or((ee.0 + 0.03, ee.1 - 0.03));
    Note {
        at,
        text: format!("t = {t} s"),
    }
}

/// The arm drawn at one instant, light (early) to dark (late) by `i` of `n`: links and joints.
fn arm_series(pts: Vec<(f64, f64)>, i: usize, n: f64, label: Option<String>) -> [Series; 2] {
    // Time reads as luminance, in colour and in greyscale.
    let g = (200.0 - 170.0 * i as f64 / (n - 1.0)) as u8;
    let pen = Pen {
        size: 5,
        ..Pen::line(RGBColor(g, g, g), 5, Dash::Solid).with_mark(Mark::Disc)
    };
    let links = Series {
        label,
        ..Series::unlabelled(pts.clone(), pen).marks(0, 0.0)
    };
    let mut joints = Series::unlabelled(pts, Pen::marks(RGBColor(g, g, g), Mark::Disc, 6));
    joints.n_marks = 0;
    [links, joints]
}

/// Beyond the paper: the arm drawn at a few instants.
pub(super) fn arm_along_path<const N: usize>(r: &Runs<'_, N>) -> Option<Drawn> {
    let (s, rec) = ["xd", "u", "force", "tau", "ct", "oracle"]
        .into_iter()
        .find_map(|s| {
            r.recorder(s)
                .filter(|x| !x.records.is_empty())
                .map(|x| (s, x))
        })?;
    let sc = r.sc;
    let duration = sc.timing.duration_s;
    let arm = sc.true_arm::<N>();
    let end = rec.records.last().expect("non-empty").t_s;
    let mut times = vec![0.0, 0.2, 0.5];
    times.extend((1..=4).map(|k| duration * k as f64 / 4.0));
    times.retain(|t| *t <= end + sc.timing.control_period_s + 1e-9);
    times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let listed = times
        .iter()
        .map(|t| format!("{t}"))
        .collect::<Vec<_>>()
        .join(", ");
    let mut p = Panel::plane("");
    p.legend = SeriesLabelPosition::UpperLeft;
    p.series.push(Series::new(
        "desired path X_d (whole run)",
        r.desired_path(0.0, duration),
        Pen::line(RGBColor(0, 114, 178), 2, Dash::Long),
    ));
    p.series.push(Series::new(
        format!("end-effector path, {s}"),
        thin(rec.records.iter().map(|x| xy(&x.x)).collect(), 4000),
        Pen::line(INK, 1, Dash::Solid),
    ));
    let n = times.len().max(2) as f64;
    for (i, &t) in times.iter().enumerate() {
        let at = rec
            .records
            .iter()
            .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
            .expect("non-empty");
        let pts: Vec<(f64, f64)> = arm
            .joint_positions(&at.q)
            .iter()
            .map(|p| (p.x, p.y))
            .collect();
        let ee = *pts.last().expect("an arm has an end effector");
        let label = (i == 0).then(|| format!("arm at t = {listed} s (light → dark)"));
        p.series.extend(arm_series(pts, i, n, label));
        if i == 0 || i >= 3 {
            let note = instant_note(&p.notes, ee, t);
            p.notes.push(note);
        }
    }
    p.series.push(Series::new(
        "base (joint 1)",
        vec![(0.0, 0.0)],
        Pen::marks(INK, Mark::Square, 9),
    ));
    let reach = arm.reach_m();
    let b = bbox(p.series.iter().map(|x| x.pts.as_slice()), false).expect("points");
    let mut chart = Chart {
        size: (1200, 1000),
        cols: 1,
        title: Some(format!("The arm along its path ({s})")),
        panels: vec![],
    };
    let (x, y) = fit_equal(
        pad((b.0.0.max(-reach), b.0.1.min(reach)), 0.08),
        pad((b.1.0.max(-reach), b.1.1.min(reach)), 0.08),
        chart.plot_px(false),
    );
    p.x_range = Some(x);
    p.y_range = Some(y);
    chart.panels.push(p);
    let gap = (sc.trajectory::<N>().sample(0.0).x - rec.records[0].x).norm();
    Some(Drawn {
        name: "extra_arm".into(),
        chart,
        caption: format!(
            "Beyond the paper: the true arm (links and joints, from the plant's joint angles under {s}) at t = {listed} s, light to dark, over the desired path and the end-effector path."
        ),
        verdict: format!(
            "The end effector starts {} from the start of the desired path (the paper says only \"far from\" it) and joins the path within the first second; the paper draws no arm, so there is nothing to compare.",
            mm(gap)
        ),
    })
}

/// The sides an [`arm_pose_rgb`] picture may have, in pixels: from a thumbnail to 4096 (48 MiB
/// of RGB), so that no size asked for can exhaust memory.
pub const PICTURE_SIDE_PX: std::ops::RangeInclusive<u32> = 16..=4096;

/// Points of the desired path an [`arm_pose_rgb`] picture samples, at most (it draws 4000).
const PATH_SAMPLES: usize = 16_000;

/// The true arm at joint angles `q` over the whole desired path, with X_d(t) marked: the arm
/// panel of the `extra_arm` figure at one instant, as an RGB image of `size` (width, height)
/// pixels, row by row (what a Gymnasium environment's `render()` returns). A side outside
/// [`PICTURE_SIDE_PX`] or a time or angle that is not finite is bad input.
pub fn arm_pose_rgb<const N: usize>(
    sc: &crate::scenario::Scenario,
    q: &crate::arm::VecN<N>,
    t_s: f64,
    size: (u32, u32),
) -> anyhow::Result<Vec<u8>> {
    let (lo, hi) = (PICTURE_SIDE_PX.start(), PICTURE_SIDE_PX.end());
    if !PICTURE_SIDE_PX.contains(&size.0) || !PICTURE_SIDE_PX.contains(&size.1) {
        return Err(crate::Error::input(format!(
            "picture size: expected a width and height of {lo} to {hi} pixels, got {} × {}",
            size.0, size.1
        ))
        .into());
    }
    if !t_s.is_finite() || !q.iter().all(|x| x.is_finite()) {
        return Err(crate::Error::input(format!(
            "picture: expected a finite time and joint angles, got t = {t_s}, q = {:?}",
            q.as_slice()
        ))
        .into());
    }
    let arm = sc.true_arm::<N>();
    let traj = sc.trajectory::<N>();
    let duration = sc.timing.duration_s;
    let n = ((duration / sc.timing.control_period_s).round().max(1.0) as usize).min(PATH_SAMPLES);
    let dt = duration / n as f64;
    let path: Vec<(f64, f64)> = (0..=n).map(|k| xy(&traj.sample(k as f64 * dt).x)).collect();
    let mut p = Panel::plane("");
    p.legend = SeriesLabelPosition::UpperLeft;
    p.series.push(Series::new(
        "desired path X_d (whole run)",
        thin(path, 4000),
        Pen::line(RGBColor(0, 114, 178), 2, Dash::Long),
    ));
    p.series.push(Series::new(
        format!("X_d(t), t = {t_s:.2} s"),
        vec![xy(&traj.sample(t_s).x)],
        Pen::marks(RGBColor(0, 114, 178), Mark::Plus, 11),
    ));
    let pts: Vec<(f64, f64)> = arm.joint_positions(q).iter().map(|p| (p.x, p.y)).collect();
    p.series.extend(arm_series(
        pts,
        1,
        2.0,
        Some("arm (true joint angles)".into()),
    ));
    p.series.push(Series::new(
        "base (joint 1)",
        vec![(0.0, 0.0)],
        Pen::marks(INK, Mark::Square, 9),
    ));
    let reach = arm.reach_m() * 1.05;
    let mut chart = Chart {
        size,
        cols: 1,
        title: None,
        panels: vec![],
    };
    let (x, y) = fit_equal((-reach, reach), (-reach, reach), chart.plot_px(false));
    p.x_range = Some(x);
    p.y_range = Some(y);
    chart.panels.push(p);
    super::draw::render_rgb(&chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_picture_of_any_asked_size_is_drawn_or_refused_never_allocated_blindly() {
        // Issue 28: `draw_arm(sc, q, t, 200000, 200000)` aborted Python, asking for 120 GB.
        let sc = crate::scenario::Scenario::paper();
        let q = crate::arm::VecN::<2>::new(0.3, 1.0);
        let rgb = arm_pose_rgb(&sc, &q, 1.0, (64, 48)).unwrap();
        assert_eq!(rgb.len(), 64 * 48 * 3);
        for size in [(200_000, 200_000), (0, 640), (640, 5000), (15, 15)] {
            let e = arm_pose_rgb(&sc, &q, 1.0, size).unwrap_err();
            let e = e.downcast::<crate::Error>().expect("bad input");
            assert!(e.to_string().contains("picture size"), "{e}");
        }
        let e = arm_pose_rgb(&sc, &q, f64::NAN, (64, 64)).unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
    }
}
