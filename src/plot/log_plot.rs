//! Plotting one MCAP log from the file alone: desired and actual path, ‖E‖ against time, and the
//! controller's own extra signals when it logged any.

use super::chart::{Chart, Panel, Series};
use super::draw::render;
use super::geometry::thin;
use super::style::{DESIRED, Dash, INK, Mark, Pen};
use crate::sim::CONVERGE_THRESHOLD_M;
use anyhow::{anyhow, bail};
use plotters::prelude::*;
use std::path::Path;
/// The colours of the event marks, in the order the kinds first occur.
const EVENT_COLORS: [RGBColor; 4] = [
    RGBColor(200, 70, 0),
    RGBColor(0, 110, 190),
    RGBColor(130, 0, 150),
    RGBColor(0, 140, 60),
];

/// Plot one MCAP log: desired and actual path, and ‖E‖ against time with a vertical mark at each
/// scenario event (one legend entry per kind), read from the file alone (topics `/arm/cartesian`
/// and `/events`, the `run` metadata for the title); for an arm with structural effects also the
/// arm view of [`super::structure`]. The format follows the extension of `out` (.svg or .png).
pub fn plot_log(mcap: &Path, out: &Path) -> anyhow::Result<()> {
    let msgs = crate::log::read_topic(mcap, crate::log::topics::CARTESIAN)?;
    let name = mcap.display();
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let pair = |v: &serde_json::Value, key: &str| -> anyhow::Result<(f64, f64)> {
        let a = v
            .get(key)
            .and_then(|x| x.as_array())
            .ok_or_else(|| anyhow!("{name}: a /arm/cartesian message has no array `{key}`"))?;
        if a.len() < 2 {
            bail!("{name}: `{key}` has {} components, expected 2", a.len());
        }
        Ok((num(&a[0]), num(&a[1])))
    };
    let (mut des, mut act, mut err) = (Vec::new(), Vec::new(), Vec::new());
    for m in &msgs {
        let t = m
            .get("t")
            .map(num)
            .ok_or_else(|| anyhow!("{name}: a /arm/cartesian message has no `t`"))?;
        des.push(pair(m, "x_des")?);
        act.push(pair(m, "x")?);
        err.push((t, m.get("e_norm").map(num).unwrap_or(f64::NAN)));
    }
    if msgs.is_empty() {
        bail!("{name}: no messages on {}", crate::log::topics::CARTESIAN);
    }
    let stem = mcap
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut path = Panel::plane("path in the x–y plane");
    path.legend = SeriesLabelPosition::LowerRight;
    path.series.push(Series::new(
        "desired path X_d",
        thin(des.clone(), 4000),
        Pen::line(DESIRED, 7, Dash::Solid),
    ));
    path.series.push(Series::new(
        "actual path X",
        thin(act.clone(), 4000),
        Pen::line(INK, 2, Dash::Solid),
    ));
    path.series.push(Series::new(
        "actual start",
        vec![act[0]],
        Pen::marks(INK, Mark::Circle, 8),
    ));
    path.series.push(Series::new(
        "desired start",
        vec![des[0]],
        Pen::marks(INK, Mark::Plus, 11),
    ));
    let mut e = Panel::new("tracking error", "time t (s)", "‖E‖ (m), log scale");
    e.log_y = true;
    e.series.push(Series::new(
        "‖E‖",
        thin(err.clone(), 4000),
        Pen::line(INK, 2, Dash::Solid),
    ));
    let (t0, t1) = (err[0].0, err[err.len() - 1].0);
    e.series.push(Series::new(
        format!("{} mm convergence threshold", CONVERGE_THRESHOLD_M * 1e3),
        vec![(t0, CONVERGE_THRESHOLD_M), (t1, CONVERGE_THRESHOLD_M)],
        Pen::line(RGBColor(60, 60, 60), 1, Dash::Long),
    ));
    // A log of armlab's has both; another writer's may have neither.
    let mut info = crate::log::inspect(mcap)?;
    if info.channel(crate::log::topics::EVENTS).is_some() {
        let events = crate::log::read_topic(mcap, crate::log::topics::EVENTS)?;
        mark_events(&mut e, &events, &err);
    }
    let run = info.metadata.remove("run").unwrap_or_default();
    // Logs written before the key was `controller` call it `scheme`.
    let controller = run.get("controller").or_else(|| run.get("scheme"));
    let about = match (controller, run.get("scenario")) {
        (Some(c), Some(s)) => format!("{c} on {s}, "),
        (Some(c), None) => format!("{c}, "),
        _ => String::new(),
    };
    let mut panels = vec![path, e];
    if info.channel(crate::log::topics::CONTROLLER).is_some() {
        let ctl = crate::log::read_topic(mcap, crate::log::topics::CONTROLLER)?;
        panels.extend(extra_panel(&ctl));
    }
    // A structural arm's log gets the arm view beside them.
    if let Some(view) = super::structure::arm_view_of(mcap, &des, &act)? {
        panels.push(view);
    }
    let chart = Chart {
        size: (850 * panels.len() as u32, 780),
        cols: panels.len(),
        title: Some(format!(
            "{stem}: {about}{} messages on /arm/cartesian",
            msgs.len()
        )),
        panels,
    };
    render(&chart, out)
}

