//! The SITL main job: a ship-to-shore cycle through the whole Controller, driven by the
//! scripted trainee, with scheduled events (faults, wind) and a summary.

use super::expert::{self, DrillTarget, Expert, Geometry};
use super::operator::{lever_for, Gains, Operator, SetDown, Target};
use super::rig::Rig;
use firmware::Bay;
use firmware::Config;
use firmware::MoveScore;
use model_core::{State, Support};
use protocol::CtrlMode;
use protocol::MoveKind;
use std::time::Instant;

/// Something that happens at a time in the run.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Instructor wind: mean [m/s], direction it blows towards \[rad\], gust intensity.
    Wind { mean: f32, dir: f32, gust: f32 },
    /// Instructor fault-injection bits (`protocol::inject`).
    Inject(u16),
    /// Open (true) or close the e-stop loop.
    EStop(bool),
    /// Press the reset button (100 ms).
    Reset,
    /// Reset button pressed (true) or released.
    ResetButton(bool),
    /// Key switch on/off.
    Key(bool),
    /// Instructor freeze on/off.
    Freeze(bool),
    /// The e-stop loop opens for `open_ms` every `period_ms` during `duration` \[s\] (a loose
    /// contact).
    EStopChatter { duration: f64, open_ms: u32, period_ms: u32 },
    /// The tick at this time is stalled \[µs\].
    Stall(u64),
    /// A node floods the bus with garbage at `id` for `duration` \[s\].
    Flood { id: u16, len: u8, duration: f64, period_us: u64 },
    /// Servo drive and cylinder faults.
    Servo(ServoAction),
    /// Lever wiring fault on an axis.
    Wiring(usize, crate::emu::adc::Wiring),
    /// Host heartbeat on/off.
    Heartbeat(bool),
    /// Bus faults.
    Bus(crate::emu::bus::BusFaults),
    /// Emulated tick execution time \[µs\] (above 1000 is an overrun).
    TickCost(u32),
    /// Instructor assists on/off.
    Assists(firmware::AssistSet),
}

/// Servo drive and cylinder faults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ServoAction {
    /// Jammed (true) or free.
    Jam(bool),
    /// What the feedback reports.
    Feedback(crate::emu::servo::FeedbackFault),
    /// The drive's ready signal (false: a drive fault, the drive stops).
    Ready(bool),
}

/// Expands the actions that take time (reset press, e-stop chatter) into level changes.
pub fn expand(events: &[Event]) -> Vec<Event> {
    let mut out = Vec::with_capacity(events.len());
    for e in events {
        match e.action {
            Action::Reset => {
                out.push(Event { t: e.t, action: Action::ResetButton(true) });
                out.push(Event { t: e.t + 0.1, action: Action::ResetButton(false) });
            }
            Action::EStopChatter { duration, open_ms, period_ms } => {
                let period = f64::from(period_ms.max(1)) * 1e-3;
                let n = (duration / period).ceil() as u64;
                for k in 0..n {
                    let t = e.t + k as f64 * period;
                    out.push(Event { t, action: Action::EStop(true) });
                    out.push(Event { t: t + f64::from(open_ms) * 1e-3, action: Action::EStop(false) });
                }
            }
            _ => out.push(e.clone()),
        }
    }
    out
}

/// A timed action.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Simulated time \[s\].
    pub t: f64,
    /// What.
    pub action: Action,
}

/// Lever time series (replaces the trainee): rows of (t, hoist, trolley, gantry) demands.
pub type LeverSeries = Vec<[f32; 4]>;

/// How a lever series is read between its rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Between {
    /// Linear between rows.
    #[default]
    Interpolate,
    /// Each row held until the next.
    Hold,
}

