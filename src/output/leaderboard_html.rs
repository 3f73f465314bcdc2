//! The leaderboard as one self-contained HTML page that opens from disk: the ranking (sortable),
//! rliable's aggregate intervals, performance profiles, margin bars, a per-scenario heatmap and
//! the probability-of-improvement matrix, each drawn as inline SVG. No file, font or script is
//! fetched; the one script sorts the table.

use super::leaderboard::{estimate, margin, sig3};
use crate::experiment::benchmark::Results;
use crate::experiment::benchmark::results::BoardRow;
use std::fmt::Write;

/// Text made safe for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The colour of the k-th entry: Okabe–Ito's eight, then darker and lighter variants.
fn colour(k: usize) -> String {
    const BASE: [(u8, u8, u8); 8] = [
        (0, 114, 178),
        (213, 94, 0),
        (0, 158, 115),
        (204, 121, 167),
        (230, 159, 0),
        (86, 180, 233),
        (120, 120, 120),
        (240, 228, 66),
    ];
    let (r, g, b) = BASE[k % 8];
    let f = [1.0, 0.6, 1.3][(k / 8) % 3];
    let c = |x: u8| ((x as f64 * f).min(255.0)) as u8;
    format!("#{:02x}{:02x}{:02x}", c(r), c(g), c(b))
}

/// A colour on a score from 0 (dark red) through 0.5 (yellow) to 1 and above (green).
fn heat(s: f64) -> String {
    let t = s.clamp(0.0, 1.0);
    let (r, g, b) = if t < 0.5 {
        let u = t / 0.5;
        (165.0 + 90.0 * u, 0.0 + 200.0 * u, 38.0 + 20.0 * u)
    } else {
        let u = (t - 0.5) / 0.5;
        (255.0 - 229.0 * u, 200.0 - 48.0 * u, 58.0 - 8.0 * u)
    };
    format!("rgb({},{},{})", r as u8, g as u8, b as u8)
}

/// The performance profiles: the fraction of runs scoring above τ, each entry a line with its
/// interval as a band.
fn profiles_svg(res: &Results, order: &[usize]) -> String {
    let legend_w = 200.0;
    let (w, h, l, t, r, b) = (
        640.0 + legend_w,
        360.0f64.max(24.0 + 16.0 * order.len() as f64),
        56.0,
        16.0,
        16.0 + legend_w,
        44.0,
    );
    let x = |tau: f64| l + (w - l - r) * tau / 1.2;
    let y = |f: f64| t + (h - t - b) * (1.0 - f);
    let mut s = format!(
        "<svg id=\"profiles\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"performance profiles\">"
    );
    for k in 0..=6 {
        let tau = k as f64 * 0.2;
        let _ = write!(
            s,
            "<line x1=\"{0}\" x2=\"{0}\" y1=\"{1}\" y2=\"{2}\" class=\"grid\"/><text x=\"{0}\" y=\"{3}\" class=\"tick\" text-anchor=\"middle\">{tau:.1}</text>",
            x(tau),
            t,
            h - b,
            h - b + 16.0
        );
    }
    for k in 0..=5 {
        let f = k as f64 * 0.2;
        let _ = write!(
            s,
            "<line x1=\"{l}\" x2=\"{0}\" y1=\"{1}\" y2=\"{1}\" class=\"grid\"/><text x=\"{2}\" y=\"{3}\" class=\"tick\" text-anchor=\"end\">{f:.1}</text>",
            w - r,
            y(f),
            l - 6.0,
            y(f) + 4.0
        );
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" class=\"label\" text-anchor=\"middle\">normalised score τ</text><text x=\"14\" y=\"{}\" class=\"label\" text-anchor=\"middle\" transform=\"rotate(-90 14 {})\">fraction of runs with score &gt; τ</text>",
        0.5 * (l + w - r),
        h - 6.0,
        0.5 * (t + h - b),
        0.5 * (t + h - b)
    );
    for (k, &i) in order.iter().enumerate() {
        let p = &res.profiles[i];
        let band: Vec<String> = p
            .tau
            .iter()
            .zip(&p.hi)
            .map(|(a, v)| format!("{:.1},{:.1}", x(*a), y(*v)))
            .chain(
                p.tau
                    .iter()
                    .zip(&p.lo)
                    .rev()
                    .map(|(a, v)| format!("{:.1},{:.1}", x(*a), y(*v))),
            )
            .collect();
        let line: Vec<String> = p
            .tau
            .iter()
            .zip(&p.fraction)
            .map(|(a, v)| format!("{:.1},{:.1}", x(*a), y(*v)))
            .collect();
        let c = colour(k);
        let name = esc(&res.meta.entries[i].name);
        let _ = write!(
            s,
            "<polygon class=\"band\" fill=\"{c}\" points=\"{}\"/><polyline class=\"profile\" data-entry=\"{name}\" stroke=\"{c}\" points=\"{}\"><title>{name}</title></polyline>",
            band.join(" "),
            line.join(" ")
        );
        let ly = t + 8.0 + 16.0 * k as f64;
        let lx = w - legend_w + 10.0;
        let _ = write!(
            s,
            "<line class=\"key\" x1=\"{lx}\" x2=\"{}\" y1=\"{ly}\" y2=\"{ly}\" stroke=\"{c}\" stroke-width=\"3\"/><text x=\"{}\" y=\"{}\" class=\"name\">{name}</text>",
            lx + 18.0,
            lx + 24.0,
            ly + 4.0
        );
    }
    s + "</svg>"
}