/// The controller's extra signals (`/controller`'s `extra_names` and `extra`) against time, one
/// line per name; `None` when no message carries one.
fn extra_panel(ctl: &[serde_json::Value]) -> Option<Panel> {
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for m in ctl {
        let t = m.get("t").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        let names = m.get("extra_names").and_then(|v| v.as_array());
        let values = m.get("extra").and_then(|v| v.as_array());
        let (Some(names), Some(values)) = (names, values) else {
            continue;
        };
        for (name, value) in names.iter().zip(values) {
            let (Some(name), Some(v)) = (name.as_str(), value.as_f64()) else {
                continue;
            };
            match lines.iter_mut().find(|(n, _)| n == name) {
                Some((_, pts)) => pts.push((t, v)),
                None => lines.push((name.to_string(), vec![(t, v)])),
            }
        }
    }
    if lines.is_empty() {
        return None;
    }
    let mut panel = Panel::new(
        "the controller's extra signals",
        "time t (s)",
        "value (own units)",
    );
    for (k, (name, pts)) in lines.into_iter().enumerate() {
        let pen = Pen::line(EVENT_COLORS[k % EVENT_COLORS.len()], 2, Dash::Solid);
        panel
            .series
            .push(Series::new(format!("extra: {name}"), thin(pts, 4000), pen));
    }
    Some(panel)
}

/// A vertical line on the error panel at the time of every event, spanning the error's range;
/// the first line of each kind carries the legend entry (`event: attach_payload`).
fn mark_events(panel: &mut Panel, events: &[serde_json::Value], err: &[(f64, f64)]) {
    let positive = err
        .iter()
        .map(|p| p.1)
        .filter(|v| *v > 0.0 && v.is_finite());
    let lo = positive.clone().fold(f64::INFINITY, f64::min);
    let hi = positive.fold(0.0, f64::max);
    if !(lo <= hi) {
        return;
    }
    let mut kinds: Vec<String> = Vec::new();
    for ev in events {
        let (Some(t), Some(kind)) = (
            ev.get("t").and_then(|v| v.as_f64()),
            ev.get("kind").and_then(|v| v.as_str()),
        ) else {
            continue;
        };
        let first = !kinds.iter().any(|k| k == kind);
        if first {
            kinds.push(kind.to_string());
        }
        let at = kinds.iter().position(|k| k == kind).unwrap_or(0);
        let pen = Pen::line(EVENT_COLORS[at % EVENT_COLORS.len()], 2, Dash::Short);
        let pts = vec![(t, lo), (t, hi)];
        panel.series.push(if first {
            Series::new(format!("event: {kind}"), pts, pen)
        } else {
            Series::unlabelled(pts, pen)
        });
    }
}