/// A run's setup.
#[derive(Clone, Debug)]
pub struct CycleSetup {
    /// Controller configuration.
    pub cfg: Config,
    /// Seed of lever noise, bus faults and gusts.
    pub seed: u64,
    /// Trainee targets (ignored with `levers`).
    pub targets: Vec<Target>,
    /// Trainee style.
    pub gains: Gains,
    /// Scripted lever positions instead of the trainee.
    pub levers: Option<LeverSeries>,
    /// How `levers` is read between rows.
    pub between: Between,
    /// Where the seat cylinder stands at power-up [m from neutral].
    pub servo_start: f32,
    /// The expert instead of the trainee: lock/unlock targets in the bay of `cfg`, and where
    /// to park afterwards.
    pub expert: Option<ExpertPlan>,
    /// Timed events.
    pub events: Vec<Event>,
    /// Stop after this long at the latest \[s\].
    pub max_time: f64,
    /// Time the Controller's tick apart from the rest of the loop (two fenced cycle-counter
    /// reads per tick).
    pub time_controller: bool,
}

/// What the expert is to do.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpertPlan {
    /// Targets in order.
    pub targets: Vec<DrillTarget>,
    /// Park position (x, y) after the last target.
    pub park: Option<[f32; 2]>,
    /// Fly with the Controller's assists (switch them on with [`Action::Assists`]).
    pub assists: bool,
}

/// Top of the vessel's hatch covers \[m\].
pub const HATCH_TOP: f32 = 10.0;
/// Truck chassis bed height \[m\].
pub const CHASSIS_TOP: f32 = 1.5;

/// Trolley at the vessel: the 40 ft box is picked from the hold at x = 45 m.
pub const VESSEL_X: f32 = 45.0;
/// The truck lane under the portal, landside.
pub const TRUCK_X: f32 = 5.0;

