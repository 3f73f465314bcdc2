//! The arm view of a log of an arm with structural effects: the arm at a few instants, with its
//! bending links, the rotors' marks (which turn with θ, so that their angle against the link is
//! the deflection), the pendulum, the wall and the contact points and forces, all read from the
//! log (`/arm/joint_state`, `/arm/hidden` and the `scenario` metadata).

use super::chart::{Panel, Series};
use super::geometry::thin;
use super::style::{Dash, INK, Mark, Pen};
use crate::log::scene::ArmDrawing;
use crate::scenario::Scenario;
use anyhow::{Context, anyhow};
use plotters::prelude::*;
use serde_json::Value;
use std::path::Path;

/// What one logged instant holds for the drawing.
struct Instant {
    t: f64,
    q: Vec<f64>,
    deflection: Vec<f64>,
    segments: Vec<f64>,
    pendulum: Option<f64>,
    contact: Option<([f64; 2], [f64; 2])>,
}

fn floats(m: &Value, key: &str) -> Vec<f64> {
    m.get(key)
        .and_then(|v| v.as_array())
        .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
        .unwrap_or_default()
}

/// A magnification of 1, 2 or 5 × 10ⁿ that shows `largest` as about `shown` (never below 1).
fn magnification(largest: f64, shown: f64) -> f64 {
    if !(largest > 0.0) || largest >= shown {
        return 1.0;
    }
    let raw = shown / largest;
    let decade = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .rev()
        .find(|s| s * decade <= raw)
        .unwrap_or(1.0);
    step * decade
}

/// The scenario a log was run on, from its `scenario` metadata.
pub(super) fn logged_scenario(mcap: &Path) -> anyhow::Result<Option<Scenario>> {
    let info = crate::log::inspect(mcap)?;
    if !info.metadata.contains_key("hidden") {
        return Ok(None);
    }
    let text = info
        .metadata
        .get("scenario")
        .and_then(|m| m.get("toml"))
        .ok_or_else(|| anyhow!("{}: no scenario metadata", mcap.display()))?;
    let sc = Scenario::parse(
        text,
        &format!("{} (scenario metadata)", mcap.display()),
        &[],
    )
    .map_err(|e| anyhow!("{e}"))?;
    Ok(Some(sc))
}

/// The arm-view panel of a structural log, `desired` and `actual` being its paths.
pub(super) fn arm_view(
    mcap: &Path,
    sc: &Scenario,
    desired: &[(f64, f64)],
    actual: &[(f64, f64)],
) -> anyhow::Result<Panel> {
    let drawing = ArmDrawing::of(sc);
    let joints = crate::log::read_topic(mcap, crate::log::topics::JOINT_STATE)?;
    let hidden = crate::log::read_topic(mcap, crate::log::topics::HIDDEN)?;
    let all: Vec<Instant> = joints
        .iter()
        .zip(&hidden)
        .map(|(j, h)| {
            let p = floats(h, "pendulum");
            let (f, at) = (floats(h, "contact_force"), floats(h, "contact_point"));
            Instant {
                t: j.get("t").and_then(Value::as_f64).unwrap_or(f64::NAN),
                q: floats(j, "q"),
                deflection: floats(h, "deflection"),
                segments: floats(h, "segment_q"),
                pendulum: p.first().copied(),
                contact: (h.get("in_contact") == Some(&Value::Bool(true)) && f.len() == 2)
                    .then(|| ([at[0], at[1]], [f[0], f[1]])),
            }
        })
        .collect();
    anyhow::ensure!(
        !all.is_empty(),
        "{}: no messages on /arm/hidden",
        mcap.display()
    );
    // Four instants over the run, and the moment of the largest contact force.
    let n = all.len();
    let mut picks: Vec<usize> = (1..=4).map(|k| (k * (n - 1)) / 4).collect();
    let strongest = all
        .iter()
        .enumerate()
        .filter_map(|(i, x)| x.contact.map(|(_, f)| (i, f[0].hypot(f[1]))))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((i, _)) = strongest {
        picks.push(i);
        picks.sort_unstable();
        picks.dedup();
    }
    // Deflections and bending are magnified until the largest at the drawn instants shows.
    let peak =
        |f: &dyn Fn(&Instant) -> f64| picks.iter().map(|&i| f(&all[i])).fold(0.0f64, f64::max);
    let largest = |v: &[f64]| v.iter().fold(0.0f64, |a, d| a.max(d.abs()));
    let defl_mag = magnification(peak(&|i| largest(&i.deflection)), 0.25);
    let bend_mag = magnification(peak(&|i| largest(&i.segments)), 0.08);
    let what = if strongest.is_some() {
        "arm at 4 instants and the peak force"
    } else {
        "arm at 4 instants, light → dark"
    };
    let mut p = Panel::plane(view_title(&drawing, defl_mag, bend_mag));
    // The wall raises the view's top: the upper left is free then, the lower right otherwise.
    p.legend = if drawing.contact.is_some() {
        SeriesLabelPosition::UpperLeft
    } else {
        SeriesLabelPosition::LowerRight
    };
    p.series.push(Series::new(
        "desired path X_d",
        thin(desired.to_vec(), 4000),
        Pen::line(RGBColor(0, 114, 178), 2, Dash::Long),
    ));
    p.series.push(Series::new(
        "end-effector path",
        thin(actual.to_vec(), 4000),
        Pen::line(INK, 1, Dash::Solid),
    ));
    if let Some(c) = drawing.contact {
        p.series.push(wall(&c));
        let trail: Vec<(f64, f64)> = all
            .iter()
            .filter_map(|x| x.contact.map(|(a, _)| (a[0], a[1])))
            .collect();
        if !trail.is_empty() {
            p.series.push(Series::new(
                "contact points",
                thin(trail, 400),
                Pen::marks(RGBColor(200, 20, 140), Mark::Disc, 3),
            ));
        }
    }
    let k = picks.len().max(2) as f64;
    for (rank, &i) in picks.iter().enumerate() {
        let label = (rank == 0).then_some(what);
        let shade = rank as f64 / (k - 1.0);
        draw_instant(
            &mut p,
            &drawing,
            &all[i],
            shade,
            (defl_mag, bend_mag),
            label,
        );
    }
    Ok(p)
}

