//! The debrief report of one run: one printable HTML page, its plots as inline SVG with the
//! run's events marked (no script; the style sheet is `report.css`).

use super::history::{Event, RunRecord, Sample};
use crate::wbv::{ACTION_VALUE, LIMIT_VALUE};
use std::fmt::Write as _;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// One line of a plot: label, colour, the value of a sample.
type Series<'a> = (&'a str, &'a str, fn(&Sample) -> f64);

/// Events marked on the plots: all but mode changes, each by its number in the table.
fn marked(e: &Event) -> bool {
    e.kind != "mode"
}

/// A plot's frame: the SVG's height, the plotting area's place, and the time and value
/// ranges it spans.
struct Frame {
    ht: f64,
    left: f64,
    top: f64,
    pw: f64,
    ph: f64,
    t0: f64,
    t1: f64,
    lo: f64,
    hi: f64,
}

impl Frame {
    fn x(&self, t: f64) -> f64 {
        self.left + (t - self.t0) / (self.t1 - self.t0) * self.pw
    }

    fn y(&self, v: f64) -> f64 {
        self.top + self.ph - (v - self.lo) / (self.hi - self.lo) * self.ph
    }

    /// The area's outline and the axes' labels.
    fn axes(&self, out: &mut String, unit: &str) {
        let Frame { left, top, pw, ph, t0, t1, lo, hi, .. } = *self;
        let _ = write!(
            out,
            "<rect x=\"{left}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#999\"/>\
             <text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"end\">{hi:.3}</text>\
             <text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"end\">{lo:.3}</text>\
             <text x=\"2\" y=\"{}\" font-size=\"10\">[{}]</text>\
             <text x=\"{left}\" y=\"{}\" font-size=\"10\">{t0:.0}</text>\
             <text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"end\">{t1:.0}</text>\
             <text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"middle\">t [s]</text>",
            left - 4.0,
            top + 8.0,
            left - 4.0,
            top + ph,
            top + ph / 2.0,
            esc(unit),
            top + ph + 12.0,
            left + pw,
            top + ph + 12.0,
            left + pw / 2.0,
            top + ph + 24.0,
        );
    }

    /// A dashed line at each marked event in the time range, numbered as in the table.
    fn marks(&self, out: &mut String, events: &[Event]) {
        let (top, ph) = (self.top, self.ph);
        for (k, e) in events.iter().enumerate() {
            if !marked(e) || e.t < self.t0 || e.t > self.t1 {
                continue;
            }
            let colour =
                if e.kind.starts_with("fault") || e.kind.starts_with("alarm") { "#c33" } else { "#36c" };
            let _ = write!(
                out,
                "<line x1=\"{0:.1}\" y1=\"{top}\" x2=\"{0:.1}\" y2=\"{1}\" stroke=\"{colour}\" stroke-dasharray=\"2,2\" \
                 stroke-width=\"0.8\"><title>{2} {3:.1} s {4}: {5}</title></line>\
                 <text x=\"{6:.1}\" y=\"{7}\" font-size=\"8\" fill=\"{colour}\">{2}</text>",
                self.x(e.t),
                top + ph,
                k + 1,
                e.t,
                e.kind,
                esc(&e.what),
                self.x(e.t) + 1.5,
                top + 8.0 + 9.0 * (k % 3) as f64,
            );
        }
    }

    /// One polyline per series, with its label below the area.
    fn lines(&self, out: &mut String, h: &[Sample], series: &[Series]) {
        // At most ~1500 points per line: enough for print, small enough for the page.
        let step = (h.len() / 1500).max(1);
        for (k, (name, colour, f)) in series.iter().enumerate() {
            let mut pts = String::new();
            for s in h.iter().step_by(step) {
                let v = f(s);
                if v.is_finite() {
                    let _ = write!(pts, "{:.1},{:.1} ", self.x(s.t), self.y(v));
                }
            }
            let _ = write!(
                out,
                "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1\" points=\"{pts}\"/>\
                 <text x=\"{}\" y=\"{}\" font-size=\"11\" fill=\"{colour}\">{}</text>",
                self.left + 8.0 + 80.0 * k as f64,
                self.ht - 4.0,
                esc(name)
            );
        }
    }
}

/// The finite values' range over every series (a unit span around a flat line; 0–1 when
/// none is finite).
fn value_range(h: &[Sample], series: &[Series]) -> (f64, f64) {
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
    (lo, hi)
}