impl CycleSetup {
    /// The default ship-to-shore cycle, flown by the expert: the empty spreader starts over
    /// the vessel (x = 45 m, rope 16 m), lands on the 40 ft box standing on the hatch cover
    /// (top 10 m) and locks, hoists to travel height, travels landside, sets the box down on
    /// the truck chassis in lane 1 (x = 5 m, bed 1.5 m) and unlocks, then returns over the
    /// vessel. Calm air. Two scored moves: the pick and the place.
    pub fn default_cycle() -> Self {
        let p = model_core::Params::default_crane();
        let (w, len, h) = (p.payload.width as f32, p.payload.length as f32, p.payload.height as f32);
        let footprint = |x: f32, y: f32, top: f32, container: bool| Support {
            x: [x - w / 2.0, x + w / 2.0],
            y: [y - len / 2.0, y + len / 2.0],
            top,
            container,
        };
        let mut bay = Bay::empty();
        let boxes = [
            Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false },
            Support { x: [30.0, 60.0], y: [20.0, 80.0], top: HATCH_TOP, container: false },
            footprint(VESSEL_X, 50.0, HATCH_TOP + h, true),
            Support {
                x: [TRUCK_X - 1.3, TRUCK_X + 1.3],
                y: [43.0, 57.0],
                top: CHASSIS_TOP,
                container: false,
            },
        ];
        for b in boxes {
            // Four boxes into a 24-box layout, all valid: cannot fail.
            let _ = bay.push_support(b);
        }
        let targets = vec![
            DrillTarget { x: VESSEL_X, y: 50.0, top: HATCH_TOP + h, action: expert::Action::Lock },
            DrillTarget { x: TRUCK_X, y: 50.0, top: CHASSIS_TOP, action: expert::Action::Unlock },
        ];
        for t in &targets {
            let _ = bay.push_target([t.x, t.y]);
        }
        let mut s = Self::trainee_cycle();
        s.cfg.initial = State::at_rest(VESSEL_X, 50.0, 16.0);
        s.cfg.bay = bay;
        s.cfg.loaded = false;
        s.expert = Some(ExpertPlan { targets, park: Some([VESSEL_X, 50.0]), assists: false });
        s
    }

    /// A shift: the default cycle's box shuttled vessel → truck → truck pick → vessel by the
    /// expert until `minutes` are up (the run ends at `max_time`, mid-move if need be) or the
    /// 16 moves the bay can list are done (about 17 minutes).
    pub fn shift(minutes: f64) -> Self {
        let mut s = Self::default_cycle();
        let h = s.cfg.params.payload.height as f32;
        if let Some(plan) = s.expert.as_mut() {
            let (pick_vessel, place_truck) = (plan.targets[0], plan.targets[1]);
            let pick_truck =
                DrillTarget { top: place_truck.top + h, action: expert::Action::Lock, ..place_truck };
            let place_vessel =
                DrillTarget { top: pick_vessel.top - h, action: expert::Action::Unlock, ..pick_vessel };
            plan.targets = [pick_vessel, place_truck, pick_truck, place_vessel].repeat(4);
            plan.park = None;
            // The Controller's bay lists the same targets.
            let mut bay = Bay::empty();
            for b in s.cfg.bay.layout.supports() {
                let _ = bay.push_support(*b);
            }
            for t in &plan.targets {
                // 16 targets into a 16-target list: cannot fail.
                let _ = bay.push_target([t.x, t.y]);
            }
            s.cfg.bay = bay;
        }
        s.max_time = minutes * 60.0;
        s
    }

    /// The trainee's cycle without a bay (no landing): spreader over the vessel at x = 45 m
    /// (rope 20 m), lower to the box (rope 30 m), hoist to travel height, travel landside,
    /// lower to the truck at x = 5 m (rope 28 m), hoist and return over the vessel (rope
    /// 20 m). The payload (box + spreader) hangs throughout; "set down" means stopped just
    /// above the target with the swing settled. Scenario files start from it.
    pub fn trainee_cycle() -> Self {
        let mut cfg = Config::default_crane();
        cfg.initial = State::at_rest(VESSEL_X, 50.0, 20.0);
        let t = |name: &str, x, l| Target { name: name.into(), x, l };
        CycleSetup {
            cfg,
            seed: 1,
            targets: vec![
                t("pick@vessel", VESSEL_X, 30.0),
                t("set@truck", TRUCK_X, 28.0),
                t("return", VESSEL_X, 20.0),
            ],
            gains: Gains::default(),
            levers: None,
            between: Between::Interpolate,
            servo_start: 0.0,
            expert: None,
            events: Vec::new(),
            max_time: 900.0,
            time_controller: false,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct CycleSummary {
    /// Time from Ready to the last set-down \[s\].
    pub cycle_time: f64,
    /// Set-downs (trainee).
    pub set_downs: Vec<SetDown>,
    /// Scored moves (the Controller's MoveScore, picks and places).
    pub moves: Vec<MoveScore>,
    /// Lock and unlock requests the Controller refused.
    pub refused: u32,
    /// Largest penetration into a support \[m\].
    pub max_penetration: f32,
    /// All targets done.
    pub completed: bool,
    /// Largest swing angle √(φ² + θ²) \[rad\].
    pub max_swing: f32,
    /// Largest rope tension \[N\].
    pub tension_peak: f32,
    /// Cylinder travel used (lowest, highest) \[m\].
    pub cyl_travel: (f32, f32),
    /// Ticks run.
    pub ticks: u64,
    /// Overruns counted by the Controller.
    pub overruns: u32,
    /// Watchdog bites.
    pub watchdog_bites: u64,
    /// Host CPU time per tick of the whole loop: Controller, emulated cab, host decoding,
    /// operator and the caller's per-tick work (CSV, candump) \[ns\].
    pub host_ns_per_tick: f64,
    /// Wall time of the run \[s\].
    pub wall: f64,
    /// The Controller's tick's share of the loop's time, with `time_controller`.
    pub controller_share: Option<f64>,
    /// Final state and faults.
    pub final_mode: Option<CtrlMode>,
    /// Faults latched at the end.
    pub final_faults: u16,
    /// State broadcast cycles missing on the host side.
    pub seq_missing: u64,
    /// Status frames received by the host.
    pub status_frames: u64,
}

/// Instructions of one full Controller tick on the Cortex-M4F (mean, worst), as counted
/// under QEMU for the scripted move of hil-tests/qemu and blessed in its expected file.
pub fn m4f_tick_instructions() -> Option<(u64, u64)> {
    let text = include_str!("../../qemu/expected/controller.txt");
    let line = text.lines().find(|l| l.starts_with("full-tick insns"))?;
    let field = |k: &str| line.split_whitespace().skip_while(|w| *w != k).nth(1)?.parse().ok();
    Some((field("mean")?, field("max")?))
}

/// Target clock \[Hz\] for the CPU-load figure.
pub const M4F_HZ: f64 = 168e6;

impl CycleSummary {
    /// CPU time of the run's loop \[s\].
    pub fn cpu_s(&self) -> f64 {
        self.host_ns_per_tick * self.ticks as f64 * 1e-9
    }
    /// The Controller's ticks' part of it \[s\] (their share of the run's cycles), with
    /// `time_controller`.
    pub fn controller_cpu_s(&self) -> Option<f64> {
        self.controller_share.map(|s| s * self.cpu_s())
    }
    /// The summary table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let mut row = |k: &str, v: String| s.push_str(&format!("  {k:<28} {v}\n"));
        if self.moves.is_empty() {
            row("cycle time", format!("{:.1} s (Ready → last set-down)", self.cycle_time));
            let settled = self.set_downs.iter().filter(|d| !d.timed_out).count();
            row(
                "completed",
                format!(
                    "{} ({} set-downs, {settled} settled on target)",
                    self.completed,
                    self.set_downs.len()
                ),
            );
        } else {
            row("cycle time", format!("{:.1} s (Ready → parked after the last move)", self.cycle_time));
            row(
                "completed",
                format!(
                    "{} ({} moves scored, {} lock/unlock refusals, max penetration {:.2} mm)",
                    self.completed,
                    self.moves.len(),
                    self.refused,
                    self.max_penetration * 1e3
                ),
            );
        }
        for m in &self.moves {
            row(&format!("  {}", move_kind(m)), move_line(m));
        }
        for d in &self.set_downs {
            row(
                &format!("  {}", d.name),
                format!(
                    "t {:7.1} s  pos err {:+.3} m  rope err {:+.3} m  residual swing {:.3} m{}",
                    d.t,
                    d.pos_err,
                    d.l_err,
                    d.swing,
                    if d.timed_out { "  (settle timed out)" } else { "" }
                ),
            );
        }
        row("max swing", format!("{:.4} rad ({:.2}°)", self.max_swing, self.max_swing.to_degrees()));
        row("tension peak", format!("{:.1} kN", self.tension_peak / 1e3));
        row("cylinder stroke used", format!("{:+.4} … {:+.4} m", self.cyl_travel.0, self.cyl_travel.1));
        row("ticks", format!("{} ({:.1} s simulated)", self.ticks, self.ticks as f64 * 1e-3));
        row("overruns", format!("{}  watchdog bites {}", self.overruns, self.watchdog_bites));
        row(
            "bus",
            format!("{} status frames, {} broadcast cycles missing", self.status_frames, self.seq_missing),
        );
        row(
            "host CPU per tick",
            format!(
                "{:.2} µs  ({:.0}× real time; the whole loop: Controller, emulated cab, host, operator, outputs)",
                self.host_ns_per_tick / 1e3,
                1e6 / self.host_ns_per_tick.max(1e-9)
            ),
        );
        if let Some((mean, max)) = m4f_tick_instructions() {
            // At one cycle per instruction: a lower bound (VDIV/VSQRT take 14 cycles).
            let load = |n: u64| n as f64 / M4F_HZ * 1e3 * 100.0;
            row(
                "target CPU load per tick",
                format!(
                    "≥ {:.1} % mean, ≥ {:.1} % worst of 1 ms at 168 MHz ({mean} / {max} M4F instructions, QEMU count)",
                    load(mean),
                    load(max)
                ),
            );
        }
        row(
            "end state",
            format!(
                "{:?}, faults {}",
                self.final_mode.unwrap_or(CtrlMode::PowerOn),
                Rig::fault_names(self.final_faults)
            ),
        );
        s
    }
}

/// "pick" or "place".
pub fn move_kind(m: &MoveScore) -> &'static str {
    if m.kind == MoveKind::Pick {
        "pick"
    } else {
        "place"
    }
}

