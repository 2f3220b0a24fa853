//! A trainee's progress page: each assessed score of every move over the sessions, as a
//! plot with the criterion's bound, and the sessions with their verdicts. One HTML page,
//! plots as inline SVG, no script and no inline style (the station's Content-Security-Policy
//! allows neither: the style sheet is [`STYLE`], served beside it); every stored text escaped.

/// The page's style sheet (served by the station as `records.css`).
pub const STYLE: &str =
    "body{font-family:sans-serif;margin:2em;max-width:60em}table{border-collapse:collapse}\
td,th{border:1px solid #bbb;padding:2px 6px}.fail{color:#b00;font-weight:bold}.pass{color:#383}\n";

use super::query::SessionRow;
use super::text::html;
use std::fmt::Write as _;

/// One plotted score: the `MoveRow` value, the criterion bounding it (its value in the
/// plot's unit), the title and the unit.
struct Plot {
    title: &'static str,
    unit: &'static str,
    value: fn(&super::query::MoveRow) -> f64,
    bound: fn(&super::Criteria) -> Option<f64>,
}

const PLOTS: [Plot; 6] = [
    Plot {
        title: "Landing speed",
        unit: "m/s",
        value: |m| f64::from(m.figures.landing_speed),
        bound: |c| c.max_landing_mps,
    },
    Plot {
        title: "Residual swing",
        unit: "rad",
        value: |m| f64::from(m.figures.residual_swing),
        bound: |c| c.max_residual_rad,
    },
    Plot {
        title: "Alignment error",
        unit: "mm",
        value: |m| f64::from(m.figures.align_error) * 1e3,
        bound: |c| c.max_align_mm,
    },
    Plot {
        title: "Attempts",
        unit: "touchdowns",
        value: |m| f64::from(m.figures.attempts),
        bound: |c| c.max_attempts.map(f64::from),
    },
    Plot {
        title: "Cycle time",
        unit: "s",
        value: |m| f64::from(m.figures.cycle_time),
        bound: |c| c.max_cycle_s,
    },
    Plot { title: "Maximum swing", unit: "rad", value: |m| f64::from(m.figures.max_swing), bound: |_| None },
];

/// One point: the move's place in time order, value, pass.
type Point = (usize, f64, Option<bool>);

fn svg(p: &Plot, points: &[Point], bound: Option<f64>, n: usize) -> String {
    let (w, h, pad) = (720.0, 170.0, 44.0);
    let mut out = format!("<h3>{} [{}]</h3>", p.title, p.unit);
    if points.is_empty() {
        out.push_str("<p>No move yet.</p>");
        return out;
    }
    let mut hi = points.iter().map(|p| p.1).fold(bound.unwrap_or(0.0), f64::max);
    if hi <= 0.0 {
        hi = 1.0;
    }
    hi *= 1.1;
    let x = |i: usize| pad + (i as f64 + 0.5) / n.max(1) as f64 * (w - pad - 10.0);
    let y = |v: f64| h - 20.0 - v / hi * (h - 30.0);
    let _ = write!(
        out,
        "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" role=\"img\" aria-label=\"{} over the moves\">\
         <rect x=\"{pad}\" y=\"10\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>\
         <text x=\"2\" y=\"16\" font-size=\"10\">{hi:.3}</text><text x=\"2\" y=\"{}\" font-size=\"10\">0</text>\
         <text x=\"{pad}\" y=\"{}\" font-size=\"10\">move 1</text><text x=\"{}\" y=\"{}\" font-size=\"10\">move {n}</text>",
        p.title,
        w - pad - 10.0,
        h - 30.0,
        h - 20.0,
        h - 5.0,
        w - 60.0,
        h - 5.0
    );
    if let Some(b) = bound {
        let _ = write!(
            out,
            "<line x1=\"{pad}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#b00\" stroke-dasharray=\"4 3\"/>\
             <text x=\"{}\" y=\"{:.1}\" font-size=\"10\" fill=\"#b00\">criterion {b}</text>",
            w - 10.0,
            y(b),
            y(b),
            w - 110.0,
            y(b) - 3.0
        );
    }
    let line: String = points.iter().map(|(i, v, _)| format!("{:.1},{:.1} ", x(*i), y(*v))).collect();
    let _ = write!(out, "<polyline fill=\"none\" stroke=\"#36c\" stroke-width=\"1\" points=\"{line}\"/>");
    for (i, v, pass) in points {
        let colour = match pass {
            Some(true) => "#383",
            Some(false) => "#c33",
            None => "#36c",
        };
        let _ = write!(
            out,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{colour}\"><title>move {}: {v:.4}</title></circle>",
            x(*i),
            y(*v),
            i + 1
        );
    }
    out.push_str("</svg>");
    out
}

