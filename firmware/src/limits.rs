//! The one table of ratings and limits the crane logic works to.
//!
//! Facts that live in model-core's [`Params`] (rated speeds, n0_max, κ, travel ranges, rated
//! load, masses) are derived from it in [`Limits::from_params`]; the rest (ramps, zones,
//! timings, thresholds) are ours and written here once. Everything is f32, ready for the tick.

use crate::Limit;
use model_core::Params;

/// Overruns within [`Limits::overrun_rate_window_ticks`] that are still no timing fault: 1 %
/// of a second's ticks.
pub const OVERRUN_RATE_MAX: usize = 10;

/// Ratings and limits of one travel mechanism (also the hoist, in its own sense).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// Motor rpm per m/s (κ), in the drive's positive sense.
    pub kappa: f32,
    /// Largest n0 the drive accepts [rpm].
    pub n0_max: f32,
    /// Largest speed reference [m/s]: the rated speed, clamped to what n0_max allows.
    pub v_max: f32,
    /// Acceleration and deceleration ramp of the reference [m/s²].
    pub ramp: f32,
    /// Motor characteristic slope k [N·m/rpm].
    pub k: f32,
    /// Lower and upper end of travel: final limit switches [m].
    pub final_lo: f32,
    /// Upper final limit [m].
    pub final_hi: f32,
    /// Operational stop points: motion towards an end is stopped here [m].
    pub stop_lo: f32,
    /// Upper stop point [m].
    pub stop_hi: f32,
    /// Length of the slowdown zone before each stop point [m].
    pub slowdown_len: f32,
    /// Speed limit inside a slowdown zone [m/s].
    pub slowdown_speed: f32,
}

/// Everything the crane logic checks against. Build with [`Limits::from_params`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Hoist; its coordinate is the rope length l (small = top), speed positive = hoisting up.
    pub hoist: Axis,
    /// Trolley, coordinate x.
    pub trolley: Axis,
    /// Gantry, coordinate y.
    pub gantry: Axis,
    /// Hoist speed limit with an empty spreader [m/s] (`hoist.v_max` is at rated load).
    pub hoist_v_empty: f32,
    /// Hoist load torque factor c_h = r/(jη) \[m\], for load compensation.
    pub hoist_load_factor: f32,
    /// Hoisting speed while the spreader stands on a support or the rope is slack [m/s]: the
    /// rope takes the load up slowly (the lift-off load factor grows with the speed).
    pub hoist_creep: f32,
    /// Spreader mass \[kg\]: the load cell's tare.
    pub spreader_mass: f32,
    /// Rated load under the spreader \[kg\].
    pub rated_load: f32,
    /// Gravity [m/s²].
    pub g: f32,
    /// Overload when the load exceeds this fraction of rated load.
    pub overload_ratio: f32,
    /// Overload clears below this fraction of rated load.
    pub overload_clear_ratio: f32,
    /// Ticks the load must stay above (below) the threshold to set (clear) overload:
    /// filters the tension peaks of hoist starts and swing.
    pub overload_ticks: u32,
    /// Operating wind limit, mean speed [m/s].
    pub wind_limit: f32,
    /// Wind alarm clears below this mean speed [m/s].
    pub wind_clear: f32,
    /// Speed under which a mechanism counts as standing still [m/s].
    pub standstill_speed: f32,
    /// Time from a demand to the brake being open (drive builds torque first) \[ticks\].
    pub brake_release_ticks: u32,
    /// Time at standstill with no demand before the brake is set \[ticks\].
    pub brake_set_ticks: u32,
    /// E-stop re-close time \[ticks\]: the first open sample of the loop latches the e-stop; a
    /// reset needs the loop closed for this many samples.
    pub estop_reclose_ticks: u32,
    /// Reset and key input debounce \[ticks\].
    pub input_debounce_ticks: u32,
    /// Host heartbeat timeout \[ticks\].
    pub heartbeat_timeout_ticks: u32,
    /// Overrunning ticks within [`Limits::overrun_window_ticks`] that latch the timing fault.
    pub overrun_fault_count: u32,
    /// Window over which overruns are counted \[ticks\].
    pub overrun_window_ticks: u32,
    /// More than `OVERRUN_RATE_MAX` overruns within this window latch the timing fault
    /// (periodic overruns, too sparse for the short window) \[ticks\].
    pub overrun_rate_window_ticks: u32,
    /// A tick, or a gap between tick starts, longer than this latches the timing fault at
    /// once \[µs\].
    pub long_tick_us: u32,
    /// Ticks a lever must read zero before its axis re-arms after an automatic stop.
    pub rearm_zero_ticks: u32,
    /// Cylinder limits.
    pub cylinder: CylinderLimits,
}