/// One plot of `series` against time, `unit` on its value axis, `events` (numbered from 1
/// in the table) marked at their times.
fn plot(title: &str, unit: &str, h: &[Sample], series: &[Series], events: &[Event]) -> String {
    let (w, ht, left, right) = (720.0, 170.0, 56.0, 12.0);
    let (top, bottom) = (14.0, 30.0);
    let mut out = format!(
        "<h3>{}</h3><svg width=\"{w}\" height=\"{ht}\" viewBox=\"0 0 {w} {ht}\" role=\"img\" aria-label=\"{}\">",
        esc(title),
        esc(title)
    );
    let (Some(first), Some(last)) = (h.first(), h.last()) else {
        out.push_str("<text x=\"10\" y=\"20\">no data</text></svg>");
        return out;
    };
    let (lo, hi) = value_range(h, series);
    let f = Frame {
        ht,
        left,
        top,
        pw: w - left - right,
        ph: ht - top - bottom,
        t0: first.t,
        t1: last.t.max(first.t + 1e-3),
        lo,
        hi,
    };
    f.axes(&mut out, unit);
    f.marks(&mut out, events);
    f.lines(&mut out, h, series);
    out.push_str("</svg>");
    out
}

/// The report of `r`; `runs` the runs kept (number, title), `current` the running one.
pub(crate) fn html(cab: &str, r: &RunRecord, runs: &[(u32, String)], current: u32) -> String {
    let h: Vec<Sample> = r.samples.iter().copied().collect();
    let events = r.events();
    let mut o = String::from(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>Debrief</title>\
         <link rel=\"stylesheet\" href=\"report.css\"></head><body>",
    );
    title(&mut o, cab, r, runs, current, &h);
    moves(&mut o, r);
    events_table(&mut o, r, &events);
    vibration(&mut o, r);
    plots(&mut o, &h, &events);
    o.push_str("</body></html>");
    o
}

/// The title, what was plotted and received, and the runs kept.
fn title(o: &mut String, cab: &str, r: &RunRecord, runs: &[(u32, String)], current: u32, h: &[Sample]) {
    let _ = write!(
        o,
        "<h1>Debrief: cab {}, run {}</h1><p>{}{}</p>",
        esc(cab),
        r.n,
        esc(&r.title),
        if r.n == current { " (running)" } else { "" }
    );
    let dur = match (h.first(), h.last()) {
        (Some(a), Some(b)) => b.t - a.t,
        _ => 0.0,
    };
    let _ = write!(
        o,
        "<p>Run: {dur:.1} s plotted{}, {} states received. <a href=\"./\">back to the station</a></p>",
        if r.samples_dropped > 0 { " (the last hour)" } else { "" },
        r.states
    );
    if runs.len() > 1 {
        o.push_str("<nav aria-label=\"runs\"><p>Runs kept:");
        for (n, title) in runs {
            if *n == r.n {
                let _ = write!(o, " <b>{n} {}</b>", esc(title));
            } else {
                let _ = write!(o, " <a href=\"report?run={n}\">{n} {}</a>", esc(title));
            }
        }
        o.push_str("</p></nav>");
    }
}

/// The assessment and the moves' scores.
fn moves(o: &mut String, r: &RunRecord) {
    o.push_str("<h2>Moves</h2>");
    if let Some(c) = &r.criteria {
        // The run graded as a stored session is: every move, and a move per target.
        let moves: Vec<protocol::MoveScore> = r.scores.iter().map(|s| s.score()).collect();
        let v = crate::records::Verdict::of(c, &moves, r.expected_moves, None);
        let cls = if v.pass { "" } else { " class=\"over\"" };
        let _ = write!(o, "<p{cls}>Assessment: {}</p>", esc(&v.line()));
    }
    if r.scores.is_empty() {
        o.push_str("<p>No move scored.</p>");
    } else {
        o.push_str(
            "<table><tr><th>#</th><th>move</th><th>t [s]</th><th>cycle [s]</th><th>max swing [rad]</th>\
             <th>residual [rad]</th><th>landing [m/s]</th><th>align [mm]</th><th>attempts</th><th>collisions</th>\
             <th>pass</th></tr>",
        );
        for s in &r.scores {
            let pass = match s.pass {
                Some(true) => "yes".to_string(),
                Some(false) => format!("no: {}", esc(&s.failed.join(", "))),
                None => "–".into(),
            };
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.3}</td><td>{:.4}</td>\
                 <td{}>{:.2}</td><td>{:.1}</td><td>{}</td><td>{}</td><td{}>{pass}</td></tr>",
                s.n,
                s.figures.mv,
                s.t,
                s.figures.cycle_time,
                s.figures.max_swing,
                s.figures.residual_swing,
                if s.figures.hard_landing { " class=\"over\"" } else { "" },
                s.figures.landing_speed,
                s.figures.align_error * 1e3,
                s.figures.attempts,
                s.figures.collisions,
                if s.pass == Some(false) { " class=\"over\"" } else { "" },
            );
        }
        o.push_str("</table>");
        if r.scores_dropped > 0 {
            let _ = write!(o, "<p>{} more moves not kept.</p>", r.scores_dropped);
        }
    }
}