/// The panel's title: what is drawn, and any magnification.
fn view_title(d: &ArmDrawing, defl: f64, bend: f64) -> String {
    let what = match d.effects.len() {
        0..=2 => d.effects.join(", ").replace('_', " "),
        n => format!("{n} structural effects"),
    };
    let mut parts = vec![format!("the arm with {what}")];
    if d.hidden.deflections && defl > 1.0 {
        parts.push(format!("rotor marks: deflection ×{defl}"));
    }
    if d.hidden.segments && bend > 1.0 {
        parts.push(format!("bending ×{bend}"));
    }
    parts.join("; ")
}

/// The wall's outline.
fn wall(c: &crate::plant::Contact) -> Series {
    let ([cx, cy], angle) = c.wall_pose();
    let (s, co) = angle.sin_cos();
    let (hx, hy) = (c.wall_half_length_m, 0.5 * c.wall_thickness_m);
    let corner = |u: f64, v: f64| (cx + co * u - s * v, cy + s * u + co * v);
    let pts = vec![
        corner(-hx, -hy),
        corner(hx, -hy),
        corner(hx, hy),
        corner(-hx, hy),
        corner(-hx, -hy),
    ];
    Series::new(
        "wall",
        pts,
        Pen::line(RGBColor(110, 110, 120), 4, Dash::Solid),
    )
}

/// One instant: links (through their segments), joints, rotor marks, pendulum, contact force.
fn draw_instant(
    p: &mut Panel,
    d: &ArmDrawing,
    x: &Instant,
    shade: f64,
    (defl_mag, bend_mag): (f64, f64),
    label: Option<&str>,
) {
    let labelled = label.is_some();
    let g = (200.0 - 170.0 * shade) as u8;
    let grey = RGBColor(g, g, g);
    let k = d.segments;
    let (mut at, mut angle) = ((0.0, 0.0), 0.0);
    let mut chain = vec![at];
    let mut joint_at = Vec::new();
    let mut inner = 0;
    for (i, &len) in d.lengths_m.iter().enumerate() {
        joint_at.push((at, angle));
        angle += x.q.get(i).copied().unwrap_or(0.0);
        for j in 0..k {
            if j > 0 {
                angle += bend_mag * x.segments.get(inner).copied().unwrap_or(0.0);
                inner += 1;
            }
            let l = len / k as f64;
            at = (at.0 + l * angle.cos(), at.1 + l * angle.sin());
            chain.push(at);
        }
    }
    let pen = Pen {
        size: 4,
        ..Pen::line(grey, 5, Dash::Solid).with_mark(Mark::Disc)
    };
    p.series.push(Series {
        label: label.map(String::from),
        ..Series::unlabelled(chain, pen).marks(0, 0.0)
    });
    if d.rotors {
        for (i, &((jx, jy), parent)) in joint_at.iter().enumerate() {
            let q = x.q.get(i).copied().unwrap_or(0.0);
            let theta = q - defl_mag * x.deflection.get(i).copied().unwrap_or(0.0);
            let a = parent + theta;
            let r = 0.12 * d.lengths_m[i].min(1.0);
            p.series.push(Series {
                label: (labelled && i == 0).then(|| "rotor mark (θ)".into()),
                ..Series::unlabelled(
                    vec![(jx, jy), (jx + r * a.cos(), jy + r * a.sin())],
                    Pen::line(RGBColor(30, 150, 60), 4, Dash::Solid),
                )
            });
        }
    }
    if let (Some(len), Some(psi)) = (d.pendulum_m, x.pendulum) {
        let bob = (at.0 + len * psi.sin(), at.1 - len * psi.cos());
        p.series.push(Series {
            label: labelled.then(|| "pendulum".into()),
            ..Series::unlabelled(
                vec![at, bob],
                Pen::line(RGBColor(190, 120, 20), 3, Dash::Solid).with_mark(Mark::Disc),
            )
            .marks(0, 0.0)
        });
        p.series.push(Series::unlabelled(
            vec![bob],
            Pen::marks(RGBColor(190, 120, 20), Mark::Disc, 8),
        ));
    }
    if let Some(([cx, cy], [fx, fy])) = x.contact {
        const M_PER_N: f64 = 0.01;
        let first = !p.series.iter().any(|s| {
            s.label
                .as_deref()
                .is_some_and(|l| l.starts_with("wall's force"))
        });
        p.series.push(Series {
            label: first.then(|| "wall's force (1 cm per N)".to_string()),
            ..Series::unlabelled(
                vec![(cx, cy), (cx + fx * M_PER_N, cy + fy * M_PER_N)],
                Pen::line(RGBColor(200, 20, 140), 4, Dash::Solid),
            )
        });
    }
    let note = super::extra::instant_note(&p.notes, at, (x.t * 100.0).round() / 100.0);
    p.notes.push(note);
}

/// The arm view of `mcap` if it is the log of a structural arm (else `None`).
pub(super) fn arm_view_of(
    mcap: &Path,
    desired: &[(f64, f64)],
    actual: &[(f64, f64)],
) -> anyhow::Result<Option<Panel>> {
    let Some(sc) = logged_scenario(mcap).context("cannot read the log's scenario")? else {
        return Ok(None);
    };
    arm_view(mcap, &sc, desired, actual).map(Some)
}
