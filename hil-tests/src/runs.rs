//! The model-only SITL jobs: the paper case, drive references, replay of a crane log.

use crate::csv::{self, CsvError, Table, Writer};
use crate::kinematics::Coordinate;
use model_core::presets::{paper_case, PAPER_CASE_SECONDS};
use model_core::{Faults, Inputs, Mode, Model, Params, Prescribed, Real, State};
use std::fmt;
use std::io::Write;
use std::path::Path;

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// The model reported a fault; the rows up to `t` were written.
    Fault {
        t: f64,
        faults: Faults,
    },
    Io(std::io::Error),
    Params(model_core::ParamError),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Fault { t, faults } => {
                write!(f, "model fault at t = {t:.3} s: {faults} (rows up to that time were written)")
            }
            RunError::Io(e) => write!(f, "writing the CSV: {e}"),
            RunError::Params(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<std::io::Error> for RunError {
    fn from(e: std::io::Error) -> Self {
        RunError::Io(e)
    }
}

/// What a run did, for the closing line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub ticks: u64,
    pub rows: u64,
    pub max_abs_phi: f64,
    pub max_abs_theta: f64,
    pub tension_min: f64,
    pub tension_max: f64,
    pub final_state: [f64; 10],
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.final_state;
        write!(
            f,
            "{} ticks ({:.3} s), {} rows; max |phi| {:.3} deg, max |theta| {:.3} deg; tension {:.1}..{:.1} kN; final x {:.3} m, y {:.3} m, l {:.3} m",
            self.ticks,
            self.ticks as f64 * model_core::DT,
            self.rows,
            self.max_abs_phi.to_degrees(),
            self.max_abs_theta.to_degrees(),
            self.tension_min / 1e3,
            self.tension_max / 1e3,
            s[0],
            s[2],
            s[4]
        )
    }
}

/// Steps `model` for `ticks` with `inputs_at(k)` held over step k, writing a row every
/// `every` ticks (state at that tick, tension evaluated there) and the last tick.
pub fn simulate<T: Real, W: Write>(
    model: &mut Model<T>,
    ticks: u64,
    every: u64,
    mut inputs_at: impl FnMut(u64) -> Inputs<T>,
    out: &mut Writer<W>,
) -> Result<Summary, RunError> {
    let every = every.max(1);
    let mut sum = Summary {
        ticks: 0,
        rows: 0,
        max_abs_phi: 0.0,
        max_abs_theta: 0.0,
        tension_min: f64::INFINITY,
        tension_max: f64::NEG_INFINITY,
        final_state: model.state().to_array().map(|v| v.to_f64()),
    };
    let fault = |m: &Model<T>, faults| RunError::Fault { t: m.time(), faults };
    for k in 0..=ticks {
        let inputs = inputs_at(k);
        let s = model.state().to_array().map(|v| v.to_f64());
        sum.max_abs_phi = sum.max_abs_phi.max(s[6].abs());
        sum.max_abs_theta = sum.max_abs_theta.max(s[8].abs());
        sum.final_state = s;
        if k % every == 0 || k == ticks {
            let tension = model.evaluate(&inputs).map_err(|f| fault(model, f))?.tension.to_f64();
            sum.tension_min = sum.tension_min.min(tension);
            sum.tension_max = sum.tension_max.max(tension);
            let mut row = [0.0; 12];
            row[0] = model.time();
            row[1..11].copy_from_slice(&s);
            row[11] = tension;
            out.row(&row)?;
            sum.rows += 1;
        }
        if k < ticks {
            model.step(&inputs).map_err(|f| fault(model, f))?;
            sum.ticks += 1;
        }
    }
    Ok(sum)
}

fn ticks_for(seconds: f64) -> u64 {
    (seconds / model_core::DT).round().max(0.0) as u64
}

/// MODEL.md §7 with `params` (default crane unless overridden).
pub fn run_paper_case<T: Real, W: Write>(
    params: Params,
    every: u64,
    out: &mut Writer<W>,
) -> Result<Summary, RunError> {
    let (_, s, i) = paper_case::<T>();
    let mut m = Model::new(params, s).map_err(RunError::Params)?;
    simulate(&mut m, ticks_for(PAPER_CASE_SECONDS), every, |_| i, out)
}

/// Drive references: n0 per mechanism \[rpm\], linear between rows, held outside them.
#[derive(Debug, Clone)]
pub struct DriveRefs {
    pub t: Vec<f64>,
    pub n0: [Vec<f64>; 3],
}

