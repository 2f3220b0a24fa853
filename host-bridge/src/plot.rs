//! `host-bridge plot`: time histories of swing angles and rates (as the paper's figures 5–8),
//! rope tension, cylinder stroke and the cab's cue acceleration. Text uses an embedded DejaVu font (no system fonts).

use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use plotters::style::FontStyle;
use protocol::Msg;

use crate::candump::LogEntry;

/// Time series extracted from a log.
#[derive(Debug, Default, Clone)]
pub struct Series {
    /// (t, φ), (t, θ) \[rad\]
    pub phi: Vec<(f64, f64)>,
    #[allow(missing_docs)]
    pub theta: Vec<(f64, f64)>,
    /// rates [rad/s]
    pub phid: Vec<(f64, f64)>,
    #[allow(missing_docs)]
    pub thetad: Vec<(f64, f64)>,
    /// tension \[kN\]
    pub tension: Vec<(f64, f64)>,
    /// cylinder command and position \[mm\]
    pub cyl_cmd: Vec<(f64, f64)>,
    #[allow(missing_docs)]
    pub cyl_pos: Vec<(f64, f64)>,
    /// cab cue acceleration [m/s²] (washout input)
    pub cue_acc: Vec<(f64, f64)>,
}

/// Collects the series; time is relative to the first entry.
pub fn series(entries: &[LogEntry]) -> Series {
    let mut s = Series::default();
    let t0 = entries.first().map_or(0.0, |e| e.time);
    for e in entries {
        let t = e.time - t0;
        match protocol::decode_any(&e.frame) {
            Ok(Msg::SwingState(m)) => {
                s.phi.push((t, m.phi.into()));
                s.theta.push((t, m.theta.into()));
                s.phid.push((t, m.phid.into()));
                s.thetad.push((t, m.thetad.into()));
            }
            Ok(Msg::HoistState(m)) => s.tension.push((t, f64::from(m.tension) / 1000.0)),
            Ok(Msg::CylinderState(m)) => {
                s.cyl_cmd.push((t, f64::from(m.cmd) * 1000.0));
                s.cyl_pos.push((t, f64::from(m.pos) * 1000.0));
                s.cue_acc.push((t, f64::from(m.cue_acc)));
            }
            _ => {}
        }
    }
    s
}

fn y_range(sets: &[&[(f64, f64)]]) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in sets.iter().flat_map(|s| s.iter()) {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.1).max(1e-6);
    (lo - pad)..(hi + pad)
}

/// What drawing into the PNG fails with.
pub type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why the plot is not drawn.
#[derive(Debug)]
pub enum PlotError {
    /// The embedded font does not load.
    Font,
    /// Drawing failed.
    Draw(DrawError),
    /// Writing the PNG failed.
    Write {
        /// The PNG.
        path: std::path::PathBuf,
        /// Why.
        source: DrawError,
    },
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Font => f.write_str("embedded font failed to load"),
            Self::Draw(e) => e.fmt(f),
            Self::Write { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Font => None,
            Self::Draw(e) | Self::Write { source: e, .. } => Some(e),
        }
    }
}

/// Draws the four panels into a PNG.
pub fn plot(s: &Series, out: &std::path::Path) -> Result<(), PlotError> {
    // Registering twice is harmless; an error means the embedded font is broken.
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| PlotError::Font)?;
    let t_end = [&s.phi, &s.tension, &s.cyl_cmd]
        .iter()
        .filter_map(|v| v.last().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let root = BitMapBackend::new(out, (1200, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(PlotError::Draw)?;
    let panels = root.split_evenly((5, 1));
    type Curves<'a> = Vec<(&'a [(f64, f64)], RGBColor, &'a str)>;
    let spec: [(&str, &str, Curves); 5] = [
        (
            "Swing angles",
            "rad",
            vec![(&s.phi, RED, "phi (trolley dir.)"), (&s.theta, BLUE, "theta (gantry dir.)")],
        ),
        ("Swing rates", "rad/s", vec![(&s.phid, RED, "dphi/dt"), (&s.thetad, BLUE, "dtheta/dt")]),
        ("Rope tension", "kN", vec![(&s.tension, BLACK, "tension")]),
        (
            "Seat cylinder stroke",
            "mm",
            vec![(&s.cyl_cmd, MAGENTA, "command"), (&s.cyl_pos, GREEN, "position")],
        ),
        ("Cab cue acceleration", "m/s^2", vec![(&s.cue_acc, BLACK, "cue (washout input)")]),
    ];
    for (area, (title, unit, curves)) in panels.iter().zip(spec) {
        let sets: Vec<&[(f64, f64)]> = curves.iter().map(|c| c.0).collect();
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, y_range(&sets))
            .map_err(PlotError::Draw)?;
        chart.configure_mesh().x_desc("t [s]").y_desc(unit).draw().map_err(PlotError::Draw)?;
        for (data, color, label) in curves {
            chart
                .draw_series(LineSeries::new(data.iter().copied(), color.stroke_width(2)))
                .map_err(PlotError::Draw)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(PlotError::Draw)?;
    }
    root.present().map_err(|source| PlotError::Write { path: out.to_path_buf(), source })
}