/// The aggregate intervals: for each entry its mean, IQM and median with their 95% intervals,
/// on one score axis each (rliable's aggregate plot).
fn aggregates_svg(res: &Results) -> String {
    let rows = res.board.len();
    let (l, panel, gap, rh) = (180.0, 200.0, 24.0, 18.0);
    let w = l + 3.0 * panel + 2.0 * gap + 10.0;
    let h = 40.0 + rh * rows as f64 + 10.0;
    let lo = res
        .board
        .iter()
        .map(|r| {
            r.aggregates
                .mean
                .lo
                .min(r.aggregates.iqm.lo)
                .min(r.aggregates.median.lo)
        })
        .fold(1.0f64, f64::min)
        .min(0.0);
    let hi = res
        .board
        .iter()
        .map(|r| {
            r.aggregates
                .mean
                .hi
                .max(r.aggregates.iqm.hi)
                .max(r.aggregates.median.hi)
        })
        .fold(0.0f64, f64::max)
        .max(1.0);
    let mut s = format!(
        "<svg id=\"aggregates\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"aggregate scores with intervals\">"
    );
    for (p, title) in ["mean (primary)", "IQM", "median"].iter().enumerate() {
        let x0 = l + p as f64 * (panel + gap);
        let x = |v: f64| x0 + panel * (v - lo) / (hi - lo);
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"14\" class=\"label\" text-anchor=\"middle\">{title}</text>",
            x0 + 0.5 * panel
        );
        for v in [0.0, 0.5, 1.0] {
            let _ = write!(
                s,
                "<line x1=\"{0}\" x2=\"{0}\" y1=\"24\" y2=\"{1}\" class=\"grid\"/><text x=\"{0}\" y=\"34\" class=\"tick\" text-anchor=\"middle\">{v:.1}</text>",
                x(v),
                h - 10.0
            );
        }
        for (k, r) in res.board.iter().enumerate() {
            let e = [r.aggregates.mean, r.aggregates.iqm, r.aggregates.median][p];
            let yy = 40.0 + rh * k as f64 + 0.5 * rh;
            let c = colour(k);
            let (x_lo, x_hi, x_v) = (x(e.lo), x(e.hi), x(e.value));
            let _ = write!(
                s,
                "<rect class=\"ci\" x=\"{x_lo:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"10\" fill=\"{c}\"><title>{}: {}</title></rect><line class=\"point\" x1=\"{x_v:.1}\" x2=\"{x_v:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#000\"/>",
                yy - 5.0,
                (x_hi - x_lo).max(1.0),
                esc(&r.entry),
                estimate(&e),
                yy - 7.0,
                yy + 7.0,
            );
            if p == 0 {
                let _ = write!(
                    s,
                    "<text x=\"{}\" y=\"{:.1}\" class=\"name\" text-anchor=\"end\">{}</text>",
                    l - 8.0,
                    yy + 4.0,
                    esc(&r.entry)
                );
            }
        }
    }
    s + "</svg>"
}