pub const REFS_COLUMNS: [&str; 4] = ["t", "n0_hoist", "n0_trolley", "n0_gantry"];

impl DriveRefs {
    pub fn from_table(t: &Table) -> DriveRefs {
        let col = |n| t.values(t.column(n).expect("required column"));
        DriveRefs { t: col("t"), n0: [col("n0_hoist"), col("n0_trolley"), col("n0_gantry")] }
    }

    pub fn read(path: &Path) -> Result<DriveRefs, CsvError> {
        Ok(Self::from_table(&csv::read(path, &REFS_COLUMNS, &[])?))
    }

    /// Reads references whose speeds are within each drive's `n0_max` of `params` and
    /// whose last row is at most `limit` seconds.
    pub fn read_checked(path: &Path, params: &Params, limit: f64) -> Result<DriveRefs, CsvError> {
        let text = read_text(path)?;
        Self::parse_checked(path, &text, params, limit)
    }

    /// [`DriveRefs::read_checked`] of `text` (named `path` in errors).
    pub fn parse_checked(
        path: &Path,
        text: &str,
        params: &Params,
        limit: f64,
    ) -> Result<DriveRefs, CsvError> {
        let tab = csv::parse(path, text, &REFS_COLUMNS, &[])?;
        let drives =
            [("n0_hoist", &params.hoist), ("n0_trolley", &params.trolley), ("n0_gantry", &params.gantry)];
        for (name, d) in drives {
            let c = tab.column(name).expect("required column");
            if let Some((i, v)) = tab.values(c).into_iter().enumerate().find(|(_, v)| v.abs() > d.n0_max) {
                let (line, column) = cell_place(text, i, c);
                let message =
                    format!("`{name}` = {v} rpm: expected -{0}..={0} (the drive's n0_max)", d.n0_max);
                return Err(CsvError { file: path.to_path_buf(), line, column, message });
            }
        }
        let refs = Self::from_table(&tab);
        if let Some(m) = crate::envelope::outside_time(refs.end(), limit) {
            let (line, column) = cell_place(text, tab.rows.len() - 1, tab.column("t").expect("required"));
            let message = format!(
                "`t` = {} s: the run lasts until the last row; {m}",
                crate::envelope::num(refs.end())
            );
            return Err(CsvError { file: path.to_path_buf(), line, column, message });
        }
        Ok(refs)
    }

    pub fn end(&self) -> f64 {
        *self.t.last().unwrap_or(&0.0)
    }
}

/// All three mechanisms in motor mode following `refs` from `initial` under a steady wind.
pub fn run_drive<T: Real, W: Write>(
    params: Params,
    refs: &DriveRefs,
    initial: State<T>,
    wind: [f64; 2],
    every: u64,
    out: &mut Writer<W>,
) -> Result<Summary, RunError> {
    let mut m = Model::new(params, initial).map_err(RunError::Params)?;
    let interp: Vec<crate::kinematics::Linear> =
        (0..3).map(|i| crate::kinematics::Linear::new(&refs.t, &refs.n0[i])).collect();
    let w = wind.map(T::from_f64);
    simulate(
        &mut m,
        ticks_for(refs.end()),
        every,
        |k| {
            let t = k as f64 * model_core::DT;
            let n = |i: usize| Mode::Motor { n0: T::from_f64(interp[i].eval(t)) };
            Inputs { hoist: n(0), trolley: n(1), gantry: n(2), wind: w }
        },
        out,
    )
}

/// A crane log: trolley x, gantry y, rope length l over time, with optional rates.
#[derive(Debug, Clone)]
pub struct Kinematics {
    pub t0: f64,
    pub t1: f64,
    /// x, y, l.
    pub coords: [Coordinate; 3],
}

pub const KINEMATICS_REQUIRED: [&str; 4] = ["t", "x", "y", "l"];
pub const KINEMATICS_OPTIONAL: [&str; 6] = ["xd", "xdd", "yd", "ydd", "ld", "ldd"];

impl Kinematics {
    pub fn from_table(tab: &Table) -> Kinematics {
        let t = tab.values(tab.column("t").expect("required"));
        let get = |n: &str| tab.column(n).map(|c| tab.values(c));
        let coord = |p: &str, v: &str, a: &str| {
            let (vv, aa) = (get(v), get(a));
            Coordinate::new(&t, &get(p).expect("required"), vv.as_deref(), aa.as_deref())
        };
        Kinematics {
            t0: t[0],
            t1: *t.last().expect("non-empty"),
            coords: [coord("x", "xd", "xdd"), coord("y", "yd", "ydd"), coord("l", "ld", "ldd")],
        }
    }