/// Seat-cylinder command limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderLimits {
    /// Usable stroke either side of neutral \[m\].
    pub stroke: f32,
    /// Mechanical half-stroke of the cylinder \[m\] (PWM full scale).
    pub full_stroke: f32,
    /// Command velocity limit [m/s].
    pub v_max: f32,
    /// Command acceleration limit [m/s²].
    pub a_max: f32,
    /// Speed of the return to neutral on faults and of homing [m/s].
    pub v_neutral: f32,
    /// Position within which the cylinder counts as at neutral \[m\].
    pub neutral_band: f32,
    /// Command minus feedback beyond which the following-error fault latches \[m\].
    pub following_error: f32,
    /// Time the following error must persist \[ticks\].
    pub following_ticks: u32,
}

impl Limits {
    /// The table for a crane parameter set.
    ///
    /// Trolley and gantry speed limits are the rated speeds clamped to n0_max/κ: the
    /// default trolley is rated 150 m/min but its drive tops out at 1480 rpm ≈ 1.35 m/s.
    pub fn from_params(p: &Params) -> Self {
        let s = &p.structure;
        let axis = |d: &model_core::params::Drive, lo: f64, hi: f64, ramp: f32, zone: f32, slow: f32| {
            let kappa = d.kappa();
            let v_drive = d.n0_max / kappa;
            Axis {
                kappa: kappa as f32,
                n0_max: d.n0_max as f32,
                v_max: d.rated_speed.min(v_drive) as f32,
                ramp,
                k: d.k as f32,
                final_lo: (lo + 0.2) as f32,
                final_hi: (hi - 0.2) as f32,
                stop_lo: (lo + 1.0) as f32,
                stop_hi: (hi - 1.0) as f32,
                slowdown_len: zone,
                slowdown_speed: slow,
            }
        };
        let hoist_v_drive = p.hoist.n0_max / p.hoist.kappa();
        Limits {
            // Zones are at least v²/(2·ramp) long so full speed ramps down to the slowdown
            // speed inside them: hoist 2²/1.2 = 3.3 m, trolley 1.35²/1.0 = 1.8 m,
            // gantry 0.75²/0.4 = 1.4 m.
            hoist: axis(&p.hoist, s.l_min, s.l_max, 0.6, 5.0, 0.3),
            trolley: axis(&p.trolley, s.x_min, s.x_max, 0.5, 4.0, 0.25),
            gantry: axis(&p.gantry, s.y_min, s.y_max, 0.2, 4.0, 0.15),
            hoist_v_empty: p.hoist_speed_empty.min(hoist_v_drive) as f32,
            hoist_load_factor: p.hoist.load_factor() as f32,
            hoist_creep: 0.15,
            spreader_mass: p.payload.spreader_mass as f32,
            rated_load: p.rated_load as f32,
            g: p.environment.g as f32,
            overload_ratio: 1.10,
            overload_clear_ratio: 1.05,
            overload_ticks: 200,
            wind_limit: 20.0,
            wind_clear: 18.0,
            standstill_speed: 0.02,
            brake_release_ticks: 150,
            brake_set_ticks: 100,
            estop_reclose_ticks: 10,
            input_debounce_ticks: 20,
            heartbeat_timeout_ticks: 300,
            overrun_fault_count: 3,
            overrun_window_ticks: 10,
            // Above 1 % of the ticks in any second (`OVERRUN_RATE_MAX`); two periods.
            overrun_rate_window_ticks: 1000,
            long_tick_us: 2000,
            rearm_zero_ticks: 20,
            cylinder: CylinderLimits {
                stroke: 0.050,
                full_stroke: 0.060,
                v_max: 0.3,
                a_max: 5.0,
                v_neutral: 0.020,
                neutral_band: 0.0005,
                following_error: 0.010,
                following_ticks: 50,
            },
        }
    }

