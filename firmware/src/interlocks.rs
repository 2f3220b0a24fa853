//! Crane interlocks on measured quantities: overload (rope tension) and wind.

use crate::limits::Limits;

/// Rope-load supervision: the load under the spreader from the tension, its slow estimate
/// for the hoist speed limit, and the debounced overload flag.
#[derive(Clone, Copy, Debug, Default)]
pub struct Overload {
    active: bool,
    run: u32,
    estimate: f32,
}

impl Overload {
    /// Starts from a known load [kg] (the hanging payload at power-on).
    pub fn new(initial_load: f32) -> Self {
        let l = if initial_load.is_finite() { initial_load.max(0.0) } else { 0.0 };
        Overload { active: false, run: 0, estimate: l }
    }

    /// One tick with rope tension `tension` [N]; returns whether overload is active.
    /// The load is tension/g less the spreader; above `overload_ratio` × rated load for
    /// `overload_ticks` in a row sets the flag, below `overload_clear_ratio` as long clears it.
    pub fn update(&mut self, tension: f32, l: &Limits) -> bool {
        // A failed load cell reads as overload: hoisting up is refused, lowering is not.
        let load = if tension.is_finite() { tension / l.g - l.spreader_mass } else { f32::MAX };
        if load.is_finite() {
            // First-order filter, τ = 256 ms: smooths swing and start peaks for the speed limit.
            self.estimate += (load - self.estimate) * (1.0 / 256.0);
        }
        let beyond = if self.active {
            load > l.overload_clear_ratio * l.rated_load
        } else {
            load > l.overload_ratio * l.rated_load
        };
        if beyond == self.active {
            self.run = 0;
        } else {
            self.run = self.run.saturating_add(1);
            if self.run >= l.overload_ticks {
                self.active = !self.active;
                self.run = 0;
            }
        }
        self.active
    }

    /// Overload active (the tests' view; the tick takes `update`'s answer).
    #[cfg(test)]
    pub fn active(&self) -> bool {
        self.active
    }
    /// Filtered load [kg] for the hoist speed limit.
    pub fn estimate(&self) -> f32 {
        self.estimate
    }
}

/// Operating-wind supervision with hysteresis.
#[derive(Clone, Copy, Debug, Default)]
pub struct WindGuard {
    active: bool,
}

impl WindGuard {
    /// One tick with the measured mean wind [m/s]; returns whether the wind stop is active.
    pub fn update(&mut self, mean: f32, l: &Limits) -> bool {
        self.active = if !mean.is_finite() {
            true
        } else if self.active {
            mean > l.wind_clear
        } else {
            mean > l.wind_limit
        };
        self.active
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tension_for(load: f32, l: &Limits) -> f32 {
        (load + l.spreader_mass) * l.g
    }

    #[test]
    fn overload_sets_after_the_filter_time_and_clears_with_hysteresis() {
        let l = Limits::default();
        let mut o = Overload::new(22_000.0);
        let over = tension_for(1.12 * l.rated_load, &l);
        for _ in 0..l.overload_ticks - 1 {
            assert!(!o.update(over, &l));
        }
        assert!(o.update(over, &l));
        // 107 % is between clear and set thresholds: stays active.
        for _ in 0..1000 {
            assert!(o.update(tension_for(1.07 * l.rated_load, &l), &l));
        }
        // 103 % is below the clear threshold (105 % of rated load).
        let ok = tension_for(1.03 * l.rated_load, &l);
        for _ in 0..l.overload_ticks - 1 {
            assert!(o.update(ok, &l));
        }
        assert!(!o.update(ok, &l));
    }

    #[test]
    fn the_load_estimate_is_a_256_ms_first_order_filter() {
        let l = Limits::default();
        let mut o = Overload::new(0.0);
        let step = 20_000.0;
        for _ in 0..256 {
            o.update(tension_for(step, &l), &l);
        }
        // 1 − (1 − 1/256)^256 = 0.6328 of the step after one time constant.
        let f = o.estimate() / step;
        assert!((f - 0.6328).abs() < 0.002, "{f}");
    }

    #[test]
    fn rated_load_and_short_peaks_are_not_overload() {
        let l = Limits::default();
        let mut o = Overload::new(0.0);
        for i in 0..5000 {
            // Rated load with a 150 ms peak to 130 % every second (hoist starts).
            let load = if i % 1000 < 150 { 1.3 } else { 1.0 } * l.rated_load;
            assert!(!o.update(tension_for(load, &l), &l), "tick {i}");
        }
        assert!((o.estimate() - l.rated_load).abs() < 0.35 * l.rated_load);
    }

    #[test]
    fn threshold_is_110_percent_of_rated_load_under_the_spreader() {
        let l = Limits::default();
        let mut a = Overload::new(0.0);
        let mut b = Overload::new(0.0);
        for _ in 0..=l.overload_ticks {
            a.update(tension_for(1.099 * l.rated_load, &l), &l);
            b.update(tension_for(1.101 * l.rated_load, &l), &l);
        }
        assert!(!a.active() && b.active());
    }

    #[test]
    fn broken_load_cell_inhibits_hoisting() {
        let l = Limits::default();
        let mut o = Overload::new(0.0);
        for _ in 0..=l.overload_ticks {
            o.update(f32::NAN, &l);
        }
        assert!(o.active());
    }

    #[test]
    fn wind_limit_with_hysteresis() {
        let l = Limits::default();
        let mut w = WindGuard::default();
        assert!(!w.update(19.9, &l));
        assert!(w.update(20.1, &l));
        assert!(w.update(19.0, &l), "hysteresis holds between clear and limit");
        assert!(!w.update(17.9, &l));
        assert!(w.update(f32::NAN, &l));
    }
}
