//! The scripted expert: a closed-loop lever policy for alignment drills. Per target it hoists
//! to a travel height clear of every support, travels with the swing damped, aligns the
//! *spreader* (not the trolley) on the target, lowers softly, and presses lock or unlock once
//! standing on a slack rope. A refused press, or a landing outside the tolerance, makes it
//! lift 0.3 m, re-align and land again. Its score is the baseline a trainee is compared to.

use super::operator::profile;
use firmware::{Limits, Snapshot};

/// What the expert does at a target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Land the empty spreader on the container there and lock it.
    Lock,
    /// Set the container down there and unlock.
    Unlock,
}

/// One drill target: the spreader centre (x, y) \[m\], the top of what it lands on \[m\] (the
/// container to pick, or the surface to place on) and the action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrillTarget {
    pub x: f32,
    pub y: f32,
    pub top: f32,
    pub action: Action,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Raise,
    Travel,
    Lower,
    Press,
    Lift,
    /// After the last target: back to the park position at travel height.
    Return,
    Done,
}

/// Crane geometry the expert plans with.
#[derive(Clone, Copy, Debug)]
pub struct Geometry {
    /// Suspension height \[m\].
    pub h: f32,
    /// Payload point to the spreader's underside, without and with a container \[m\].
    pub bottom_empty: f32,
    pub bottom_loaded: f32,
    /// Highest support top of the bay \[m\].
    pub max_top: f32,
}

/// The expert.
#[derive(Clone, Debug)]
pub struct Expert {
    targets: Vec<DrillTarget>,
    geo: Geometry,
    park: Option<[f32; 2]>,
    next: usize,
    phase: Phase,
    /// Low-passed payload offset from the suspension point (x, y): the steady deflection
    /// by the wind, which the trolley and gantry must lead by.
    offset: [f32; 2],
    defl: [f32; 2],
    press_ticks: u32,
    lift_from: f32,
    aligned_ticks: u32,
    refusals_at_press: u32,
    close_s: f32,
    /// Flies with the Controller's assists: travel levers held towards the target
    /// (positioning), hoist at full down (soft landing).
    assists: bool,
    /// Travel lever directions held while the assists position the load; `None` until
    /// chosen for the present approach.
    dir: Option<[f32; 2]>,
}

/// Alignment the expert aims for before lowering the last metre \[m\] (the lock tolerance is
/// ±30 mm).
pub const AIM: f32 = 0.012;
/// Landing speed it aims for [m/s] (hard landing is 0.5).
pub const TOUCH_SPEED: f32 = 0.12;
/// Clearance over the highest support while travelling \[m\].
pub const TRAVEL_CLEARANCE: f32 = 2.0;
/// With the assists: the clearance band \[m\] in which the expert holds the spreader until it
/// is over the target (below it, it lands).
pub const HOVER: f32 = 0.3;
pub const HOVER_LOW: f32 = 0.1;

/// What the expert reads off the crane each look, for the phase's decision.
struct Look {
    /// The target it works on.
    tg: DrillTarget,
    /// Rope length [m].
    l: f32,
    /// Hoist, trolley and gantry speeds a full lever gives [m/s].
    v_h: f32,
    v_tr: f32,
    v_ga: f32,
    /// The spreader's (and box's) bottom below the rope's end [m].
    bottom: f32,
    /// Rope length at the travel height [m].
    l_travel: f32,
    /// Trolley and gantry error to the target, the steady deflection taken out [m].
    e: [f32; 2],
    /// The spreader's error to the target [m].
    spreader_err: [f32; 2],
    /// Travel speed towards the swinging load, which damps it [m/s].
    chase: [f32; 2],
    /// `e`'s length and the swing's amplitude about the steady deflection [m].
    dist: f32,
    swing: f32,
}

/// Travel speed towards a target `e` away at up to `v`, plus the chase.
fn travel_speed(e: f32, v: f32, chase: f32) -> f32 {
    (profile(e, v * 0.98, 0.3, 0.6) + chase).clamp(-v, v)
}

/// The fine correction while lowering: a tenth of the speed at most.
fn fine_speed(e: f32, v: f32, chase: f32) -> f32 {
    (0.4 * e + chase).clamp(-0.1 * v, 0.1 * v)
}

