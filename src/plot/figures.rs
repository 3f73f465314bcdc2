//! The paper's Figs. 3–6 and three more, one function per figure, each with a caption written
//! from the scenario that was run and a verdict from the claims module.

use super::chart::{Chart, Panel, Series};
use super::extra;
use super::geometry::{bbox, fit_equal, pad, thin};
use super::style::{DESIRED, Dash, INK, Mark, Pen, controller_pen};
use crate::control::NnScheme;
use crate::experiment::claims::{Judgement, LEARNED_FRACTION, rms, settle_time};
use crate::experiment::paper::Recorded;
use crate::registry::ControllerSpec;
use crate::registry::ct::CT;
use crate::scenario::Scenario;
use crate::sim::{CONVERGE_THRESHOLD_M, Recorder};
use crate::text::{capitalise, mm, ratio, secs};
use plotters::prelude::{RGBColor, SeriesLabelPosition};
use std::fmt::Write as _;

/// Length of the start of the run shown in Figs. 4 and 5, in s (the paper shows "only the first
/// parts of the trajectories").
pub const PATH_WINDOW_S: f64 = 3.0;

/// What every figure is drawn from: the scenario, its recorded runs and the verdicts on them.
pub struct Runs<'a, const N: usize = 2> {
    /// The scenario the runs used (an arm of N links).
    pub sc: &'a Scenario,
    /// One recorded run per controller, in the order of the tables (any controllers).
    pub runs: &'a [Recorded<N>],
    /// The claims, judged on the same runs.
    pub judgement: &'a Judgement,
}

/// A figure described, before it is drawn.
pub(super) struct Drawn {
    /// File stem.
    pub(super) name: String,
    /// What to draw.
    pub(super) chart: Chart,
    /// What it shows.
    pub(super) caption: String,
    /// How it compares with the paper.
    pub(super) verdict: String,
}

impl<const N: usize> Runs<'_, N> {
    /// The run of the controller named `name`, if it ran.
    pub(super) fn run(&self, name: &str) -> Option<&Recorded<N>> {
        self.runs.iter().find(|(x, _)| x.name() == name)
    }

    /// The recorder of the controller named `name`, if it ran.
    pub(super) fn recorder(&self, name: &str) -> Option<&Recorder<N>> {
        self.run(name).map(|(_, r)| r)
    }

    /// The paper's NN schemes that ran, in scheme order.
    pub(super) fn nn_runs(&self) -> Vec<&Recorded<N>> {
        NnScheme::ALL
            .iter()
            .filter_map(|s| self.run(s.name()))
            .collect()
    }

    /// The desired path over [t0, t1], sampled at the control period.
    pub(super) fn desired_path(&self, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        let traj = self.sc.trajectory::<N>();
        let dt = self.sc.timing.control_period_s;
        let n = ((t1 - t0) / dt).round().max(1.0) as usize;
        (0..=n)
            .map(|k| xy(&traj.sample(t0 + k as f64 * dt).x))
            .collect()
    }
}

pub(super) fn xy<const N: usize>(v: &crate::arm::VecN<N>) -> (f64, f64) {
    (v[0], v[1])
}

/// Every figure whose runs are there, in the order of the report.
pub(super) fn all<const N: usize>(r: &Runs<'_, N>) -> Vec<Drawn> {
    let beyond = |s: &ControllerSpec| !s.is_in_paper();
    let mut out = vec![fig3_desired_path(r)];
    out.extend(tracking_figures(r, |s| !beyond(s)));
    out.extend(fig6_v(r));
    out.extend(extra::error_norm(r));
    out.extend(extra::phi(r));
    out.extend(extra::arm_along_path(r));
    out.extend(tracking_figures(r, beyond));
    out
}

/// Fig. 3: the desired path.
fn fig3_desired_path<const N: usize>(r: &Runs<'_, N>) -> Drawn {
    let duration = r.sc.timing.duration_s;
    let path = r.desired_path(0.0, duration);
    let (start, end) = (path[0], *path.last().expect("non-empty"));
    let mut p = Panel::plane("");
    p.legend = SeriesLabelPosition::UpperRight;
    p.series.push(Series::new(
        "desired path X_d",
        path.clone(),
        Pen::line(INK, 2, Dash::Solid),
    ));
    p.series.push(Series::new(
        format!("start, t = 0 s ({:.3}, {:.3}) m", start.0, start.1),
        vec![start],
        Pen::marks(INK, Mark::Plus, 11),
    ));
    p.series.push(Series::new(
        format!("end, t = {duration:.1} s ({:.3}, {:.3}) m", end.0, end.1),
        vec![end],
        Pen::marks(INK, Mark::Star, 11),
    ));
    let b = bbox([path.as_slice()], false).expect("the path has points");
    Drawn {
        name: "fig3_desired_path".into(),
        chart: Chart::single((1000, 860), "Fig. 3: desired path in Cartesian space", p),
        caption: format!(
            "The desired end-effector path X_d(t) in the x–y plane over the whole run (t = 0 to {duration:.1} s): {}; + marks the start, * the end, as in the paper.",
            r.sc.describe_trajectory()
        ),
        verdict: format!(
            "The path spans x = {:.3} to {:.3} m and y = {:.3} to {:.3} m and starts at ({:.3}, {:.3}) m. The paper prints no numbers for this figure, only its shape; it is fixed by the path and the link lengths, so any difference from the paper's figure is one of drawing, not of the experiment.",
            b.0.0, b.0.1, b.1.0, b.1.1, start.0, start.1
        ),
    }
}