/// The margin bars: each entry's median margin on the effective step (log axis, ×) and its
/// median delay margin (ms), with its smallest as a tick.
fn margins_svg(res: &Results) -> String {
    let rows = res.board.len();
    let (l, panel, gap, rh) = (180.0, 260.0, 40.0, 18.0);
    let w = l + 2.0 * panel + gap + 20.0;
    let h = 44.0 + rh * rows as f64 + 10.0;
    let mut s = format!(
        "<svg id=\"margins\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"margins\">"
    );
    // Step: log10 k from −3 to 3.
    let xs = |k: f64| l + panel * ((k.max(1e-3).log10() + 3.0) / 6.0);
    let delay_hi = res
        .board
        .iter()
        .filter_map(|r| r.delay_margin.as_ref().and_then(|m| m.median))
        .fold(0.01f64, f64::max);
    let x0 = l + panel + gap;
    let xd = |d: f64| x0 + panel * (d / delay_hi).min(1.0);
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"14\" class=\"label\" text-anchor=\"middle\">margin on the effective step (median, ×; tick: smallest)</text><text x=\"{}\" y=\"14\" class=\"label\" text-anchor=\"middle\">delay margin (median, ms; tick: smallest)</text>",
        l + 0.5 * panel,
        x0 + 0.5 * panel
    );
    for (e, label) in (-3..=3).zip(["0.001", "0.01", "0.1", "1", "10", "100", "1000"]) {
        let k = 10f64.powi(e);
        let _ = write!(
            s,
            "<line x1=\"{0:.1}\" x2=\"{0:.1}\" y1=\"24\" y2=\"{1}\" class=\"grid\"/><text x=\"{0:.1}\" y=\"36\" class=\"tick\" text-anchor=\"middle\">{label}</text>",
            xs(k),
            h - 10.0,
        );
    }
    for f in [0.0, 0.5, 1.0] {
        let _ = write!(
            s,
            "<line x1=\"{0:.1}\" x2=\"{0:.1}\" y1=\"24\" y2=\"{1}\" class=\"grid\"/><text x=\"{0:.1}\" y=\"36\" class=\"tick\" text-anchor=\"middle\">{2}</text>",
            xd(f * delay_hi),
            h - 10.0,
            sig3(1e3 * f * delay_hi)
        );
    }
    for (k, r) in res.board.iter().enumerate() {
        let yy = 44.0 + rh * k as f64 + 0.5 * rh;
        let c = colour(k);
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" class=\"name\" text-anchor=\"end\">{}</text>",
            l - 8.0,
            yy + 4.0,
            esc(&r.entry)
        );
        if let Some(m) = &r.step_margin
            && let Some(med) = m.median
        {
            let min = m.min.as_ref().and_then(|w| w.value).unwrap_or(0.0);
            let _ = write!(
                s,
                "<rect class=\"bar step\" x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"10\" fill=\"{c}\"><title>{}: {}</title></rect><line x1=\"{5:.1}\" x2=\"{5:.1}\" y1=\"{6:.1}\" y2=\"{7:.1}\" stroke=\"#000\"/>",
                xs(1e-3),
                yy - 5.0,
                (xs(med) - xs(1e-3)).max(1.0),
                esc(&r.entry),
                esc(&margin(&r.step_margin, false)),
                xs(min),
                yy - 7.0,
                yy + 7.0
            );
        }
        if let Some(m) = &r.delay_margin
            && let Some(med) = m.median
        {
            let min = m.min.as_ref().and_then(|w| w.value).unwrap_or(0.0);
            let _ = write!(
                s,
                "<rect class=\"bar delay\" x=\"{x0:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"10\" fill=\"{c}\"><title>{}: {}</title></rect><line x1=\"{4:.1}\" x2=\"{4:.1}\" y1=\"{5:.1}\" y2=\"{6:.1}\" stroke=\"#000\"/>",
                yy - 5.0,
                (xd(med) - x0).max(1.0),
                esc(&r.entry),
                esc(&margin(&r.delay_margin, true)),
                xd(min),
                yy - 7.0,
                yy + 7.0
            );
        }
    }
    s + "</svg>"
}

