//! A scripted trainee: aims the spreader at targets and damps the swing by chasing the load,
//! moving the levers through the same calibration and response curve the Controller uses.

use firmware::AxisConfig;
use firmware::{Limits, Snapshot};
use model_core::State;

/// One target: bring the spreader to rope length `l` above trolley position `x` and set it
/// down there (no landing contact yet: "set down" = stopped just above it, swing settled).
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// Name for the summary.
    pub name: String,
    /// Trolley position \[m\].
    pub x: f32,
    /// Rope length at set-down \[m\].
    pub l: f32,
}

/// How the trainee drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Rope length for travel between targets \[m\] (clear of the ship's stack).
    pub travel_l: f32,
    /// Closer than this to the target the hoist goes down \[m\].
    pub lower_within: f32,
    /// Deceleration the trainee plans with (below the drive ramps) [m/s²].
    pub trolley_decel: f32,
    /// Hoist deceleration planned with [m/s²].
    pub hoist_decel: f32,
    /// Position gain near a target [1/s].
    pub kp: f32,
    /// Damping ratio of the swing the load-chasing term aims at.
    pub zeta: f32,
    /// Spreader position tolerance at set-down \[m\].
    pub pos_tol: f32,
    /// Rope-length tolerance at set-down \[m\].
    pub l_tol: f32,
    /// Residual swing (amplitude of the spreader's horizontal oscillation) allowed \[m\].
    pub swing_tol: f32,
    /// Everything must hold this long before the box counts as set down \[ticks\].
    pub settle_ticks: u32,
    /// Give up settling after this long and set down anyway \[ticks\].
    pub settle_timeout_ticks: u32,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            travel_l: 14.0,
            lower_within: 1.5,
            trolley_decel: 0.3,
            hoist_decel: 0.35,
            kp: 0.5,
            zeta: 0.7,
            pos_tol: 0.10,
            l_tol: 0.05,
            swing_tol: 0.10,
            settle_ticks: 500,
            settle_timeout_ticks: 90_000,
        }
    }
}

/// One completed set-down.
#[derive(Clone, Debug, PartialEq)]
pub struct SetDown {
    /// Target name.
    pub name: String,
    /// Time \[s\].
    pub t: f64,
    /// Spreader X minus target X \[m\].
    pub pos_err: f32,
    /// Rope length minus target \[m\].
    pub l_err: f32,
    /// Residual swing amplitude \[m\].
    pub swing: f32,
    /// Settling gave up.
    pub timed_out: bool,
}

/// Amplitude of the spreader's horizontal oscillation about the trolley \[m\]:
/// l·√(φ² + (φ̇/ω)² + θ² + (θ̇/ω)²), ω = √(g/l) (small angles, calm air).
pub fn swing_amplitude(s: &State<f32>, g: f32) -> f32 {
    let l = s.l().max(0.1);
    let w = (g / l).sqrt();
    let (p, pd, t, td) = (s.phi(), s.phid() / w, s.theta(), s.thetad() / w);
    l * (p * p + pd * pd + t * t + td * td).sqrt()
}

/// The lever deflection (−1…1) whose shaped demand is `m`: inverts deadband and curve.
pub fn lever_for(cal: &AxisConfig, m: f32) -> f32 {
    let a = m.abs().min(1.0);
    if a < 1e-4 {
        return 0.0;
    }
    let e = cal.expo.clamp(0.0, 1.0);
    // Newton on (1−e)u + e·u³ = a, monotone on [0, 1].
    let mut u = a;
    for _ in 0..6 {
        let f = (1.0 - e) * u + e * u * u * u - a;
        let df = (1.0 - e) + 3.0 * e * u * u;
        u = (u - f / df).clamp(0.0, 1.0);
    }
    let db = cal.deadband.clamp(0.0, 0.5);
    // A hair outside the deadband so ADC noise does not drop a small demand.
    let p = (db + 0.002 + u * (1.0 - db - 0.002)).min(1.0);
    p.copysign(m)
}