/// The detail box shared by every tracking figure, so their offsets compare at one scale.
fn zoom_box<const N: usize>(
    r: &Runs<'_, N>,
    t_zoom: f64,
    window: f64,
    px: (f64, f64),
) -> ((f64, f64), (f64, f64)) {
    let des = r.desired_path(t_zoom, window);
    let mut sets = vec![des.clone()];
    // The paper's controllers set the box, so Figs. 4–5 look the same with or without the
    // baselines; the baselines' figures share it.
    for (s, rec) in r.runs {
        if s.figure().is_some() && s.is_in_paper() && !rec.diverged() {
            sets.push(
                rec.records
                    .iter()
                    .filter(|x| x.t_s >= t_zoom && x.t_s <= window)
                    .map(|x| xy(&x.x))
                    .collect(),
            );
        }
    }
    let d = bbox([des.as_slice()], false).expect("the path has points");
    let all = bbox(sets.iter().map(|v| v.as_slice()), false).unwrap_or(d);
    // Never let a wild run blow the detail up past twice the desired path's own extent.
    let span = (d.0.1 - d.0.0).max(d.1.1 - d.1.0).max(1e-3);
    let clamp = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0 - span), a.1.min(b.1 + span));
    let (x, y) = (pad(clamp(all.0, d.0), 0.08), pad(clamp(all.1, d.1), 0.08));
    fit_equal(x, y, px)
}

/// Figs. 4 and 5a–d (and the baselines' figures): desired vs actual path over the first seconds,
/// with a detail view, for the controllers that `pick` selects.
fn tracking_figures<const N: usize>(
    r: &Runs<'_, N>,
    pick: impl Fn(&ControllerSpec) -> bool,
) -> Vec<Drawn> {
    let duration = r.sc.timing.duration_s;
    let window = PATH_WINDOW_S.min(duration);
    let t_zoom = window / 3.0;
    let size = (1700, 800);
    let px = Chart {
        size,
        cols: 2,
        title: None,
        panels: Vec::new(),
    }
    .plot_px(true);
    let zoom = zoom_box(r, t_zoom, window, px);
    let mut out = Vec::new();
    for (s, rec) in r.runs.iter().filter(|(s, _)| pick(s)) {
        let Some(fig) = s.figure() else {
            continue;
        };
        let (name, title) = (fig.stem, fig.title);
        let panels = tracking_panels(r, s, rec, (t_zoom, window), zoom);
        out.push(Drawn {
            name,
            chart: Chart {
                size,
                cols: 2,
                title: Some(format!("{title}: tracking of the desired path")),
                panels,
            },
            caption: format!(
                "Controller {} ({}): desired path (thick grey) and actual end-effector path over the first {window:.0} s, starting from the start pose q0 = ({:.2}, {:.2}) rad; the right panel zooms on t = {t_zoom:.0}–{window:.0} s at the same scale for every controller, so the offsets are comparable across Figs. 4 and 5.",
                s.name(),
                s.label(r.sc),
                r.sc.arm.q0_rad[0],
                r.sc.arm.q0_rad[1]
            ),
            verdict: tracking_verdict(r, s, rec),
        });
    }
    out
}