/// One move's score on a line.
pub fn move_line(m: &MoveScore) -> String {
    format!(
        "t {:7.1} s  cycle {:5.1} s  max swing {:.4} rad  residual {:.4} rad  landing {:.3} m/s{}  align {}  attempts {}  collisions {}",
        m.t_end,
        m.cycle_time,
        m.max_swing,
        m.residual_swing,
        m.landing_speed,
        if m.hard_landing { " HARD" } else { "" },
        m.align_error.map_or("-".into(), |e| format!("{:.1} mm", e * 1e3)),
        m.attempts,
        m.collisions
    )
}

/// Applies one action to the rig (instructor actions to the emulated host's console).
pub fn apply(rig: &mut Rig, a: &Action) {
    match a {
        Action::Wind { mean, dir, gust } => {
            let c = rig.host.instructor();
            c.wind_mean = *mean;
            c.wind_dir = *dir;
            c.gust = *gust;
        }
        Action::Inject(bits) => rig.host.instructor().fault_inject = *bits,
        Action::EStop(open) => rig.hw.inputs.estop_closed.set(!open),
        // Expanded by `expand`; a bare one is a press.
        Action::Reset => rig.hw.inputs.reset.set(true),
        Action::ResetButton(on) => rig.hw.inputs.reset.set(*on),
        Action::Key(on) => rig.hw.inputs.key.set(*on),
        Action::Freeze(on) => rig.host.instructor().freeze = *on,
        Action::EStopChatter { .. } => {}
        Action::Stall(us) => rig.hw.clock.stall(*us),
        Action::Flood { id, len, duration, period_us } => {
            let from_us = rig.now_us();
            let until_us = from_us + (duration * 1e6) as u64;
            let f = crate::emu::bus::Flood { id: *id, len: *len, from_us, until_us, period_us: *period_us };
            rig.hw.bus.set_flood(Some(f));
        }
        Action::Servo(ServoAction::Jam(on)) => rig.hw.servo.set_jammed(*on),
        Action::Servo(ServoAction::Feedback(f)) => rig.hw.servo.set_feedback(*f),
        Action::Servo(ServoAction::Ready(on)) => rig.hw.servo.set_drive_fault(!on),
        Action::Wiring(axis, w) => rig.hw.levers.set_wiring(*axis, *w),
        Action::Heartbeat(on) => rig.host.heartbeat = *on,
        Action::Bus(f) => rig.hw.bus.set_faults(*f),
        Action::TickCost(us) => rig.hw.clock.set_tick_cost(*us),
        Action::Assists(a) => {
            rig.host.instructor().assists = a.bits();
        }
    }
}