/// The page of `trainee` with `sessions` (oldest first, as `query::sessions_of` gives
/// them). `root` is the relative address of the station's root from the page (`../` for
/// `trainees/NAME`): the style sheet is `{root}records.css`, a replay `{root}replay?session=ID`.
pub fn page(trainee: &str, sessions: &[SessionRow], root: &str) -> String {
    let name = html(trainee);
    let root = html(root);
    let mut o = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Progress: {name}</title>\
         <link rel=\"stylesheet\" href=\"{root}records.css\"></head><body><h1>Progress: {name}</h1>"
    );
    let moves: Vec<(&SessionRow, &super::query::MoveRow)> =
        sessions.iter().flat_map(|s| s.moves.iter().map(move |m| (s, m))).collect();
    let _ = write!(
        o,
        "<p>{} sessions, {} moves. Each plot shows every move in time order; a dashed line is the \
         criterion of the latest session that had one (green: met, red: failed).</p>",
        sessions.len(),
        moves.len()
    );
    let latest = sessions.iter().rev().find_map(|s| s.criteria);
    for p in &PLOTS {
        let pts: Vec<Point> = moves.iter().enumerate().map(|(i, (_, m))| (i, (p.value)(m), m.pass)).collect();
        o.push_str(&svg(p, &pts, latest.as_ref().and_then(|c| (p.bound)(c)), moves.len()));
    }
    o.push_str(
        "<h2>Sessions</h2><table><tr><th>#</th><th>started (UTC)</th><th>cab</th><th>run</th><th>assists</th>\
         <th>moves</th><th>result</th><th></th></tr>",
    );
    for s in sessions {
        let result = match s.pass {
            Some(true) => "<span class=\"pass\">pass</span>".to_string(),
            Some(false) => format!("<span class=\"fail\">fail: {}</span>", html(&s.failed.join(", "))),
            None if s.ended.is_none() => "open or interrupted".into(),
            None => "no criteria".into(),
        };
        let replay_link = if s.bus_log.is_some() {
            format!("<a href=\"{root}replay?session={}\">replay</a>", s.id)
        } else {
            String::new()
        };
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{} {}</td><td>{}</td><td>{}</td><td>{result}</td><td>{replay_link}</td></tr>",
            s.id,
            html(&s.started_utc),
            html(&s.cab),
            html(&s.kind),
            html(&s.name),
            html(&s.assists.join(", ")),
            s.moves.len(),
        );
    }
    o.push_str("</table>");
    moves_table(&mut o, sessions);
    o.push_str("</body></html>");
    o
}

/// Every move with its scores, each followed by its percentile among the expert's runs of
/// the drill where a norm is stored (`sitl norms`).
fn moves_table(o: &mut String, sessions: &[SessionRow]) {
    o.push_str(
        "<h2>Moves</h2><p>In brackets: the percentile among the expert's runs of the drill with the same \
         assists (0: better than every one, 100: worse than all), where norms are stored.</p>\
         <table><tr><th>session</th><th>#</th><th>move</th><th>landing [m/s]</th><th>residual [rad]</th>\
         <th>align [mm]</th><th>attempts</th><th>cycle [s]</th><th>max swing [rad]</th><th>result</th></tr>",
    );
    for s in sessions {
        for m in &s.moves {
            let p = |f: &str| {
                m.percentile.as_ref().and_then(|p| p.get(f)).map_or(String::new(), |v| format!(" ({v:.0})"))
            };
            let result = match m.pass {
                Some(true) => "<span class=\"pass\">pass</span>".to_string(),
                Some(false) => format!("<span class=\"fail\">fail: {}</span>", html(&m.failed.join(", "))),
                None => String::new(),
            };
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.2}{}</td><td>{:.4}{}</td><td>{:.1}{}</td><td>{}{}</td>\
                 <td>{:.1}{}</td><td>{:.3}{}</td><td>{result}</td></tr>",
                s.id,
                m.n,
                m.figures.mv,
                m.figures.landing_speed,
                p("landing_speed"),
                m.figures.residual_swing,
                p("residual_swing"),
                m.figures.align_error * 1e3,
                p("align_error"),
                m.figures.attempts,
                p("attempts"),
                m.figures.cycle_time,
                p("cycle_time"),
                m.figures.max_swing,
                p("max_swing"),
            );
        }
    }
    o.push_str("</table>");
}

/// The list of trainees, each with their progress page and CSV export. `root` as for
/// [`page`].
pub fn index(trainees: &[super::query::Trainee], root: &str) -> String {
    let root = html(root);
    let mut o = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Trainees</title>\
         <link rel=\"stylesheet\" href=\"{root}records.css\"></head><body><h1>Trainees</h1>"
    );
    if trainees.is_empty() {
        o.push_str("<p>No trainee in the records yet: sign one in at the station.</p>");
    } else {
        o.push_str("<table><tr><th>trainee</th><th>sessions</th><th></th><th></th></tr>");
        for t in trainees {
            let url: String = t
                .name
                .bytes()
                .map(
                    |b| if b.is_ascii_alphanumeric() { (b as char).to_string() } else { format!("%{b:02X}") },
                )
                .collect();
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td><a href=\"{root}trainees/{url}\">progress</a></td>\
                 <td><a href=\"{root}api/trainees/{url}/moves.csv\">moves (CSV)</a></td></tr>",
                html(&t.name),
                t.sessions
            );
        }
        o.push_str("</table>");
    }
    o.push_str(&format!("<p><a href=\"{root}./\">back to the station</a></p></body></html>"));
    o
}