/// The two panels of a tracking figure: the whole window, and the detail at the shared scale.
fn tracking_panels<const N: usize>(
    r: &Runs<'_, N>,
    spec: &ControllerSpec,
    rec: &Recorder<N>,
    (t_zoom, window): (f64, f64),
    ((zx0, zx1), (zy0, zy1)): ((f64, f64), (f64, f64)),
) -> Vec<Panel> {
    let actual = |t0: f64| -> Vec<(f64, f64)> {
        rec.records
            .iter()
            .filter(|x| x.t_s >= t0 && x.t_s <= window + 1e-9)
            .map(|x| xy(&x.x))
            .collect()
    };
    let des = r.desired_path(0.0, window);
    let act = actual(f64::NEG_INFINITY);
    let s = spec.name();
    let pen = Pen {
        width: 2,
        ..controller_pen(spec)
    }
    .with_mark(Mark::None);
    let desired_pen = Pen::line(DESIRED, 7, Dash::Solid);
    let box_pts = vec![(zx0, zy0), (zx1, zy0), (zx1, zy1), (zx0, zy1), (zx0, zy0)];

    let mut whole = Panel::plane(format!("first {window:.0} s, from the start pose"));
    whole.legend = SeriesLabelPosition::LowerLeft;
    whole
        .series
        .push(Series::new("desired path X_d", des.clone(), desired_pen));
    whole
        .series
        .push(Series::new(format!("actual path X, {s}"), act.clone(), pen));
    if let Some(p0) = act.first() {
        whole.series.push(Series::new(
            "start pose of the end effector",
            vec![*p0],
            Pen::marks(INK, Mark::Circle, 8),
        ));
    }
    whole.series.push(Series::new(
        "start of the desired path",
        vec![des[0]],
        Pen::marks(INK, Mark::Plus, 11),
    ));
    whole.series.push(Series::new(
        format!("detail, t = {t_zoom:.0}–{window:.0} s"),
        box_pts,
        Pen::line(RGBColor(90, 90, 90), 1, Dash::Short),
    ));

    let mut detail = Panel::plane(format!(
        "detail: t = {t_zoom:.0} to {window:.0} s (same scale in every Fig. 4–5)"
    ));
    detail.x_range = Some((zx0, zx1));
    detail.y_range = Some((zy0, zy1));
    detail.legend = SeriesLabelPosition::LowerRight;
    detail.series.push(Series::new(
        "desired path X_d",
        r.desired_path(t_zoom, window),
        desired_pen,
    ));
    detail.series.push(Series::new(
        format!("actual path X, {s}"),
        actual(t_zoom),
        pen,
    ));
    vec![whole, detail]
}

/// The verdict under a tracking figure.
fn tracking_verdict<const N: usize>(
    r: &Runs<'_, N>,
    spec: &ControllerSpec,
    rec: &Recorder<N>,
) -> String {
    let j = r.judgement;
    let late = rec
        .summary
        .as_ref()
        .map_or(f64::NAN, |x| x.rms_error_late_m);
    if spec.name() == CT {
        let conv = rec.summary.as_ref().and_then(|x| x.converge_time_s);
        let stays = match conv {
            Some(t) => format!("stays under the convergence threshold from {t:.2} s on"),
            None => "never stays".to_string(),
        };
        return match &j.ct_offset {
            Some(c) => format!(
                "{}; it {stays} under {}. {}: computed torque on a model with {} \"fails to follow the desired path with a satisfactory precision\".",
                capitalise(&c.text),
                mm(CONVERGE_THRESHOLD_M),
                capitalise(c.verdict.phrase()),
                r.sc.describe_model_error()
            ),
            None => format!(
                "ct ends at late RMS ‖E‖ = {}; it {stays} under {}; no oracle run to compare with.",
                mm(late),
                mm(CONVERGE_THRESHOLD_M)
            ),
        };
    }
    let Some(s) = NnScheme::parse(spec.name()).filter(|_| spec.is_in_paper()) else {
        return baseline_verdict(j, spec.name(), rec, late);
    };
    let mut v = match (j.ct_late_m, j.beats_ct_alone(s)) {
        (Some(ct), _) if rec.diverged() => format!(
            "{s} diverged: disagrees with the paper (all schemes beat ct, whose late RMS ‖E‖ is {}).",
            mm(ct)
        ),
        (Some(ct), Some(ok)) => format!(
            "{s} ends at late RMS ‖E‖ = {} against ct's {} ({} lower): {} (all schemes do much better than ct).",
            mm(late),
            mm(ct),
            ratio(ct, late),
            crate::experiment::claims::Verdict::from_bool(ok).phrase()
        ),
        _ => format!(
            "{s} ends at late RMS ‖E‖ = {}; no ct run to compare with.",
            mm(late)
        ),
    };
    if let Some(n) = j.nn_stat(s) {
        let _ = write!(
            v,
            " Its ‖E‖ stays under {} from {} on.",
            mm(j.threshold_m),
            secs(n.learned_s)
        );
    }
    if let Some(c) = &j.faster {
        let _ = write!(v, " {}", c.sentence());
    }
    v
}

/// "N× below" or "N× above": `a` against `b`.
fn relative(a: f64, b: f64) -> String {
    if a < b {
        format!("{} below", ratio(b, a))
    } else {
        format!("{} above", ratio(a, b))
    }
}