impl Expert {
    pub fn new(targets: Vec<DrillTarget>, geo: Geometry) -> Expert {
        Expert {
            targets,
            geo,
            park: None,
            next: 0,
            phase: Phase::Raise,
            offset: [0.0; 2],
            defl: [0.0; 2],
            press_ticks: 0,
            lift_from: f32::INFINITY,
            aligned_ticks: 0,
            refusals_at_press: 0,
            close_s: 0.0,
            assists: false,
            dir: None,
        }
    }
    /// Fly with the Controller's assists (the instructor must switch them on).
    pub fn with_assists(mut self) -> Expert {
        self.assists = true;
        self
    }
    /// After the last target, return the spreader over `park` (x, y) at travel height.
    pub fn with_park(mut self, park: [f32; 2]) -> Expert {
        self.park = Some(park);
        self
    }
    /// Every target done (and parked, if asked to).
    pub fn finished(&self) -> bool {
        self.phase == Phase::Done
    }
    /// What it is doing (for progress lines).
    pub fn phase(&self) -> &'static str {
        match self.phase {
            Phase::Raise => "raise",
            Phase::Travel => "travel",
            Phase::Lower => "lower",
            Phase::Press => "press",
            Phase::Lift => "lift",
            Phase::Return => "return",
            Phase::Done => "done",
        }
    }

    /// Lever demands (hoist + = up, trolley, gantry) in −1…1 of each axis' speed, and the
    /// (lock, unlock) buttons, after looking at the crane every `dt` seconds.
    /// `target_display` is the cab's positioning display: where the load hangs when still
    /// minus the active target (x, y) \[m\] (used with the assists).
    pub fn decide(
        &mut self,
        s: &Snapshot,
        target_display: [f32; 2],
        lim: &Limits,
        dt: f32,
    ) -> ([f32; 3], (bool, bool)) {
        let st = &s.model;
        let l = st.l();
        let v_h = s.hoist_speed_limit.max(0.1);
        let (v_tr, v_ga) = (lim.trolley.v_max, lim.gantry.v_max);
        // Steady (wind) deflection: the rope angles low-passed with τ = 20 s, well above
        // the swing periods (6–9 s) so the swing is not taken for it; as an angle it scales
        // with the rope length while lowering.
        let a = (dt / 20.0).min(1.0);
        for (o, d) in self.defl.iter_mut().zip([st.phi(), st.theta()]) {
            *o += a * (d - *o);
        }
        self.offset = [l * self.defl[0].sin(), l * self.defl[0].cos() * self.defl[1].sin()];
        let Some(tg) = self.targets.get(self.next).copied() else {
            return (self.go_park(s, lim), (false, false));
        };
        let k = self.look(s, lim, tg);
        let mut v = [0.0f32; 3];
        let mut buttons = (false, false);
        match self.phase {
            Phase::Raise => v = self.raise(s, lim, &k),
            Phase::Travel => v = self.travel(s, &k, target_display, dt),
            Phase::Lower => v = self.lower(s, &k, target_display),
            Phase::Press => buttons = self.press(s, &k),
            Phase::Lift => v = self.lift(&k),
            Phase::Return | Phase::Done => {}
        }
        if !matches!(self.phase, Phase::Travel | Phase::Lower) {
            self.dir = None;
        }
        if self.phase == Phase::Done {
            return ([0.0; 3], (false, false));
        }
        ([v[0] / v_h, v[1] / v_tr, v[2] / v_ga], buttons)
    }

    /// What the expert reads off the crane for `tg`, the target it works on.
    fn look(&self, s: &Snapshot, lim: &Limits, tg: DrillTarget) -> Look {
        let st = &s.model;
        let (x, y, l) = (st.x(), st.y(), st.l());
        let p = s.payload;
        let w = (lim.g / l.max(1.0)).sqrt();
        let bottom = if s.spreader.locked { self.geo.bottom_loaded } else { self.geo.bottom_empty };
        // Spreader error to the target, with the swing about the steady deflection taken out.
        let aim = [tg.x - self.offset[0], tg.y - self.offset[1]];
        let e = [aim[0] - x, aim[1] - y];
        Look {
            tg,
            l,
            v_h: s.hoist_speed_limit.max(0.1),
            v_tr: lim.trolley.v_max,
            v_ga: lim.gantry.v_max,
            bottom,
            l_travel: self.geo.h - (self.geo.max_top + TRAVEL_CLEARANCE + bottom),
            e,
            spreader_err: [tg.x - p[0], tg.y - p[1]],
            // Chase the load: trolley/gantry speed towards the swinging load damps it.
            chase: [2.0 * 0.7 * w * (p[0] - x - self.offset[0]), 2.0 * 0.7 * w * (p[1] - y - self.offset[1])],
            dist: (e[0] * e[0] + e[1] * e[1]).sqrt(),
            swing: ((p[0] - x - self.offset[0]).powi(2) + (p[1] - y - self.offset[1]).powi(2)).sqrt(),
        }
    }

    /// Takes the load up at creep speed until it hangs clear: the lift-off load factor
    /// grows with the hoisting speed (1 + v ω/g).
    fn raise(&mut self, s: &Snapshot, lim: &Limits, k: &Look) -> [f32; 3] {
        let creep = s.landed || s.slack || k.l > self.lift_from - 0.3;
        let v_up = if creep { lim.hoist_creep } else { k.v_h * 0.98 };
        let v = [profile(k.l - k.l_travel, v_up, 0.35, 1.0), 0.0, 0.0];
        if k.l < k.l_travel + 0.3 || k.dist < 0.5 {
            self.phase = Phase::Travel;
        }
        v
    }

    /// Travels over the target at the travel height, then lowers once the spreader is
    /// aligned and still.
    fn travel(&mut self, s: &Snapshot, k: &Look, target_display: [f32; 2], dt: f32) -> [f32; 3] {
        let st = &s.model;
        let mut v = [profile(k.l - k.l_travel, k.v_h * 0.98, 0.35, 1.0), 0.0, 0.0];
        if self.assists {
            let [dx, dy] = self.hold_towards(target_display);
            v[1] = dx * k.v_tr;
            v[2] = dy * k.v_ga;
        } else {
            v[1] = travel_speed(k.e[0], k.v_tr, k.chase[0]);
            v[2] = travel_speed(k.e[1], k.v_ga, k.chase[1]);
        }
        let still = st.xd().abs() < 0.03 && st.yd().abs() < 0.03;
        // In gusts the load never settles fully: the longer it has been close, the
        // more the expert accepts (up to 25 mm and 5 cm of swing, inside the ±30 mm).
        if k.dist < 0.3 {
            self.close_s += dt;
        }
        let relax = (1.0 + self.close_s / 30.0).min(2.5);
        let aim_tol = AIM * relax;
        let ok = k.spreader_err[0].abs() < aim_tol
            && k.spreader_err[1].abs() < aim_tol
            && k.swing < 0.02 * relax
            && still;
        self.aligned_ticks = if ok { self.aligned_ticks + 1 } else { 0 };
        if self.aligned_ticks > 20 {
            self.phase = Phase::Lower;
            self.close_s = 0.0;
        }
        v
    }

    /// Lowers onto the target; landed and slack, presses if the spreader is aligned, else
    /// lifts for another try.
    fn lower(&mut self, s: &Snapshot, k: &Look, target_display: [f32; 2]) -> [f32; 3] {
        let clearance = s.payload[2] - k.bottom - k.tg.top;
        // Fast to 1 m above the support, then the touch-down speed.
        let speed = if clearance > 1.0 { profile(clearance - 0.8, k.v_h, 0.35, 0.8) } else { TOUCH_SPEED };
        let mut v = [0.0f32; 3];
        if self.assists {
            // Full down: soft landing slows it, positioning holds the load over the
            // target (and the axis still once the spreader stands). Just above the
            // support it hovers until a gust has let the spreader come over the
            // target, as an operator waits for the moment.
            let over = k.spreader_err[0].abs() < AIM * 1.5 && k.spreader_err[1].abs() < AIM * 1.5;
            let hover = (HOVER_LOW..HOVER).contains(&clearance) && !over;
            v[0] = if hover { 0.0 } else { -k.v_h };
            let [dx, dy] = self.hold_towards(target_display);
            v[1] = dx * k.v_tr;
            v[2] = dy * k.v_ga;
        } else {
            v[0] = -speed.max(TOUCH_SPEED);
            v[1] = fine_speed(k.e[0], k.v_tr, k.chase[0]);
            v[2] = fine_speed(k.e[1], k.v_ga, k.chase[1]);
        }
        if s.landed && s.slack {
            v = [0.0; 3];
            if s.spreader.aligned {
                self.phase = Phase::Press;
                self.press_ticks = 0;
            } else {
                self.lift_from = k.l;
                self.phase = Phase::Lift;
            }
        }
        v
    }

    /// The target's button held 50 ms (the Controller debounces 20 ms); the outcome is
    /// read from the lock state and the refusal counters, which persist (events last one
    /// tick).
    fn press(&mut self, s: &Snapshot, k: &Look) -> (bool, bool) {
        self.press_ticks += 1;
        let down = self.press_ticks <= 5;
        let buttons = match k.tg.action {
            Action::Lock => (down, false),
            Action::Unlock => (false, down),
        };
        let sp = &s.spreader;
        let refusals = u32::from(sp.lock_refused) + u32::from(sp.unlock_refused);
        if self.press_ticks == 1 {
            self.refusals_at_press = refusals;
        }
        let done = match k.tg.action {
            Action::Lock => sp.locked,
            Action::Unlock => !sp.locked,
        };
        if done {
            self.next += 1;
            self.lift_from = k.l;
            self.phase = Phase::Raise;
        } else if refusals != self.refusals_at_press || self.press_ticks > 30 {
            self.lift_from = k.l;
            self.phase = Phase::Lift;
        }
        buttons
    }

    /// Lifts 0.4 m off a landing that did not take, then travels again.
    fn lift(&mut self, k: &Look) -> [f32; 3] {
        if k.l < self.lift_from - 0.4 {
            self.phase = Phase::Travel;
            self.aligned_ticks = 0;
        }
        [0.2 * k.v_h, 0.0, 0.0]
    }

    /// The travel levers for positioning: full towards the target as the cab's target
    /// display shows it, chosen once per approach and held.
    fn hold_towards(&mut self, e: [f32; 2]) -> [f32; 2] {
        let pick = |e: f32| if e > 0.0 { -1.0 } else { 1.0 };
        *self.dir.get_or_insert([pick(e[0]), pick(e[1])])
    }

    /// After the last target: hoist to travel height, travel over the park position with the
    /// swing damped, stop.
    fn go_park(&mut self, s: &Snapshot, lim: &Limits) -> [f32; 3] {
        let Some(park) = self.park else {
            self.phase = Phase::Done;
            return [0.0; 3];
        };
        if self.phase == Phase::Done {
            return [0.0; 3];
        }
        self.phase = Phase::Return;
        let st = &s.model;
        let (x, y, l) = (st.x(), st.y(), st.l());
        let v_h = s.hoist_speed_limit.max(0.1);
        let (v_tr, v_ga) = (lim.trolley.v_max, lim.gantry.v_max);
        let bottom = if s.spreader.locked { self.geo.bottom_loaded } else { self.geo.bottom_empty };
        let l_travel = self.geo.h - (self.geo.max_top + TRAVEL_CLEARANCE + bottom);
        let w = (lim.g / l.max(1.0)).sqrt();
        let p = s.payload;
        let chase =
            [2.0 * 0.7 * w * (p[0] - x - self.offset[0]), 2.0 * 0.7 * w * (p[1] - y - self.offset[1])];
        let e = [park[0] - x, park[1] - y];
        let high = l < l_travel + 0.3;
        let v = [
            profile(l - l_travel, v_h * 0.98, 0.35, 1.0),
            if high { (profile(e[0], v_tr * 0.98, 0.3, 0.6) + chase[0]).clamp(-v_tr, v_tr) } else { 0.0 },
            if high { (profile(e[1], v_ga * 0.98, 0.3, 0.6) + chase[1]).clamp(-v_ga, v_ga) } else { 0.0 },
        ];
        let swing = ((p[0] - x - self.offset[0]).powi(2) + (p[1] - y - self.offset[1]).powi(2)).sqrt();
        if high
            && e[0].abs() < 0.1
            && e[1].abs() < 0.1
            && st.xd().abs() < 0.02
            && st.yd().abs() < 0.02
            && swing < 0.1
        {
            self.phase = Phase::Done;
            return [0.0; 3];
        }
        [v[0] / v_h, v[1] / v_tr, v[2] / v_ga]
    }
}