/// The run's events, numbered as the plots mark them.
fn events_table(o: &mut String, r: &RunRecord, events: &[Event]) {
    o.push_str("<h2>Events</h2>");
    if events.is_empty() {
        o.push_str("<p>None.</p>");
    } else {
        o.push_str("<table class=\"events\"><tr><th>#</th><th>t [s]</th><th>what</th><th>name</th></tr>");
        for (k, e) in events.iter().enumerate() {
            let cls = if e.kind == "fault" || e.kind == "alarm" { " class=\"over\"" } else { "" };
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{:.2}</td><td{cls}>{}</td><td>{}</td></tr>",
                k + 1,
                e.t,
                e.kind,
                esc(&e.what)
            );
        }
        o.push_str("</table>");
    }
    if r.events_dropped > 0 {
        let _ = write!(o, "<p>{} more events not kept.</p>", r.events_dropped);
    }
}

/// The seat's whole-body vibration against the EU action and limit values.
fn vibration(o: &mut String, r: &RunRecord) {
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
}

/// Swing, rope tension, seat stroke and cue acceleration over the run.
fn plots(o: &mut String, h: &[Sample], events: &[Event]) {
    o.push_str("<h2>Plots</h2><p>Dashed lines: the events above, by number (red: faults and alarms).</p>");
    o.push_str(&plot(
        "Swing",
        "rad",
        h,
        &[("phi", "#c33", |s| f64::from(s.phi)), ("theta", "#36c", |s| f64::from(s.theta))],
        events,
    ));
    o.push_str(&plot(
        "Rope tension",
        "kN",
        h,
        &[("tension", "#383", |s| f64::from(s.tension) * 1e-3)],
        events,
    ));
    o.push_str(&plot(
        "Seat cylinder stroke",
        "mm",
        h,
        &[("cyl_pos", "#a50", |s| f64::from(s.cyl_pos) * 1e3)],
        events,
    ));
    o.push_str(&plot(
        "Cue acceleration",
        "m/s²",
        h,
        &[("cue_acc", "#639", |s| f64::from(s.cue_acc))],
        events,
    ));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::VisualState;
    use crate::station::msg::{CabEcho, CabExtras, StateMsg};
    use protocol::fault;

    #[test]
    fn the_report_lists_events_by_name_in_order_marks_them_and_escapes_the_title() {
        let mut r = RunRecord::new(2, "drill </script><script>x()</script>");
        for k in 0..400 {
            let t = f64::from(k) * 0.01;
            let faults = if (100..200).contains(&k) { fault::ESTOP } else { 0 };
            let v = VisualState {
                time: t,
                mode: if faults != 0 { 4 } else { 2 },
                faults,
                phi: 0.01,
                ..Default::default()
            };
            r.on_state(StateMsg::new("c", v, CabEcho::default(), CabExtras::default()));
            if k == 150 {
                r.note("instructor", "injections cleared (page 1)".into());
            }
        }
        let h = html("c", &r, &[(1, "first".into()), (2, "drill".into())], 2);
        assert!(!h.contains("<script>") && h.contains("&lt;/script&gt;"), "the title is escaped");
        let pos = |s: &str| h.find(s).unwrap_or_else(|| panic!("{s} not in the report"));
        assert!(pos(">fault</td><td>estop") < pos("injections cleared (page 1)"));
        assert!(pos("injections cleared (page 1)") < pos(">fault cleared</td><td>estop"));
        assert!(
            h.contains("<line") && h.contains("1.0 s fault: estop"),
            "the events are marked on the plots"
        );
        assert!(
            h.contains("[rad]") && h.contains("t [s]") && !h.contains(" s  ["),
            "units apart from the time axis"
        );
        assert!(h.contains("href=\"report?run=1\""), "the older run is listed");
        assert!(h.contains("(running)"));
    }
}