/// The verdict under a baseline's tracking figure: how it compares with ct and with the best of
/// the paper's schemes; the paper has no such controller, so nothing to agree with.
fn baseline_verdict<const N: usize>(
    j: &Judgement,
    s: &str,
    rec: &Recorder<N>,
    late: f64,
) -> String {
    let none = "A baseline from the field, not in the paper: nothing to agree or disagree with.";
    if rec.diverged() {
        return format!("{s} diverged. {none}");
    }
    let mut v = format!("{s} ends at late RMS ‖E‖ = {}", mm(late));
    if let Some(ct) = j.ct_late_m {
        let _ = write!(v, ", {} ct's {}", relative(late, ct), mm(ct));
    }
    let best =
        j.nn.iter()
            .filter(|n| n.late_m.is_finite())
            .min_by(|a, b| a.late_m.total_cmp(&b.late_m));
    if let Some(b) = best {
        let _ = write!(
            v,
            " and {} the best NN scheme's ({}, {})",
            relative(late, b.late_m),
            b.scheme,
            mm(b.late_m)
        );
    }
    format!("{v}. {none}")
}

/// ‖v‖ of every record, against the iteration number.
fn v_series<const N: usize>(rec: &Recorder<N>) -> Vec<(f64, f64)> {
    let pts = rec
        .records
        .iter()
        .enumerate()
        .map(|(k, x)| (k as f64, x.cmd.v.norm()))
        .collect();
    thin(pts, 4000)
}

/// Fig. 6: ‖v‖ against iteration.
fn fig6_v<const N: usize>(r: &Runs<'_, N>) -> Option<Drawn> {
    let nn_runs = r.nn_runs();
    if nn_runs.is_empty() {
        return None;
    }
    let mut p = Panel::new(
        "",
        "control iteration k (one every control period)",
        "‖v‖ (m/s²), log scale",
    );
    p.log_y = true;
    if let Some(ct) = r.recorder(CT) {
        p.series.push(Series::new(
            "ct (no learning), for reference",
            v_series(ct),
            Pen::line(RGBColor(190, 190, 190), 3, Dash::Solid),
        ));
    }
    for (i, (s, rec)) in nn_runs.iter().enumerate() {
        p.series.push(
            Series::new(s.label(r.sc), v_series(rec), controller_pen(s))
                .marks(10, 0.2 + 0.15 * i as f64),
        );
    }
    let period = r.sc.timing.control_period_s;
    let n = nn_runs[0].1.records.len();
    Some(Drawn {
        name: "fig6_v".into(),
        chart: Chart::single(
            (1400, 820),
            "Fig. 6: training signal v against iteration",
            p,
        ),
        caption: format!(
            "The training signal ‖v‖ = ‖Ë + K_D Ė + K_P E‖ against control iteration k (0 to {}, one per {:.0} ms) for the four NN schemes, with ct's for reference. Log y axis: the paper plots v on a linear axis over 800 iterations, where the start transient (hundreds of m/s²) flattens everything after it; on a log axis both the transient and the learning are visible.",
            n.saturating_sub(1),
            period * 1e3
        ),
        verdict: fig6_verdict(r, &nn_runs),
    })
}

/// The verdict of Fig. 6: the residual v after the transient, and how fast v falls during it.
fn fig6_verdict<const N: usize>(r: &Runs<'_, N>, nn_runs: &[&Recorded<N>]) -> String {
    let j = r.judgement;
    let period = r.sc.timing.control_period_s;
    let mut verdict = String::new();
    if let Some(c) = &j.v_falls {
        let _ = write!(
            verdict,
            "After the start transient (second half of the run), {}, as the paper's Fig. 6 shows: this {}.",
            c.text,
            c.verdict.phrase()
        );
    }
    let ct_late_v = r.recorder(CT).map(|ct| {
        let end = ct.records.last().map(|x| x.t_s).unwrap_or(0.0);
        let late: Vec<f64> = ct
            .records
            .iter()
            .filter(|x| x.t_s >= 0.5 * end)
            .map(|x| x.cmd.v.norm())
            .collect();
        rms(&late)
    });
    if let Some(thr) = ct_late_v
        .map(|v| LEARNED_FRACTION * v)
        .filter(|v| v.is_finite() && *v > 0.0)
    {
        let list = nn_runs
            .iter()
            .map(|(s, rec)| {
                let trace: Vec<(f64, f64)> = rec
                    .records
                    .iter()
                    .map(|x| (x.t_s, x.cmd.v.norm()))
                    .collect();
                let k = settle_time(&trace, thr).map(|t| (t / period).round() as usize);
                format!(
                    "{} {}",
                    s.name(),
                    k.map(|x| format!("k = {x}"))
                        .unwrap_or_else(|| "never".into())
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let _ = write!(
            verdict,
            " During the transient the four fall alike: ‖v‖ stays under {thr:.3} m/s² (a tenth of ct's late RMS ‖v‖) from {list}."
        );
    }
    if let Some(c) = &j.faster {
        let _ = write!(verdict, " {}", c.sentence());
    }
    verdict.trim().to_string()
}