/// The series' lever positions at `t` \[s\].
pub fn series_at(s: &LeverSeries, between: Between, t: f64) -> [f32; 3] {
    let t = t as f32;
    match s.iter().position(|r| r[0] > t) {
        Some(0) => [s[0][1], s[0][2], s[0][3]],
        Some(i) if between == Between::Hold => [s[i - 1][1], s[i - 1][2], s[i - 1][3]],
        Some(i) => {
            let (a, b) = (s[i - 1], s[i]);
            let f = (t - a[0]) / (b[0] - a[0]).max(1e-6);
            [a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * (b[3] - a[3])]
        }
        None => s.last().map_or([0.0; 3], |r| [r[1], r[2], r[3]]),
    }
}

/// The Controller refused the run's crane parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CraneRefused(pub model_core::ParamError);

impl std::fmt::Display for CraneRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "crane parameters: {:?}", self.0)
    }
}

impl std::error::Error for CraneRefused {}

/// Runs a setup; `each_tick` sees the rig after every tick (CSV, progress, recording).
pub fn run(setup: &CycleSetup, mut each_tick: impl FnMut(&Rig)) -> Result<(Rig, CycleSummary), CraneRefused> {
    let mut rig = Rig::new(setup.cfg, setup.seed).map_err(CraneRefused)?;
    rig.hw.servo.force_position(setup.servo_start);
    rig.host.instructor();
    let mut op = Operator::new(setup.targets.clone(), setup.gains);
    let mut expert = setup.expert.as_ref().map(|plan| expert_for(plan, setup));
    let mut moves = 0;
    let mut finished_at: Option<f64> = None;
    let mut events = expand(&setup.events);
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    let mut ev = events.into_iter().peekable();
    let mut sum = CycleSummary::default();
    let mut ready_at: Option<f64> = None;
    let lim = *rig.c.limits();
    let cal = setup.cfg.levers.into_array();
    let max_ticks = (setup.max_time * 1000.0) as u64;
    let debug = std::env::var_os("SITL_DEBUG").is_some();
    // The loop is timed as a whole; only with `time_controller` is the tick timed apart.
    if setup.time_controller {
        rig.time_controller();
    }
    let cpu0 = crate::cpu::thread_time();
    let cycles0 = crate::cpu::cycles();
    let wall = Instant::now();
    let mut tail = 0u64;
    while rig.c.ticks() < max_ticks {
        while ev.peek().is_some_and(|e| e.t <= rig.time()) {
            if let Some(e) = ev.next() {
                apply(&mut rig, &e.action);
            }
        }
        rig.step();
        let s = rig.snap();
        if ready_at.is_none() && s.mode == CtrlMode::Ready {
            ready_at = Some(rig.time());
        }
        if s.moves != moves {
            moves = s.moves;
            sum.moves.extend(s.last_score);
        }
        if let Some(c) = rig.c.model().contact().clearance {
            sum.max_penetration = sum.max_penetration.max(-c);
        }
        let look = ready_at.is_some() && rig.c.ticks() % 10 == 0;
        match (&setup.levers, expert.as_mut()) {
            (Some(series), _) => {
                for (i, p) in series_at(series, setup.between, rig.time()).iter().enumerate() {
                    rig.hw.levers.set_position(i, *p);
                }
            }
            // The expert and the trainee look and move every 10 ms once the cab is Ready;
            // the expert's buttons are held between looks.
            (None, Some(ex)) if look => {
                let display = rig.c.travel_assists().map(|t| t.error());
                let (d, (lock, unlock)) = ex.decide(s, display, &lim, 0.01);
                for (i, v) in d.iter().enumerate() {
                    rig.hw.levers.set_demand(i, lever_for(&cal[i], *v));
                }
                rig.hw.inputs.lock.set(lock);
                rig.hw.inputs.unlock.set(unlock);
                if debug && rig.c.ticks() % 2000 == 0 {
                    debug_line(rig.time(), ex, s);
                }
            }
            (None, None) if look => {
                let d = op.decide(s, &lim, rig.c.ticks());
                for (i, v) in d.iter().enumerate() {
                    rig.hw.levers.set_demand(i, lever_for(&cal[i], *v));
                }
            }
            _ => {}
        }
        sum.max_swing =
            sum.max_swing.max((s.model.phi() * s.model.phi() + s.model.theta() * s.model.theta()).sqrt());
        sum.tension_peak = sum.tension_peak.max(s.tension);
        each_tick(&rig);
        let done = match (&setup.levers, &expert) {
            (Some(_), _) => false,
            (None, Some(ex)) => ex.finished(),
            (None, None) => op.finished(),
        };
        if done {
            finished_at.get_or_insert(rig.time());
            // Let the drives stop and the brakes set before ending.
            tail += 1;
            if tail > 3000 {
                break;
            }
        }
    }
    let timing = (cpu0, cycles0, wall);
    summarize(&mut sum, &rig, setup, (&op, expert.as_ref()), (ready_at, finished_at), timing);
    Ok((rig, sum))
}