/// The trainee.
#[derive(Clone, Debug)]
pub struct Operator {
    /// Targets in order.
    pub targets: Vec<Target>,
    /// Driving style.
    pub gains: Gains,
    next: usize,
    settled: u32,
    close_since: Option<u64>,
    /// Steady (wind) deflection of the rope: φ low-passed with τ = 20 s [rad].
    defl: f32,
    last_tick: Option<u64>,
    /// Set-downs done.
    pub done: Vec<SetDown>,
}

/// Speed towards a position error `e`: at most `v_max`, the speed that stops within `e` at
/// `decel`, and `kp`·|e| close in.
pub(crate) fn profile(e: f32, v_max: f32, decel: f32, kp: f32) -> f32 {
    let a = e.abs();
    (v_max.min((2.0 * decel * a).sqrt()).min(kp * a)).copysign(e)
}

impl Operator {
    /// A trainee with these targets.
    pub fn new(targets: Vec<Target>, gains: Gains) -> Operator {
        Operator {
            targets,
            gains,
            next: 0,
            settled: 0,
            close_since: None,
            defl: 0.0,
            last_tick: None,
            done: Vec::new(),
        }
    }
    /// All targets done.
    pub fn finished(&self) -> bool {
        self.next >= self.targets.len()
    }
    /// The target being worked on.
    pub fn current(&self) -> Option<&Target> {
        self.targets.get(self.next)
    }

    /// Looks at the crane after tick `tick` and returns the lever demands (hoist + = up,
    /// trolley, gantry) the trainee wants.
    pub fn decide(&mut self, s: &Snapshot, lim: &Limits, tick: u64) -> [f32; 3] {
        let g = &self.gains;
        let st = &s.model;
        let (x, l, phi) = (st.x(), st.l(), st.phi());
        let v_tr = lim.trolley.v_max;
        let v_h = s.hoist_speed_limit.max(0.1);
        let w = (lim.g / l.max(1.0)).sqrt();
        // The wind's steady deflection, as the expert estimates it: τ = 20 s is well above the
        // swing periods (6–9 s). The trolley leads by it so that the spreader reaches the target.
        let dt = self.last_tick.map_or(0.0, |t| tick.saturating_sub(t) as f32 * 1e-3);
        self.last_tick = Some(tick);
        self.defl += (dt / 20.0).min(1.0) * (phi - self.defl);
        let lead = l * self.defl.sin();
        // Chase the load: trolley speed towards the swinging spreader damps its swing (ζ of
        // the pendulum with the trolley following its speed reference).
        let chase = 2.0 * g.zeta * w * l * (phi - self.defl).sin();
        let Some(tg) = self.targets.get(self.next).cloned() else {
            return [0.0, chase / v_tr * 0.5, 0.0];
        };
        let ex = tg.x - lead - x;
        let close = ex.abs() < g.lower_within;
        let l_goal = if close { tg.l } else { l.min(g.travel_l) };
        let travel_ok = close || l < g.travel_l + 2.0;
        let v_trolley = if travel_ok { profile(ex, v_tr * 0.98, g.trolley_decel, g.kp) } else { 0.0 };
        let v_trolley = (v_trolley + chase).clamp(-v_tr, v_tr);
        let v_hoist = profile(l - l_goal, v_h * 0.98, g.hoist_decel, 1.0);

        if close {
            let since = *self.close_since.get_or_insert(tick);
            let x_load = x + l * phi.sin();
            // The swing about the steady deflection.
            let mut about = *st;
            about.0[model_core::state::idx::PHI] -= self.defl;
            let swing = swing_amplitude(&about, lim.g);
            let ok = (x_load - tg.x).abs() < g.pos_tol
                && (l - tg.l).abs() < g.l_tol
                && swing < g.swing_tol
                && st.ld().abs() < 0.02
                && st.xd().abs() < 0.05;
            self.settled = if ok { self.settled + 1 } else { 0 };
            let timed_out = tick - since > u64::from(g.settle_timeout_ticks);
            if self.settled >= g.settle_ticks || timed_out {
                self.done.push(SetDown {
                    name: tg.name.clone(),
                    t: tick as f64 * 1e-3,
                    pos_err: x_load - tg.x,
                    l_err: l - tg.l,
                    swing,
                    timed_out,
                });
                self.next += 1;
                self.settled = 0;
                self.close_since = None;
            }
        }
        [v_hoist / v_h, v_trolley / v_tr, 0.0]
    }
}
