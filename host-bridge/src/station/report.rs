//! The debrief report: one printable HTML page, plots as inline SVG (no script, no assets).

use super::{Record, Sample, StationConfig};
use crate::wbv::{ACTION_VALUE, LIMIT_VALUE};
use std::fmt::Write as _;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// One line of a plot: label, colour, the value of a sample.
type Series<'a> = (&'a str, &'a str, fn(&Sample) -> f64);

/// One plot of `series` against time.
fn plot(title: &str, unit: &str, h: &[Sample], series: &[Series]) -> String {
    let (w, ht, pad) = (720.0, 160.0, 40.0);
    let mut out =
        format!("<h3>{}</h3><svg width=\"{w}\" height=\"{ht}\" viewBox=\"0 0 {w} {ht}\">", esc(title));
    let (Some(first), Some(last)) = (h.first(), h.last()) else {
        out.push_str("<text x=\"10\" y=\"20\">no data</text></svg>");
        return out;
    };
    let (t0, t1) = (first.t, last.t.max(first.t + 1e-3));
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in h {
        for (_, _, f) in series {
            let v = f(s);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let x = |t: f64| pad + (t - t0) / (t1 - t0) * (w - pad - 10.0);
    let y = |v: f64| ht - 20.0 - (v - lo) / (hi - lo) * (ht - 30.0);
    let _ = write!(
        out,
        "<rect x=\"{pad}\" y=\"10\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>\
         <text x=\"2\" y=\"16\" font-size=\"10\">{hi:.3}</text><text x=\"2\" y=\"{}\" font-size=\"10\">{lo:.3}</text>\
         <text x=\"{pad}\" y=\"{}\" font-size=\"10\">{t0:.0} s</text><text x=\"{}\" y=\"{}\" font-size=\"10\">{t1:.0} s  [{}]</text>",
        w - pad - 10.0,
        ht - 30.0,
        ht - 20.0,
        ht - 5.0,
        w - 120.0,
        ht - 5.0,
        esc(unit)
    );
    // At most ~1500 points per line: enough for print, small enough for the page.
    let step = (h.len() / 1500).max(1);
    for (k, (name, colour, f)) in series.iter().enumerate() {
        let mut pts = String::new();
        for s in h.iter().step_by(step) {
            let v = f(s);
            if v.is_finite() {
                let _ = write!(pts, "{:.1},{:.1} ", x(s.t), y(v));
            }
        }
        let _ = write!(
            out,
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1\" points=\"{pts}\"/>\
             <text x=\"{}\" y=\"24\" font-size=\"11\" fill=\"{colour}\">{}</text>",
            pad + 8.0 + 80.0 * k as f64,
            esc(name)
        );
    }
    out.push_str("</svg>");
    out
}

pub(crate) fn html(cfg: &StationConfig, r: &Record) -> String {
    let h: Vec<Sample> = r.history.iter().copied().collect();
    let mut o = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Debrief</title><style>\
         body{font-family:sans-serif;margin:2em;max-width:60em}table{border-collapse:collapse}\
         td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}.over{color:#b00;font-weight:bold}\
         @media print{a{display:none}}</style></head><body>",
    );
    let _ = write!(o, "<h1>Debrief: cab {}</h1><p>{}</p>", esc(&cfg.cab), esc(&cfg.title));
    let dur = match (h.first(), h.last()) {
        (Some(a), Some(b)) => b.t - a.t,
        _ => 0.0,
    };
    let _ = write!(
        o,
        "<p>Run: {dur:.1} s, {} states received. <a href=\"/\">back to the station</a></p>",
        r.states
    );

    o.push_str("<h2>Moves</h2>");
    if r.scores.is_empty() {
        o.push_str("<p>No move scored.</p>");
    } else {
        o.push_str(
            "<table><tr><th>#</th><th>move</th><th>t [s]</th><th>cycle [s]</th><th>max swing [rad]</th>\
             <th>residual [rad]</th><th>landing [m/s]</th><th>align [mm]</th><th>attempts</th><th>collisions</th></tr>",
        );
        for s in &r.scores {
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.3}</td><td>{:.4}</td>\
                 <td{}>{:.2}</td><td>{:.1}</td><td>{}</td><td>{}</td></tr>",
                s.n,
                s.mv,
                s.t,
                s.cycle_time,
                s.max_swing,
                s.residual_swing,
                if s.hard_landing { " class=\"over\"" } else { "" },
                s.landing_speed,
                s.align_error * 1e3,
                s.attempts,
                s.collisions
            );
        }
        o.push_str("</table>");
    }

    o.push_str("<h2>Faults and alarms met</h2>");
    if r.events.is_empty() && r.injected.is_empty() {
        o.push_str("<p>None.</p>");
    } else {
        o.push_str("<table><tr><th>t [s]</th><th>what</th><th>name</th></tr>");
        for (t, what) in &r.injected {
            let _ = write!(o, "<tr><td>{t:.1}</td><td>injected</td><td>{}</td></tr>", esc(what));
        }
        for (t, kind, name) in &r.events {
            let _ = write!(o, "<tr><td>{t:.1}</td><td>{kind}</td><td>{name}</td></tr>");
        }
        o.push_str("</table>");
    }

    o.push_str("<h2>Whole-body vibration (ISO 2631-1, Wk, vertical, seat)</h2>");
    match &r.last {
        Some(s) => {
            let w = s.extras.wbv;
            let cls = if w.a8 >= ACTION_VALUE { " class=\"over\"" } else { "" };
            let _ = write!(
                o,
                "<table><tr><th>exposure</th><td>{:.1} s</td></tr><tr><th>a<sub>w</sub> r.m.s.</th><td>{:.4} m/s²</td></tr>\
                 <tr><th>VDV</th><td>{:.4} m/s<sup>1.75</sup></td></tr><tr><th>crest factor</th><td>{:.1}</td></tr>\
                 <tr><th>A(8), this run as the day</th><td{cls}>{:.4} m/s² = {:.1} % of the action value {ACTION_VALUE} m/s²</td></tr></table>\
                 <p>EU Directive 2002/44/EC: daily exposure action value {ACTION_VALUE} m/s², limit value {LIMIT_VALUE} m/s² A(8). \
                 {}</p>",
                w.t,
                w.rms,
                w.vdv,
                w.crest,
                w.a8,
                100.0 * w.of_action_value,
                if w.a8 >= ACTION_VALUE { "Above the action value." } else { "Below the action value." }
            );
        }
        None => o.push_str("<p>No state received.</p>"),
    }

    o.push_str("<h2>Plots</h2>");
    o.push_str(&plot(
        "Swing",
        "rad",
        &h,
        &[("phi", "#c33", |s| f64::from(s.phi)), ("theta", "#36c", |s| f64::from(s.theta))],
    ));
    o.push_str(&plot("Rope tension", "kN", &h, &[("tension", "#383", |s| f64::from(s.tension) * 1e-3)]));
    o.push_str(&plot(
        "Seat cylinder stroke",
        "mm",
        &h,
        &[("cyl_pos", "#a50", |s| f64::from(s.cyl_pos) * 1e3)],
    ));
    o.push_str(&plot("Cue acceleration", "m/s²", &h, &[("cue_acc", "#639", |s| f64::from(s.cue_acc))]));
    o.push_str("</body></html>");
    o
}
