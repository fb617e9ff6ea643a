//! `index.html`: one self-contained page (inline CSS, images as files beside it) that opens
//! in any browser without a server.

use super::metrics::{HEAT_HI, HEAT_LO, Verdict};
use super::summary::Report;
use std::fmt::Write as _;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("&ndash;".into(), f)
}

const CSS: &str = "body{font:14px/1.45 system-ui,sans-serif;margin:2em auto;max-width:1200px;color:#222;padding:0 1em}
h1{margin-bottom:.2em}table{border-collapse:collapse;width:100%;margin:1em 0}
th,td{border-bottom:1px solid #ddd;padding:4px 8px;text-align:right}th:first-child,td:first-child,td.l{text-align:left}
th{background:#f4f4f4}.bad{color:#b00020;font-weight:600}.good{color:#1b7f3b}
.warn{background:#fff3e0;border-left:4px solid #ef6c00;padding:.5em 1em;margin:.5em 0}
.shot{margin:1.5em 0}.frames{display:flex;flex-wrap:wrap;gap:12px}
figure{margin:0}figure img{display:block;image-rendering:pixelated;width:240px;border:1px solid #ccc}
figcaption{font-size:12px;color:#555}.legend{font-size:12px;color:#555}
.summary{display:flex;gap:2em;flex-wrap:wrap}.summary div{background:#f7f7f7;padding:.6em 1em;border-radius:6px}
.summary b{display:block;font-size:20px}";

/// Labels `1e{t}` under a log axis for each whole t from `lo` to `hi`, at `x(t)`.
fn decade_ticks(s: &mut String, lo: f64, hi: f64, x: impl Fn(f64) -> f64, y: f64) {
    let mut t = lo;
    while t <= hi {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{y}\" font-size=\"11\" text-anchor=\"middle\">1e{t}</text>",
            x(t)
        );
        t += 1.0;
    }
}

/// The cost-against-error plot: savings (y) against the upper end of the Facade's bias
/// interval (x, log scale), coloured by verdict.
fn plot(r: &Report) -> String {
    let (w, h, m) = (560.0, 300.0, 50.0);
    let pts: Vec<(&str, f64, f64, Verdict)> = r
        .shots
        .iter()
        .filter_map(|s| {
            Some((
                s.name.as_str(),
                s.metrics.bias_relmse_ci95?[1].max(1e-8).log10(),
                s.metrics.savings_percent?,
                s.metrics.verdict?,
            ))
        })
        .collect();
    let (xlo, xhi) = (
        -8.0f64.max(pts.iter().map(|p| p.1).fold(0.0, f64::min).floor() - 0.5),
        pts.iter().map(|p| p.1).fold(-1.0, f64::max).ceil() + 0.5,
    );
    let (ylo, yhi) = (
        pts.iter().map(|p| p.2).fold(0.0, f64::min).min(0.0) - 5.0,
        100.0,
    );
    let x = |v: f64| m + (v - xlo) / (xhi - xlo) * (w - 2.0 * m);
    let y = |v: f64| h - m + (ylo - v) / (yhi - ylo) * (h - 2.0 * m);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"savings against Facade error per shot\">"
    );
    let _ = write!(
        s,
        "<rect x=\"{m}\" y=\"{m}\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#bbb\"/>",
        w - 2.0 * m,
        h - 2.0 * m
    );
    let _ = write!(
        s,
        "<line x1=\"{m}\" x2=\"{}\" y1=\"{}\" y2=\"{}\" stroke=\"#999\" stroke-dasharray=\"4 3\"/>",
        w - m,
        y(0.0),
        y(0.0)
    );
    decade_ticks(&mut s, xlo.ceil(), xhi, x, h - m + 16.0);
    for v in [0.0, 25.0, 50.0, 75.0, 100.0] {
        if v >= ylo {
            let _ = write!(
                s,
                "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">{v}%</text>",
                m - 6.0,
                y(v) + 4.0
            );
        }
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">Facade bias, upper end of 95% (relMSE, log scale)</text>",
        w / 2.0,
        h - 12.0
    );
    let _ = write!(
        s,
        "<text x=\"14\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\" transform=\"rotate(-90 14 {})\">savings</text>",
        h / 2.0,
        h / 2.0
    );
    for (name, bx, sy, v) in &pts {
        let c = match v {
            Verdict::Within => "#1b7f3b",
            Verdict::Over => "#b00020",
            Verdict::Inconclusive => "#ef6c00",
        };
        let _ = write!(
            s,
            "<circle cx=\"{}\" cy=\"{}\" r=\"5\" fill=\"{c}\"/><text x=\"{}\" y=\"{}\" font-size=\"11\">{}</text>",
            x(*bx),
            y(*sy),
            x(*bx) + 7.0,
            y(*sy) - 6.0,
            esc(name)
        );
    }
    s + "</svg>"
}

/// A shot's sweep: cost per frame (x) against error (y), both log scale; the Pareto
/// front joined and coloured, dominated points grey.
fn front(shot: &str, points: &[&super::summary::SweepRow]) -> String {
    let (w, h, m) = (560.0, 320.0, 56.0);
    let pts: Vec<(f64, f64, bool, String)> = points
        .iter()
        .filter_map(|p| {
            Some((
                p.cost_core_s.max(1e-9).log10(),
                p.error_relmse_hi?.max(1e-12).log10(),
                p.pareto,
                format!(
                    "res {} spp {} {} {} / {} spp: {:.3} core-s, error {:.2e}",
                    p.settings.capture.resolution,
                    p.settings.capture.spp,
                    p.settings.mesh.mode,
                    p.settings.mesh.discontinuity,
                    p.render_spp,
                    p.cost_core_s,
                    p.error_relmse_hi?
                ),
            ))
        })
        .collect();
    if pts.is_empty() {
        return String::new();
    }
    let lo = |f: fn(&(f64, f64, bool, String)) -> f64| {
        pts.iter().map(f).fold(f64::INFINITY, f64::min).floor()
    };
    let hi = |f: fn(&(f64, f64, bool, String)) -> f64| {
        pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max).ceil()
    };
    let (xlo, xhi) = (lo(|p| p.0), hi(|p| p.0).max(lo(|p| p.0) + 1.0));
    let (ylo, yhi) = (lo(|p| p.1), hi(|p| p.1).max(lo(|p| p.1) + 1.0));
    let x = |v: f64| m + (v - xlo) / (xhi - xlo) * (w - 2.0 * m);
    let y = |v: f64| h - m - (v - ylo) / (yhi - ylo) * (h - 2.0 * m);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"front\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"{} sweep: cost against error\"><rect x=\"{m}\" y=\"{m}\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#bbb\"/>",
        esc(shot),
        w - 2.0 * m,
        h - 2.0 * m
    );
    decade_ticks(&mut s, xlo, xhi, x, h - m + 16.0);
    let mut t = ylo;
    while t <= yhi {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">1e{t}</text>",
            m - 6.0,
            y(t) + 4.0
        );
        t += 1.0;
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">core-s per production frame (log)</text><text x=\"14\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\" transform=\"rotate(-90 14 {})\">error, upper bound (relMSE, log)</text>",
        w / 2.0,
        h - 14.0,
        h / 2.0,
        h / 2.0
    );
    let mut front: Vec<&(f64, f64, bool, String)> = pts.iter().filter(|p| p.2).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    let line: Vec<String> = front
        .iter()
        .map(|p| format!("{:.1},{:.1}", x(p.0), y(p.1)))
        .collect();
    let _ = write!(
        s,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#1b7f3b\" stroke-width=\"1.5\"/>",
        line.join(" ")
    );
    for (px, py, on, label) in &pts {
        let (c, r) = if *on {
            ("#1b7f3b", 5.0)
        } else {
            ("#b0b0b0", 3.5)
        };
        let _ = write!(
            s,
            "<circle class=\"{}\" cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r}\" fill=\"{c}\"><title>{}</title></circle>",
            if *on { "pareto" } else { "dominated" },
            x(*px),
            y(*py),
            esc(label)
        );
    }
    s + "</svg>"
}

fn legend() -> String {
    let mut stops = String::new();
    for k in 0..=8 {
        let t = k as f32 / 8.0;
        let [r, g, b] = super::images::ramp(t);
        let _ = write!(
            stops,
            "<stop offset=\"{t}\" stop-color=\"rgb({r},{g},{b})\"/>"
        );
    }
    format!(
        "<div class=\"legend\">Heatmap: per-pixel (x - y)<sup>2</sup> / (y<sup>2</sup> + 0.01), Facade x against full set y, log scale; grey: not compared.<br><svg width=\"300\" height=\"30\"><defs><linearGradient id=\"ramp\">{stops}</linearGradient></defs><rect width=\"300\" height=\"12\" fill=\"url(#ramp)\"/><text x=\"0\" y=\"26\" font-size=\"11\">1e{HEAT_LO}</text><text x=\"300\" y=\"26\" font-size=\"11\" text-anchor=\"end\">1e{HEAT_HI}</text></svg></div>"
    )
}

/// `pictures[i]`: per validated frame of shot i, the (reference, Facade, heatmap) files.
pub(crate) fn page(r: &Report, pictures: &[Vec<(i64, [String; 3])>]) -> String {
    let t = &r.totals;
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} - facade report</title><style>{CSS}</style></head>\n<body data-images=\"pending\">\n",
        esc(&r.sequence)
    );
    let _ = writeln!(
        s,
        "<h1>{}</h1><p>Cost of each shot with the full set and with its Facade, and the error the Facade costs.</p>",
        esc(&r.sequence)
    );
    let _ = writeln!(
        s,
        "<div class=\"summary\"><div>full set<b>{:.1} core-s</b></div><div>with Facades<b>{:.1} core-s</b></div><div>saved<b>{:.1}% ({:.3} core-h{})</b></div><div>worst bias<b>{}</b></div></div>",
        t.projected_cost_full_core_s,
        t.projected_cost_with_facades_core_s,
        t.savings_percent,
        t.savings_core_hours,
        t.savings_price.map_or(String::new(), |p| format!(
            ", {p:.2} at {:.2}/core-h",
            t.price_per_core_hour.unwrap_or(0.0)
        )),
        opt(t.worst_bias_relmse_hi, |v| format!("&le; {v:.2e}"))
    );
    if !t.shots_without_savings.is_empty() {
        let _ = writeln!(
            s,
            "<p class=\"warn\">The Facade does not pay off for: <b>{}</b>.</p>",
            esc(&t.shots_without_savings.join(", "))
        );
    }
    if !t.shots_over_budget.is_empty() {
        let _ = writeln!(
            s,
            "<p class=\"warn\">Over the error budget: <b>{}</b>.</p>",
            esc(&t.shots_over_budget.join(", "))
        );
    }
    if !t.shots_inconclusive.is_empty() {
        let _ = writeln!(
            s,
            "<p class=\"warn\">Inconclusive: <b>{}</b> (the reason is under the table).</p>",
            esc(&t.shots_inconclusive.join(", "))
        );
    }
    let _ = writeln!(
        s,
        "<h2>Shots</h2><table id=\"shots\"><thead><tr><th>shot</th><th>Facade</th><th>mode</th><th>frames</th><th>production</th><th>core-s/frame full</th><th>core-s/frame Facade</th><th>projected full</th><th>projected Facade</th><th>savings</th><th>equal-error speedup</th><th>bias (95%)</th><th>noise</th><th>FLIP</th><th>verdict</th></tr></thead><tbody>"
    );
    for sh in &r.shots {
        let m = &sh.metrics;
        let budget = match m.verdict {
            Some(Verdict::Within) => {
                format!("<span class=\"good\">within {:.0e}</span>", m.error_budget)
            }
            Some(Verdict::Over) => {
                format!("<span class=\"bad\">over {:.0e}</span>", m.error_budget)
            }
            Some(Verdict::Inconclusive) => {
                format!(
                    "<span class=\"bad\">inconclusive</span> ({:.0e})",
                    m.error_budget
                )
            }
            None => "&ndash;".into(),
        };
        let savings = opt(m.savings_percent, |v| {
            if v <= 0.0 {
                format!("<span class=\"bad\">{v:.1}% (does not pay off)</span>")
            } else {
                format!("{v:.1}%")
            }
        });
        let [
            production,
            full,
            facade,
            projected_full,
            projected_facade,
            speedup,
            bias,
            noise,
            flip,
        ] = super::summary::shot_figures(m, "&ndash;");
        let _ = writeln!(
            s,
            "<tr class=\"shot\"><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{:?}</td><td>{}</td><td>{production}</td><td>{full}</td><td>{facade}</td><td>{projected_full}</td><td>{projected_facade}</td><td>{savings}</td><td>{speedup}</td><td>{}</td><td>{noise}</td><td>{flip}</td><td>{budget}</td></tr>",
            esc(&sh.name),
            esc(sh.facade.as_deref().unwrap_or("none")),
            m.mode,
            m.frames,
            esc(&bias),
        );
    }
    let _ = writeln!(s, "</tbody></table><ul class=\"legend\">");
    for sh in &r.shots {
        if let Some(why) = &sh.metrics.verdict_reason {
            let _ = writeln!(s, "<li><b>{}</b>: {}</li>", esc(&sh.name), esc(why));
        }
        if let Some(note) = &sh.metrics.equal_error_note {
            let _ = writeln!(
                s,
                "<li><b>{}</b> equal-error speedup: {}</li>",
                esc(&sh.name),
                esc(note)
            );
        }
    }
    let _ = writeln!(s, "</ul>");
    let _ = writeln!(s, "<h2>Cost against error</h2>{}", plot(r));
    if !r.sweep.is_empty() {
        let _ = writeln!(
            s,
            "<h2>Sweep</h2><p class=\"legend\">Each point: a Facade's settings and a production spp. x: cost per production frame plus the build amortised over the frames it serves; y: the error a production frame has at worst (the bias's upper end plus the Facade render's noise at that spp). Green: the Pareto front (no point is both cheaper and more accurate); grey: dominated. Hover a point for its settings; every point is in <code>sweep.csv</code>.</p>"
        );
        for sh in &r.shots {
            let points: Vec<&super::summary::SweepRow> =
                r.sweep.iter().filter(|p| p.shot == sh.name).collect();
            if !points.is_empty() {
                let _ = writeln!(s, "<h3>{}</h3>{}", esc(&sh.name), front(&sh.name, &points));
            }
        }
    }
    let _ = writeln!(s, "<h2>Frames</h2>{}", legend());
    for (sh, frames) in r.shots.iter().zip(pictures) {
        let _ = writeln!(
            s,
            "<div class=\"shot\"><h3>{}</h3><div class=\"frames\">",
            esc(&sh.name)
        );
        for (frame, names) in frames {
            for (name, what) in names.iter().zip([
                "full set (converged on the measured pixels, the rest at the first round's spp)",
                "Facade",
                "difference",
            ]) {
                if !name.is_empty() {
                    let _ = writeln!(
                        s,
                        "<figure><img src=\"{}\" alt=\"{} frame {frame} {what}\"><figcaption>frame {frame}: {what}</figcaption></figure>",
                        esc(name),
                        esc(&sh.name)
                    );
                }
            }
        }
        let _ = writeln!(s, "</div></div>");
    }
    let _ = writeln!(
        s,
        "<h2>Facades</h2><table><thead><tr><th>Facade</th><th>capture point</th><th>build core-s</th><th>serves</th><th>why</th></tr></thead><tbody>"
    );
    for f in &r.facades {
        let _ = writeln!(
            s,
            "<tr><td>{}{}</td><td>({:.3}, {:.3}, {:.3})</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            esc(&f.name),
            if f.auto { " (auto)" } else { "" },
            f.at[0],
            f.at[1],
            f.at[2],
            opt(f.build_cost_core_s, |v| format!("{v:.1}")),
            esc(&f.shots.join(", ")),
            f.reasons
                .iter()
                .map(|r| esc(r))
                .collect::<Vec<_>>()
                .join("<br>")
        );
    }
    let _ = writeln!(s, "</tbody></table>");
    for n in &r.notes {
        let _ = writeln!(s, "<p class=\"legend\">{}</p>", esc(n));
    }
    // Lets a headless browser (and the tests) tell whether every picture loaded.
    s += "<script>window.addEventListener('load',function(){var b=0;document.querySelectorAll('img').forEach(function(i){if(!i.complete||i.naturalWidth===0)b++;});document.body.dataset.images=b?('broken:'+b):'ok';});</script>\n</body></html>\n";
    s
}