/// The heatmap: each entry's median score on each scenario.
fn heatmap_svg(res: &Results, order: &[usize]) -> String {
    let scen = &res.meta.scenarios;
    let (l, top, cw, rh) = (180.0, 150.0, 16.0, 18.0);
    let w = l + cw * scen.len() as f64 + 140.0;
    let h = top + rh * order.len() as f64 + 44.0;
    let mut s = format!(
        "<svg id=\"heatmap\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"median score by scenario\">"
    );
    for (j, sc) in scen.iter().enumerate() {
        let xx = l + cw * j as f64 + 0.5 * cw;
        let _ = write!(
            s,
            "<text class=\"tick\" transform=\"translate({:.1} {}) rotate(-60)\">{}</text>",
            xx + 3.0,
            top - 6.0,
            esc(&sc.key)
        );
    }
    for (k, &i) in order.iter().enumerate() {
        let yy = top + rh * k as f64;
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" class=\"name\" text-anchor=\"end\">{}</text>",
            l - 8.0,
            yy + 13.0,
            esc(&res.meta.entries[i].name)
        );
        for (j, v) in res.heatmap[i].iter().enumerate() {
            let _ = write!(
                s,
                "<rect class=\"cell\" x=\"{:.1}\" y=\"{yy:.1}\" width=\"{}\" height=\"{}\" fill=\"{}\"><title>{} on {}: median score {:.3}</title></rect>",
                l + cw * j as f64,
                cw - 1.0,
                rh - 1.0,
                heat(*v),
                esc(&res.meta.entries[i].name),
                esc(&scen[j].key),
                v
            );
        }
    }
    // The colour key: median score from 0 to 1.
    let ky = top + rh * order.len() as f64 + 12.0;
    for k in 0..=20 {
        let v = k as f64 / 20.0;
        let _ = write!(
            s,
            "<rect x=\"{:.1}\" y=\"{ky:.1}\" width=\"8\" height=\"10\" fill=\"{}\"/>",
            l + 8.0 * k as f64,
            heat(v)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{l}\" y=\"{:.1}\" class=\"tick\">0</text><text x=\"{:.1}\" y=\"{:.1}\" class=\"tick\" text-anchor=\"end\">1</text><text x=\"{:.1}\" y=\"{:.1}\" class=\"tick\">median score (1: the best of the reference set; 0: 1000× its error, or diverged)</text>",
        ky + 22.0,
        l + 168.0,
        ky + 22.0,
        l + 180.0,
        ky + 9.0
    );
    s + "</svg>"
}

/// The probability-of-improvement matrix: P(row > column).
fn improvement_table(res: &Results, order: &[usize]) -> String {
    let names = |i: usize| esc(&res.meta.entries[i].name);
    let mut s = String::from(
        "<table id=\"improvement\" class=\"matrix\"><thead><tr><th>P(row &gt; column)</th>",
    );
    for &j in order {
        let _ = write!(s, "<th class=\"col\"><span>{}</span></th>", names(j));
    }
    s += "</tr></thead><tbody>";
    for &i in order {
        let _ = write!(s, "<tr><th>{}</th>", names(i));
        for &j in order {
            let e = res.improvement[i][j];
            let _ = write!(
                s,
                "<td style=\"background:{}\" title=\"{} [{:.2}, {:.2}]\">{:.2}</td>",
                heat(e.value),
                e.value,
                e.lo,
                e.hi,
                e.value
            );
        }
        s += "</tr>";
    }
    s + "</tbody></table>"
}

/// An estimate as a table cell: the value, its interval below it.
fn est_cell(e: &crate::experiment::benchmark::stats::Estimate) -> String {
    format!(
        "<td data-v=\"{}\">{:.3}<span class=\"at\">[{:.3}, {:.3}]</span></td>",
        e.value, e.value, e.lo, e.hi
    )
}