    /// Hoist speed limit for a measured load under the spreader \[kg\]: the rated speed at
    /// rated load, the empty speed at zero load, linear in between.
    pub fn hoist_speed_for_load(&self, load_kg: f32) -> f32 {
        let f = if load_kg.is_finite() { (load_kg / self.rated_load).limit(0.0, 1.0) } else { 1.0 };
        self.hoist_v_empty + (self.hoist.v_max - self.hoist_v_empty) * f
    }
}

impl Default for Limits {
    fn default() -> Self {
        Limits::from_params(&Params::default_crane())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_come_from_the_params_and_respect_n0_max() {
        let p = Params::default_crane();
        let l = Limits::from_params(&p);
        // Trolley rated 2.5 m/s, but n0_max/κ2 = 1480/1095.36 = 1.351 m/s.
        assert!((l.trolley.v_max - (1480.0 / 1095.36)).abs() < 1e-3, "{}", l.trolley.v_max);
        assert!(l.trolley.v_max * l.trolley.kappa <= l.trolley.n0_max * 1.0001);
        // Gantry 45 m/min is below its drive limit (0.84 m/s): kept.
        assert!((l.gantry.v_max - 0.75).abs() < 1e-6);
        assert!((l.hoist.v_max - 1.0).abs() < 1e-6);
        assert!((l.hoist_v_empty - 2.0).abs() < 1e-6);
        assert!((l.hoist_load_factor - 0.0190476).abs() < 1e-6);
    }

    #[test]
    fn hoist_speed_interpolates_between_empty_and_rated() {
        let l = Limits::default();
        assert!((l.hoist_speed_for_load(0.0) - 2.0).abs() < 1e-6);
        assert!((l.hoist_speed_for_load(l.rated_load) - 1.0).abs() < 1e-6);
        assert!((l.hoist_speed_for_load(l.rated_load / 2.0) - 1.5).abs() < 1e-6);
        // Above rated load and garbage: never faster than the rated-load speed.
        assert!((l.hoist_speed_for_load(2.0 * l.rated_load) - 1.0).abs() < 1e-6);
        assert!((l.hoist_speed_for_load(f32::NAN) - 1.0).abs() < 1e-6);
        assert!((l.hoist_speed_for_load(-5.0) - 2.0).abs() < 1e-6);
    }

    #[test]
    fn slowdown_zones_are_long_enough_to_ramp_down() {
        let l = Limits::default();
        for (a, v) in [(l.hoist, l.hoist_v_empty), (l.trolley, l.trolley.v_max), (l.gantry, l.gantry.v_max)] {
            let need = (v * v - a.slowdown_speed * a.slowdown_speed) / (2.0 * a.ramp);
            assert!(a.slowdown_len >= need, "zone {} < {}", a.slowdown_len, need);
            assert!(a.final_lo < a.stop_lo && a.stop_hi < a.final_hi);
            // Stop from the slowdown speed fits between stop point and final limit.
            let stop = a.slowdown_speed * a.slowdown_speed / (2.0 * a.ramp);
            assert!(stop < a.stop_lo - a.final_lo, "{stop}");
        }
    }
}
