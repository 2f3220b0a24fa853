//! Trajectories from a recorded crane log: interpolation of positions and their rates.
//!
//! When a log has positions only, velocity and acceleration come from a natural cubic
//! spline through the positions: it passes through every sample, is C² (so the prescribed
//! acceleration has no jumps that would kick the swing), and is the smoothest such curve
//! (least ∫ẍ²). Given rates are used as given, linearly interpolated.

/// Natural cubic spline through (t_i, y_i).
#[derive(Debug, Clone)]
pub struct Spline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    /// `t` strictly increasing, same length as `y`, at least one point.
    pub fn natural(t: &[f64], y: &[f64]) -> Spline {
        let n = t.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the interior second derivatives (Thomas algorithm).
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = t[i] - t[i - 1];
                let h1 = t[i + 1] - t[i];
                let a = h0;
                let b = 2.0 * (h0 + h1);
                let r = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
                let denom = b - a * c[i - 1];
                c[i] = h1 / denom;
                d[i] = (r - a * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Spline { t: t.to_vec(), y: y.to_vec(), m }
    }

    /// (y, ẏ, ÿ) at `t`; outside the knots, held at the end value with zero rates.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if n == 1 || t < self.t[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if t > self.t[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        let i = match self.t.binary_search_by(|v| v.total_cmp(&t)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i - 1,
        };
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let (a, b) = ((t1 - t) / h, (t - t0) / h);
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let y =
            a * self.y[i] + b * self.y[i + 1] + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let yd = (self.y[i + 1] - self.y[i]) / h - (3.0 * a * a - 1.0) / 6.0 * h * m0
            + (3.0 * b * b - 1.0) / 6.0 * h * m1;
        let ydd = a * m0 + b * m1;
        (y, yd, ydd)
    }
}

/// Piecewise-linear interpolation, held constant outside the samples.
#[derive(Debug, Clone)]
pub struct Linear {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl Linear {
    pub fn new(t: &[f64], y: &[f64]) -> Linear {
        Linear { t: t.to_vec(), y: y.to_vec() }
    }

    pub fn eval(&self, t: f64) -> f64 {
        let n = self.t.len();
        if t <= self.t[0] {
            return self.y[0];
        }
        if t >= self.t[n - 1] {
            return self.y[n - 1];
        }
        let i = match self.t.binary_search_by(|v| v.total_cmp(&t)) {
            Ok(i) => return self.y[i],
            Err(i) => i - 1,
        };
        let f = (t - self.t[i]) / (self.t[i + 1] - self.t[i]);
        self.y[i] + f * (self.y[i + 1] - self.y[i])
    }
}

impl Linear {
    /// Slope of the segment containing `t` (0 outside the samples).
    pub fn slope(&self, t: f64) -> f64 {
        let n = self.t.len();
        if n < 2 || t < self.t[0] || t >= self.t[n - 1] {
            return 0.0;
        }
        let i = match self.t.binary_search_by(|v| v.total_cmp(&t)) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        (self.y[i + 1] - self.y[i]) / (self.t[i + 1] - self.t[i])
    }
}

/// One coordinate of a log: position, velocity and acceleration at any time.
#[derive(Debug, Clone)]
pub struct Coordinate {
    spline: Spline,
    pos: Linear,
    vel: Option<Linear>,
    acc: Option<Linear>,
}

impl Coordinate {
    pub fn new(t: &[f64], pos: &[f64], vel: Option<&[f64]>, acc: Option<&[f64]>) -> Coordinate {
        Coordinate {
            spline: Spline::natural(t, pos),
            pos: Linear::new(t, pos),
            vel: vel.map(|v| Linear::new(t, v)),
            acc: acc.map(|a| Linear::new(t, a)),
        }
    }

    /// (position, velocity, acceleration) at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (sp, sv, sa) = self.spline.eval(t);
        match (&self.vel, &self.acc) {
            (Some(v), Some(a)) => (self.pos.eval(t), v.eval(t), a.eval(t)),
            // The slope of the given velocity: integrates exactly to the logged speeds.
            (Some(v), None) => (sp, v.eval(t), v.slope(t)),
            (None, Some(a)) => (sp, sv, a.eval(t)),
            (None, None) => (sp, sv, sa),
        }
    }
}
