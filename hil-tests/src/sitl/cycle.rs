//! The SITL main job: a ship-to-shore cycle through the whole Controller, driven by the
//! scripted trainee, with scheduled events (faults, wind) and a summary.

use super::operator::{lever_for, Gains, Operator, SetDown, Target};
use super::rig::Rig;
use firmware::Config;
use model_core::State;
use protocol::CtrlMode;
use std::time::Instant;

/// Something that happens at a time in the run.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Instructor wind: mean [m/s], direction it blows towards [rad], gust intensity.
    Wind { mean: f32, dir: f32, gust: f32 },
    /// Instructor fault-injection bits (`protocol::inject`).
    Inject(u16),
    /// Open (true) or close the e-stop loop.
    EStop(bool),
    /// Press the reset button (100 ms).
    Reset,
    /// Lever wiring fault on an axis.
    Wiring(usize, crate::emu::adc::Wiring),
    /// Host heartbeat on/off.
    Heartbeat(bool),
    /// Bus faults.
    Bus(crate::emu::bus::BusFaults),
    /// Emulated tick execution time [µs] (above 1000 is an overrun).
    TickCost(u32),
}

/// A timed action.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Simulated time [s].
    pub t: f64,
    /// What.
    pub action: Action,
}

/// Lever time series (replaces the trainee): rows of (t, hoist, trolley, gantry) demands.
pub type LeverSeries = Vec<[f32; 4]>;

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
    /// Timed events.
    pub events: Vec<Event>,
    /// Stop after this long at the latest [s].
    pub max_time: f64,
}

/// Trolley at the vessel: the 40 ft box is picked from the hold at x = 45 m.
pub const VESSEL_X: f32 = 45.0;
/// The truck lane under the portal, landside.
pub const TRUCK_X: f32 = 5.0;