    pub fn read(path: &Path) -> Result<Kinematics, CsvError> {
        Ok(Self::from_table(&csv::read(path, &KINEMATICS_REQUIRED, &KINEMATICS_OPTIONAL)?))
    }

    /// Reads a log whose positions are within the crane's ranges of `params` and which
    /// lasts at most `limit` seconds.
    pub fn read_checked(path: &Path, params: &Params, limit: f64) -> Result<Kinematics, CsvError> {
        let text = read_text(path)?;
        Self::parse_checked(path, &text, params, limit)
    }

    /// [`Kinematics::read_checked`] of `text` (named `path` in errors).
    pub fn parse_checked(
        path: &Path,
        text: &str,
        params: &Params,
        limit: f64,
    ) -> Result<Kinematics, CsvError> {
        use crate::envelope::{outside, Quantity};
        let tab = csv::parse(path, text, &KINEMATICS_REQUIRED, &KINEMATICS_OPTIONAL)?;
        for (name, q) in [("x", Quantity::X), ("y", Quantity::Y), ("l", Quantity::L)] {
            let c = tab.column(name).expect("required column");
            let bad =
                tab.values(c).into_iter().enumerate().find_map(|(i, v)| Some((i, v, outside(params, q, v)?)));
            if let Some((i, v, m)) = bad {
                let (line, column) = cell_place(text, i, c);
                return Err(CsvError {
                    file: path.to_path_buf(),
                    line,
                    column,
                    message: format!("`{name}` = {v}: {m}"),
                });
            }
        }
        let kin = Self::from_table(&tab);
        if let Some(m) = crate::envelope::outside_time(kin.t1 - kin.t0, limit) {
            let (line, column) = cell_place(text, tab.rows.len() - 1, tab.column("t").expect("required"));
            let num = crate::envelope::num;
            let message = format!("`t` = {} s: the log lasts {} s; {m}", num(kin.t1), num(kin.t1 - kin.t0));
            return Err(CsvError { file: path.to_path_buf(), line, column, message });
        }
        Ok(kin)
    }
}

fn read_text(path: &Path) -> Result<String, CsvError> {
    crate::files::read_input(path).map_err(CsvError::input)
}

/// Line and column of cell `col` of data row `row` (both 0-based) of a parsed CSV text.
fn cell_place(text: &str, row: usize, col: usize) -> (usize, usize) {
    match csv::data_lines(text).nth(row + 1) {
        Some((n, line)) => {
            (n + 1, line.split(',').take(col).map(|c| c.chars().count() + 1).sum::<usize>() + 1)
        }
        None => (1, 1),
    }
}

/// Trolley, gantry and hoist prescribed from `kin`; φ and θ evolve from rest.
/// Output times are seconds since the log's first row.
pub fn run_replay<T: Real, W: Write>(
    params: Params,
    kin: &Kinematics,
    wind: [f64; 2],
    every: u64,
    out: &mut Writer<W>,
) -> Result<Summary, RunError> {
    let s0 = kin.coords.each_ref().map(|c| c.eval(kin.t0));
    let mut init = [0.0; 10];
    init[0] = s0[0].0;
    init[1] = s0[0].1;
    init[2] = s0[1].0;
    init[3] = s0[1].1;
    init[4] = s0[2].0;
    init[5] = s0[2].1;
    let mut m = Model::new(params, State::from_array(init.map(T::from_f64))).map_err(RunError::Params)?;
    let w = wind.map(T::from_f64);
    let dt = model_core::DT;
    simulate(
        &mut m,
        ticks_for(kin.t1 - kin.t0),
        every,
        |k| {
            let a = kin.coords.each_ref().map(|c| c.eval(kin.t0 + k as f64 * dt));
            let b = kin.coords.each_ref().map(|c| c.eval(kin.t0 + (k + 1) as f64 * dt));
            let p = |i: usize| {
                Mode::Prescribed(Prescribed {
                    acc_start: T::from_f64(a[i].2),
                    acc_end: T::from_f64(b[i].2),
                    pos_end: T::from_f64(b[i].0),
                    vel_end: T::from_f64(b[i].1),
                })
            };
            Inputs { trolley: p(0), gantry: p(1), hoist: p(2), wind: w }
        },
        out,
    )
}