/// A worst value as a table cell: the value, where below it.
fn worst_cell(w: &crate::experiment::benchmark::results::Worst, digits: usize) -> String {
    let shown = match w.value {
        Some(v) => format!("{v:.digits$}"),
        None => "∞".into(),
    };
    format!(
        "<td data-v=\"{}\">{shown}<span class=\"at\">{}</span></td>",
        w.value.unwrap_or(f64::MAX),
        esc(&w.at)
    )
}

/// A margin as a table cell: the median, the smallest where the entry works as it is below it,
/// everything in the tooltip.
fn margin_cell(
    m: &Option<crate::experiment::benchmark::results::MarginSummary>,
    delay: bool,
) -> String {
    let Some(x) = m else {
        return "<td data-v=\"-1\">—</td>".into();
    };
    let show = |v: f64| {
        if delay {
            format!("{} ms", sig3(1e3 * v))
        } else {
            format!("{}×", sig3(v))
        }
    };
    let min = x
        .min
        .as_ref()
        .map(|w| format!("min {} ({})", show(w.value.unwrap_or(0.0)), w.at))
        .unwrap_or_else(|| "works as is nowhere".into());
    format!(
        "<td data-v=\"{}\" title=\"{}\">{}<span class=\"at\">{}</span></td>",
        x.median.unwrap_or(-1.0),
        esc(&margin(m, delay)),
        x.median.map(show).unwrap_or_else(|| "—".into()),
        esc(&min)
    )
}

/// One row of the sortable table, each cell with the value it sorts by.
fn table_row(r: &BoardRow, k: usize) -> String {
    format!(
        "<tr><td data-v=\"{0}\">{0}</td><td data-v=\"{1}\"><span class=\"swatch\" style=\"background:{2}\"></span>{1}</td>{3}{4}{5}{6}<td data-v=\"{7}\">{8}/{9}</td>{10}{11}{12}{13}</tr>",
        r.rank,
        esc(&r.entry),
        colour(k),
        est_cell(&r.primary),
        est_cell(&r.aggregates.iqm),
        est_cell(&r.aggregates.median),
        est_cell(&r.p_improvement_over_ct),
        r.converged[0] as f64 / r.converged[1].max(1) as f64,
        r.converged[0],
        r.converged[1],
        worst_cell(&r.worst_regret, 1),
        worst_cell(&r.worst_ratio_to_ct, 3),
        margin_cell(&r.step_margin, false),
        margin_cell(&r.delay_margin, true),
    )
}