/// The expert of `plan`, for the crane and bay of `setup`.
fn expert_for(plan: &ExpertPlan, setup: &CycleSetup) -> Expert {
    let p = &setup.cfg.params;
    let geo = Geometry {
        h: p.structure.suspension_height as f32,
        bottom_empty: p.contact.spreader_height as f32,
        bottom_loaded: (p.contact.spreader_height + p.payload.height) as f32,
        max_top: setup.cfg.bay.layout.max_top(),
    };
    let e = Expert::new(plan.targets.clone(), geo);
    let e = if plan.assists { e.with_assists() } else { e };
    match plan.park {
        Some(k) => e.with_park(k),
        None => e,
    }
}

/// `SITL_DEBUG`'s line: the expert's phase, the crane and the spreader.
fn debug_line(t: f64, ex: &Expert, s: &firmware::Snapshot) {
    let m = &s.model;
    eprintln!(
        "t {:6.1} {:>6} x {:7.3} y {:7.3} l {:6.3} P {:7.3} {:7.3} {:6.3} landed {} slack {} err {:?}",
        t,
        ex.phase(),
        m.x(),
        m.y(),
        m.l(),
        s.payload[0],
        s.payload[1],
        s.payload[2],
        s.landed,
        s.slack,
        s.spreader.align_err
    );
}