impl CycleSetup {
    /// The default ship-to-shore cycle: spreader over the vessel at x = 45 m (rope 20 m),
    /// lower onto the box (rope 30 m), hoist to travel height, travel landside, lower onto
    /// the truck at x = 5 m (rope 28 m), hoist and return over the vessel (rope 20 m). Calm
    /// air. The model's payload (box + spreader) hangs throughout: there is no landing
    /// contact yet, so the mass is constant and "set down" means stopped just above.
    pub fn default_cycle() -> Self {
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
            events: Vec::new(),
            max_time: 900.0,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct CycleSummary {
    /// Time from Ready to the last set-down [s].
    pub cycle_time: f64,
    /// Set-downs.
    pub set_downs: Vec<SetDown>,
    /// All targets done.
    pub completed: bool,
    /// Largest swing angle √(φ² + θ²) [rad].
    pub max_swing: f32,
    /// Largest rope tension [N].
    pub tension_peak: f32,
    /// Cylinder travel used (lowest, highest) [m].
    pub cyl_travel: (f32, f32),
    /// Ticks run.
    pub ticks: u64,
    /// Overruns counted by the Controller.
    pub overruns: u32,
    /// Watchdog bites.
    pub watchdog_bites: u64,
    /// Host CPU time per tick, whole rig [ns].
    pub host_ns_per_tick: f64,
    /// Wall time of the run [s].
    pub wall: f64,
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

/// Target clock [Hz] for the CPU-load figure.
pub const M4F_HZ: f64 = 168e6;

impl CycleSummary {
    /// The summary table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let mut row = |k: &str, v: String| s.push_str(&format!("  {k:<28} {v}\n"));
        row("cycle time", format!("{:.1} s (Ready → last set-down)", self.cycle_time));
        let settled = self.set_downs.iter().filter(|d| !d.timed_out).count();
        row(
            "completed",
            format!("{} ({} set-downs, {settled} settled on target)", self.completed, self.set_downs.len()),
        );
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
            "host time per tick",
            format!(
                "{:.2} µs  ({:.0}× real time)",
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

fn apply(rig: &mut Rig, a: &Action) {
    match a {
        Action::Wind { mean, dir, gust } => {
            let c = rig.host.instructor();
            c.wind_mean = *mean;
            c.wind_dir = *dir;
            c.gust = *gust;
        }
        Action::Inject(bits) => rig.host.instructor().fault_inject = *bits,
        Action::EStop(open) => rig.hw.inputs.estop_closed.set(!open),
        Action::Reset => {
            rig.press_reset();
        }
        Action::Wiring(axis, w) => rig.hw.levers.set_wiring(*axis, *w),
        Action::Heartbeat(on) => rig.host.heartbeat = *on,
        Action::Bus(f) => rig.hw.bus.set_faults(*f),
        Action::TickCost(us) => rig.hw.clock.set_tick_cost(*us),
    }
}

fn series_at(s: &LeverSeries, t: f64) -> [f32; 3] {
    let t = t as f32;
    match s.iter().position(|r| r[0] > t) {
        Some(0) => [s[0][1], s[0][2], s[0][3]],
        Some(i) => {
            let (a, b) = (s[i - 1], s[i]);
            let f = (t - a[0]) / (b[0] - a[0]).max(1e-6);
            [a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * (b[3] - a[3])]
        }
        None => s.last().map_or([0.0; 3], |r| [r[1], r[2], r[3]]),
    }
}

/// Runs a setup; `each_tick` sees the rig after every tick (CSV, progress, recording).
pub fn run(setup: &CycleSetup, mut each_tick: impl FnMut(&Rig)) -> Result<(Rig, CycleSummary), String> {
    let mut rig = Rig::new(setup.cfg, setup.seed).map_err(|e| format!("crane parameters: {e:?}"))?;
    rig.host.instructor();
    let mut op = Operator::new(setup.targets.clone(), setup.gains);
    let mut events = setup.events.clone();
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    let mut ev = events.into_iter().peekable();
    let mut sum = CycleSummary::default();
    let mut ready_at: Option<f64> = None;
    let lim = *rig.c.limits();
    let cal = setup.cfg.levers;
    let max_ticks = (setup.max_time * 1000.0) as u64;
    let mut cpu = std::time::Duration::ZERO;
    let wall = Instant::now();
    let mut tail = 0u64;
    while rig.c.ticks() < max_ticks {
        while ev.peek().is_some_and(|e| e.t <= rig.time()) {
            if let Some(e) = ev.next() {
                apply(&mut rig, &e.action);
            }
        }
        let t0 = Instant::now();
        rig.step();
        cpu += t0.elapsed();
        let s = *rig.snap();
        if ready_at.is_none() && s.mode == CtrlMode::Ready {
            ready_at = Some(rig.time());
        }
        match &setup.levers {
            Some(series) => {
                for (i, p) in series_at(series, rig.time()).iter().enumerate() {
                    rig.hw.levers.set_position(i, *p);
                }
            }
            // The trainee looks and moves every 10 ms once the cab is Ready.
            None if ready_at.is_some() && rig.c.ticks() % 10 == 0 => {
                let d = op.decide(&s, &lim, rig.c.ticks());
                for (i, v) in d.iter().enumerate() {
                    rig.hw.levers.set_demand(i, lever_for(&cal[i], *v));
                }
            }
            None => {}
        }
        sum.max_swing = sum.max_swing.max((s.model[6] * s.model[6] + s.model[8] * s.model[8]).sqrt());
        sum.tension_peak = sum.tension_peak.max(s.tension);
        each_tick(&rig);
        let done = if setup.levers.is_some() { false } else { op.finished() };
        if done {
            // Let the drives stop and the brakes set before ending.
            tail += 1;
            if tail > 3000 {
                break;
            }
        }
    }
    let s = *rig.snap();
    sum.set_downs = op.done.clone();
    sum.completed = op.finished() && setup.levers.is_none();
    sum.cycle_time = match (ready_at, sum.set_downs.last()) {
        (Some(r), Some(d)) => d.t - r,
        _ => 0.0,
    };
    sum.cyl_travel = rig.hw.servo.travel();
    sum.ticks = rig.c.ticks();
    sum.overruns = s.counters.overruns;
    sum.watchdog_bites = rig.watchdog_bites;
    sum.host_ns_per_tick = cpu.as_nanos() as f64 / sum.ticks.max(1) as f64;
    sum.wall = wall.elapsed().as_secs_f64();
    sum.final_mode = Some(s.mode);
    sum.final_faults = s.faults;
    sum.seq_missing = rig.host.report.seq_missing;
    sum.status_frames = rig.host.report.status_frames;
    Ok((rig, sum))
}