/// The script that sorts the table by a clicked header (the one script of the page).
const SORT_JS: &str = r#"
document.querySelectorAll('#board th').forEach(function (th, col) {
  th.addEventListener('click', function () {
    var body = document.querySelector('#board tbody');
    var rows = Array.prototype.slice.call(body.rows);
    var up = th.getAttribute('data-up') !== '1';
    th.setAttribute('data-up', up ? '1' : '0');
    rows.sort(function (a, b) {
      var x = a.cells[col].getAttribute('data-v'), y = b.cells[col].getAttribute('data-v');
      var nx = parseFloat(x), ny = parseFloat(y);
      var c = (isNaN(nx) || isNaN(ny)) ? x.localeCompare(y) : nx - ny;
      return up ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
document.body.setAttribute('data-ready', '1');
"#;

const CSS: &str = "body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1440px;color:#222;padding:0 16px}\
h1{font-size:22px}.scroll{overflow-x:auto}#board td{max-width:260px}#board .at{display:block;color:#666;font-size:11px}h2{font-size:17px;margin-top:28px}table{border-collapse:collapse;font-size:12px}\
#board th{cursor:pointer;background:#f0f0f0}#board td,#board th{border:1px solid #ddd;padding:3px 6px;text-align:left;vertical-align:top}\
.swatch{display:inline-block;width:10px;height:10px;margin-right:5px;border-radius:2px}\
.matrix td{width:34px;text-align:center;border:1px solid #fff;font-size:11px}.matrix th{font-weight:normal;text-align:right;padding-right:6px;font-size:11px}\
.matrix th.col{height:120px;vertical-align:bottom;text-align:left}.matrix th.col span{writing-mode:vertical-rl;transform:rotate(180deg)}\
svg{display:block;margin:8px 0;max-width:100%;height:auto}.grid{stroke:#e4e4e4}.tick{font-size:10px;fill:#555}.label{font-size:12px;fill:#222}\
.name{font-size:11px;fill:#222}.band{opacity:.15;stroke:none}.profile{fill:none;stroke-width:2}.ci{opacity:.75}.meta{color:#555;font-size:12px}\
code{background:#f4f4f4;padding:0 3px}";

/// The page.
pub fn page(res: &Results) -> String {
    let m = &res.meta;
    let index = |name: &str| {
        m.entries
            .iter()
            .position(|e| e.name == name)
            .expect("every board row is an entry")
    };
    let order: Vec<usize> = res.board.iter().map(|r| index(&r.entry)).collect();
    let mut s = format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width,initial-scale=1\"><title>{0} leaderboard</title><style>{CSS}</style></head><body>\n<h1>{0} leaderboard{1}</h1>\n",
        esc(&m.protocol),
        if m.quick { " (quick subset)" } else { "" }
    );
    let _ = writeln!(
        s,
        "<p class=\"meta\">Protocol <code>{}</code> v{}, hash <code>{}</code>. Build: {}. {} scenarios × {} seeds {:?}; margins on seeds {:?}. Score per run: s = max(0, 1 − log₁₀R / {}), R the floor-regret against the fixed reference set (ε = max({:e} m, {} · e_ct)); 0 for a diverged run. Ranked by the {} of s; intervals are stratified-bootstrap {}% ({} resamples).</p>",
        esc(&m.protocol),
        m.version,
        esc(&m.hash),
        esc(&m.build.to_string()),
        m.scenarios.len(),
        m.seeds.len(),
        m.seeds,
        m.margin_seeds,
        m.score.span_decades,
        m.score.floor_m,
        m.score.floor_ct_fraction,
        super::leaderboard::aggregate_name(m.score.primary),
        (100.0 * m.score.confidence).round(),
        m.score.bootstrap_samples
    );
    s += "<h2>Leaderboard</h2>\n<p class=\"meta\">Click a column to sort by it. Margins: the median over scenarios of the largest working step factor (× on the effective step) and extra delay; hover for the smallest and where.</p>\n<div class=\"scroll\"><table id=\"board\"><thead><tr><th>rank</th><th>entry</th><th>score: mean [95% CI]</th><th>IQM</th><th>median</th><th>P(&gt; ct)</th><th>converged</th><th>worst regret</th><th>worst ratio to ct</th><th>step margin</th><th>delay margin</th></tr></thead><tbody>\n";
    for (k, r) in res.board.iter().enumerate() {
        s += &table_row(r, k);
        s.push('\n');
    }
    s += "</tbody></table></div>\n";
    s += "<h2>Aggregate scores, with 95% intervals</h2>\n";
    s += &aggregates_svg(res);
    s += "\n<h2>Performance profiles</h2>\n<p class=\"meta\">The fraction of an entry's runs (scenarios × seeds) whose score exceeds τ; bands are 95% intervals. A curve that stays high to the right is accurate on most scenarios; where it starts below 1 at τ = 0, that share of runs diverged or ended 1000× worse than the best known.</p>\n";
    s += &profiles_svg(res, &order);
    s += "\n<h2>Margins</h2>\n";
    s += &margins_svg(res);
    s += "\n<h2>Median score by scenario</h2>\n";
    s += &heatmap_svg(res, &order);
    s += "\n<h2>Probability of improvement</h2>\n<p class=\"meta\">P(row &gt; column): the chance that a run of the row's entry scores above a run of the column's on the same scenario, averaged over scenarios.</p>\n";
    s += &improvement_table(res, &order);
    s += "\n<h2>Entries</h2>\n<ul>";
    for e in &m.entries {
        let _ = write!(
            s,
            "<li><code>{}</code>: {} ({}){}</li>",
            esc(&e.name),
            esc(&e.description),
            esc(&e.source),
            if e.overrides.is_empty() {
                String::new()
            } else {
                format!("; settings <code>{}</code>", esc(&e.overrides.join(", ")))
            }
        );
    }
    s += "</ul>\n<script>";
    s += SORT_JS;
    s += "</script>\n</body></html>\n";
    s
}