/// The summary's end of run: completion and cycle time by who flew, the rig's counters,
/// the host's cost per tick since `timing` (thread CPU, cycles, wall clock at the start).
fn summarize(
    sum: &mut CycleSummary,
    rig: &Rig,
    setup: &CycleSetup,
    (op, expert): (&Operator, Option<&Expert>),
    (ready_at, finished_at): (Option<f64>, Option<f64>),
    (cpu0, cycles0, wall): (std::time::Duration, u64, Instant),
) {
    let s = *rig.snap();
    sum.set_downs = op.done.clone();
    sum.refused = u32::from(s.spreader.lock_refused) + u32::from(s.spreader.unlock_refused);
    match expert {
        Some(ex) => {
            sum.completed = ex.finished() && setup.levers.is_none();
            sum.cycle_time = match (ready_at, finished_at) {
                (Some(r), Some(f)) => f - r,
                _ => 0.0,
            };
        }
        None => {
            sum.completed = op.finished() && setup.levers.is_none();
            sum.cycle_time = match (ready_at, sum.set_downs.last()) {
                (Some(r), Some(d)) => d.t - r,
                _ => 0.0,
            };
        }
    }
    sum.cyl_travel = rig.hw.servo.travel();
    sum.ticks = rig.c.ticks();
    sum.overruns = s.counters.overruns;
    sum.watchdog_bites = rig.watchdog_bites;
    let loop_cycles = crate::cpu::cycles().wrapping_sub(cycles0);
    let cpu = crate::cpu::thread_time().saturating_sub(cpu0);
    sum.controller_share = rig.controller_cycles().map(|c| c as f64 / loop_cycles.max(1) as f64);
    sum.host_ns_per_tick = cpu.as_nanos() as f64 / sum.ticks.max(1) as f64;
    sum.wall = wall.elapsed().as_secs_f64();
    sum.final_mode = Some(s.mode);
    sum.final_faults = s.faults;
    sum.seq_missing = rig.host.report.seq_missing;
    sum.status_frames = rig.host.report.status_frames;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_the_controller_apart_changes_nothing_and_gives_a_share_of_the_loop() {
        let plain = CycleSetup::shift(1.0);
        let timed = CycleSetup { time_controller: true, ..plain.clone() };
        let (_, a) = run(&plain, |_| {}).unwrap();
        let (_, b) = run(&timed, |_| {}).unwrap();
        assert_eq!(
            (a.ticks, a.moves.len(), a.max_swing.to_bits()),
            (b.ticks, b.moves.len(), b.max_swing.to_bits())
        );
        assert_eq!(a.controller_share, None);
        // The emulated cab, host and expert do real work besides the tick: the tick's share is well inside (0, 1) unless the thread is
        // descheduled for most of the ~60 ms run.
        let share = b.controller_share.unwrap();
        assert!(share > 0.3 && share < 0.98, "{share}");
    }
}
