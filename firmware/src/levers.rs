//! Master-controller lever processing: raw 12-bit ADC counts → a demand in −1…1.
//!
//! Per axis: calibration (raw min / zero / max), a valid band around it whose violation
//! (wire break pulls the wiper to 0 V, a short to the supply rail) faults the axis to neutral
//! with a latched flag (also when it comes and goes: a wire that breaks intermittently),
//! deadband, response curve, optional notches, and a slew-rate limit.

use crate::Limit;
use model_core::Axes;
/// Calibration and shaping of one lever axis.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AxisConfig {
    /// Raw count at full deflection towards −1.
    pub raw_min: u16,
    /// Raw count at the centre (neutral) position.
    pub raw_zero: u16,
    /// Raw count at full deflection towards +1.
    pub raw_max: u16,
    /// Counts beyond min/max still accepted (pot tolerance, noise) before a fault.
    pub band_margin: u16,
    /// Deadband around neutral, as a fraction of full deflection.
    pub deadband: f32,
    /// Response curve: 0 = linear, 1 = cubic (fine control near neutral).
    pub expo: f32,
    /// Number of notches per direction; 0 = stepless.
    pub notches: u8,
    /// Consecutive out-of-band samples that fault the axis (one sample spikes are noise).
    pub fault_samples: u8,
    /// Out-of-band samples that fault the axis however they are spread, as long as more than
    /// one sample in `INTERMITTENT_WEIGHT` + 1 is out of band (a wire that breaks every
    /// other sample never makes a run): each counts `INTERMITTENT_WEIGHT` up, each good
    /// sample one down, and the axis faults at `intermittent_samples` weights.
    pub intermittent_samples: u8,
    /// Largest change of the output per tick (slew limit).
    pub slew_per_tick: f32,
    /// Demand sign: −1 if moving the lever forward must lower / move towards −X or −Y.
    pub invert: bool,
}

impl Default for AxisConfig {
    /// A pot spanning 5 %…95 % of the ADC with the centre at mid-scale.
    fn default() -> Self {
        AxisConfig {
            raw_min: 205,
            raw_zero: 2048,
            raw_max: 3890,
            band_margin: 100,
            deadband: 0.05,
            expo: 0.3,
            notches: 0,
            fault_samples: 5,
            intermittent_samples: 8,
            // Full scale in 100 ms: faster than a hand, slow enough to kill ADC spikes.
            slew_per_tick: 0.01,
            invert: false,
        }
    }
}

/// What an out-of-band sample counts against the good ones in
/// [`AxisConfig::intermittent_samples`]: more than one sample in five out of band faults.
pub const INTERMITTENT_WEIGHT: u16 = 4;

/// Why an axis left service.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisFault {
    /// Below the valid band: open wiper or broken wire.
    WireBreak,
    /// Above the valid band: wiper shorted to the supply.
    Short,
}

/// One lever axis with its state.
#[derive(Clone, Copy, Debug)]
pub struct Axis {
    cfg: AxisConfig,
    k: Derived,
    out: f32,
    shaped: f32,
    bad_run: u8,
    /// Out-of-band samples weighed against good ones (see [`AxisConfig::intermittent_samples`]).
    bad_score: u16,
    fault: Option<AxisFault>,
}

/// The configuration's bounds and sanitised shaping constants, computed once: the lever
/// path runs every tick for three axes.
#[derive(Clone, Copy, Debug)]
struct Derived {
    lo: u16,
    hi: u16,
    zero: f32,
    span_up: f32,
    span_down: f32,
    deadband: f32,
    expo: f32,
    step: f32,
    fault_samples: u8,
    intermittent_score: u16,
}

impl Derived {
    fn new(c: &AxisConfig) -> Self {
        Derived {
            lo: c.raw_min.saturating_sub(c.band_margin),
            hi: c.raw_max.saturating_add(c.band_margin).min(4095),
            zero: f32::from(c.raw_zero),
            span_up: f32::from(c.raw_max.saturating_sub(c.raw_zero).max(1)),
            span_down: f32::from(c.raw_zero.saturating_sub(c.raw_min).max(1)),
            deadband: if c.deadband.is_finite() { c.deadband.limit(0.0, 0.5) } else { 0.0 },
            expo: if c.expo.is_finite() { c.expo.limit(0.0, 1.0) } else { 0.0 },
            step: if c.slew_per_tick.is_finite() { c.slew_per_tick.limit(1e-4, 2.0) } else { 2.0 },
            fault_samples: c.fault_samples.max(1),
            intermittent_score: u16::from(c.intermittent_samples.max(1)) * INTERMITTENT_WEIGHT,
        }
    }
}

impl Axis {
    /// An axis at neutral, healthy. A calibration that is not strictly increasing
    /// (min < zero < max) is unusable; such an axis reports a wire break at once.
    pub fn new(cfg: AxisConfig) -> Self {
        let ok = cfg.raw_min < cfg.raw_zero && cfg.raw_zero < cfg.raw_max;
        Axis {
            cfg,
            k: Derived::new(&cfg),
            out: 0.0,
            shaped: 0.0,
            bad_run: 0,
            bad_score: 0,
            fault: if ok { None } else { Some(AxisFault::WireBreak) },
        }
    }

    /// Processes one raw sample; returns the slew-limited demand in −1…1 (0 when faulted).
    pub fn update(&mut self, raw: u16) -> f32 {
        let k = &self.k;
        let bad = if raw < k.lo {
            Some(AxisFault::WireBreak)
        } else if raw > k.hi {
            Some(AxisFault::Short)
        } else {
            None
        };
        match bad {
            Some(f) => {
                self.bad_run = self.bad_run.saturating_add(1);
                self.bad_score = self.bad_score.saturating_add(INTERMITTENT_WEIGHT);
                let confirmed = self.bad_run >= k.fault_samples || self.bad_score >= k.intermittent_score;
                if confirmed && self.fault.is_none() {
                    self.fault = Some(f);
                }
            }
            None => {
                self.bad_run = 0;
                self.bad_score = self.bad_score.saturating_sub(1);
            }
        }
        if self.fault.is_some() {
            // Keep shaping valid samples so a reset can see the lever back in neutral.
            self.shaped = if bad.is_some() { 0.0 } else { self.shape(raw) };
            self.out = 0.0;
            return 0.0;
        }
        if bad.is_some() {
            // Suspect sample: hold the last shaped value until it is confirmed or gone.
            return self.slew();
        }
        self.shaped = self.shape(raw);
        self.slew()
    }

    fn slew(&mut self) -> f32 {
        let step = self.k.step;
        let d = (self.shaped - self.out).limit(-step, step);
        self.out = (self.out + d).limit(-1.0, 1.0);
        self.out
    }

    /// Calibration, deadband, curve and notches of an in-band sample.
    fn shape(&self, raw: u16) -> f32 {
        let (c, k) = (&self.cfg, &self.k);
        let r = f32::from(raw);
        let z = k.zero;
        let u = if r >= z { (r - z) / k.span_up } else { (r - z) / k.span_down };
        let u = u.limit(-1.0, 1.0);
        let db = k.deadband;
        let a = u.abs();
        if a <= db {
            return 0.0;
        }
        let mut m = (a - db) / (1.0 - db);
        let e = k.expo;
        m = (1.0 - e) * m + e * m * m * m;
        if c.notches > 0 {
            // Step k of n is reached at (k − ½)/n: a notch engages half-way to it.
            let n = f32::from(c.notches);
            let k = (m * n + 0.5) as u32; // m ≥ 0: truncation is floor
            m = (k as f32 / n).min(1.0);
        }
        let m = m.limit(0.0, 1.0);
        if (u < 0.0) != c.invert {
            -m
        } else {
            m
        }
    }

    /// The current output.
    #[cfg(test)]
    pub fn value(&self) -> f32 {
        self.out
    }
    /// The lever is in its neutral (deadband) position and the axis is healthy.
    #[cfg(test)]
    pub fn at_zero(&self) -> bool {
        self.fault.is_none() && self.shaped == 0.0
    }
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<AxisFault> {
        self.fault
    }
    /// The last sample was in band and in neutral (faulted or not).
    pub fn signal_neutral(&self) -> bool {
        self.bad_run == 0 && self.shaped == 0.0
    }
    /// Clears the latched fault if the signal is back in band and in neutral; returns
    /// whether the axis is healthy afterwards.
    pub fn reset(&mut self) -> bool {
        if self.signal_neutral() && Axis::new(self.cfg).fault.is_none() {
            self.fault = None;
        }
        self.fault.is_none()
    }
    /// The calibration in use.
    #[cfg(test)]
    pub fn config(&self) -> &AxisConfig {
        &self.cfg
    }
}

/// The three axes.
#[derive(Clone, Copy, Debug)]
pub struct Levers {
    /// One lever per mechanism.
    pub axes: Axes<Axis>,
}

impl Levers {
    /// Three axes with their calibrations.
    pub fn new(cfg: Axes<AxisConfig>) -> Self {
        Levers { axes: cfg.map(Axis::new) }
    }
    /// Processes one ADC sample set; returns the demands.
    pub fn update(&mut self, raw: Axes<u16>) -> Axes<f32> {
        let a = &mut self.axes;
        Axes {
            hoist: a.hoist.update(raw.hoist),
            trolley: a.trolley.update(raw.trolley),
            gantry: a.gantry.update(raw.gantry),
        }
    }
    /// Each lever's signal in band and in neutral, faulted or not: where the lever
    /// physically is, for the reset and the zero interlock.
    pub fn neutral(&self) -> Axes<bool> {
        self.axes.each_ref().map(|a| a.signal_neutral())
    }
    /// Latched faults per axis.
    pub fn faults(&self) -> Axes<bool> {
        self.axes.each_ref().map(|a| a.fault().is_some())
    }
    /// Tries to clear every axis fault; an axis still faulty stays latched ([`Levers::faults`]).
    pub fn reset(&mut self) {
        let a = &mut self.axes;
        a.hoist.reset();
        a.trolley.reset();
        a.gantry.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settle(a: &mut Axis, raw: u16) -> f32 {
        for _ in 0..500 {
            a.update(raw);
        }
        a.value()
    }

    fn linear() -> AxisConfig {
        AxisConfig { expo: 0.0, deadband: 0.0, ..AxisConfig::default() }
    }

    #[test]
    fn calibration_points_map_to_minus_one_zero_plus_one() {
        let c = linear();
        let mut a = Axis::new(c);
        assert_eq!(settle(&mut a, c.raw_max), 1.0);
        assert_eq!(settle(&mut a, c.raw_zero), 0.0);
        assert_eq!(settle(&mut a, c.raw_min), -1.0);
        // Half way on each side (asymmetric spans are scaled separately).
        let up = c.raw_zero + (c.raw_max - c.raw_zero) / 2;
        assert!((settle(&mut a, up) - 0.5).abs() < 1e-3);
        let dn = c.raw_zero - (c.raw_zero - c.raw_min) / 2;
        assert!((settle(&mut a, dn) + 0.5).abs() < 1e-3);
        // Between max and the band edge: saturates at 1, no fault.
        assert_eq!(settle(&mut a, c.raw_max + 50), 1.0);
        assert!(a.fault().is_none());
    }

    #[test]
    fn deadband_and_curve() {
        let c = AxisConfig { deadband: 0.1, expo: 1.0, ..AxisConfig::default() };
        let mut a = Axis::new(c);
        let span = f32::from(c.raw_max - c.raw_zero);
        let at = |f: f32| c.raw_zero + (f * span) as u16;
        assert_eq!(settle(&mut a, at(0.09)), 0.0);
        assert!(a.at_zero());
        // 55 % deflection → (0.55−0.1)/0.9 = 0.5 → cubic 0.125.
        assert!((settle(&mut a, at(0.55)) - 0.125).abs() < 2e-3, "{}", a.value());
        assert!(!a.at_zero());
    }

    #[test]
    fn notches_step_the_output() {
        let c = AxisConfig { notches: 4, expo: 0.0, deadband: 0.0, ..AxisConfig::default() };
        let mut a = Axis::new(c);
        let span = f32::from(c.raw_max - c.raw_zero);
        let at = |f: f32| c.raw_zero + (f * span) as u16;
        assert_eq!(settle(&mut a, at(0.10)), 0.0);
        assert_eq!(settle(&mut a, at(0.20)), 0.25);
        assert_eq!(settle(&mut a, at(0.60)), 0.5);
        assert_eq!(settle(&mut a, at(0.90)), 1.0);
    }

    #[test]
    fn invert_flips_the_sign() {
        let c = AxisConfig { invert: true, ..linear() };
        let mut a = Axis::new(c);
        assert_eq!(settle(&mut a, c.raw_max), -1.0);
    }

    #[test]
    fn slew_limits_the_rate() {
        let c = linear();
        let mut a = Axis::new(c);
        let v = a.update(c.raw_max);
        assert!((v - c.slew_per_tick).abs() < 1e-6);
        for _ in 0..9 {
            a.update(c.raw_max);
        }
        assert!((a.value() - 10.0 * c.slew_per_tick).abs() < 1e-5);
    }

    #[test]
    fn wire_break_faults_to_neutral_and_latches() {
        let c = linear();
        let mut a = Axis::new(c);
        settle(&mut a, c.raw_max);
        // Fewer than fault_samples bad samples: noise, output held, no fault.
        for _ in 0..c.fault_samples - 1 {
            assert_eq!(a.update(0), 1.0);
        }
        assert!(a.fault().is_none());
        a.update(c.raw_max);
        for _ in 0..c.fault_samples {
            a.update(0);
        }
        assert_eq!(a.fault(), Some(AxisFault::WireBreak));
        assert_eq!(a.value(), 0.0, "faulted axis is neutral at once");
        // Signal back: still latched, output stays neutral.
        assert_eq!(settle(&mut a, c.raw_max), 0.0);
        assert!(a.fault().is_some() && !a.at_zero());
        // Reset needs the signal valid and the lever in neutral.
        assert!(!a.reset());
        settle(&mut a, c.raw_zero);
        assert!(a.reset());
        assert!(settle(&mut a, c.raw_max) > 0.99);
    }

    #[test]
    fn short_to_supply_is_its_own_fault_and_reset_needs_a_good_signal() {
        let c = linear();
        let mut a = Axis::new(c);
        for _ in 0..c.fault_samples {
            a.update(4095);
        }
        assert_eq!(a.fault(), Some(AxisFault::Short));
        a.update(4095);
        assert!(!a.reset(), "still shorted: reset refused");
        a.update(c.raw_zero);
        assert!(a.reset());
        assert!(a.fault().is_none());
    }

    #[test]
    fn bad_calibration_is_a_fault_not_a_division_by_zero() {
        let mut a =
            Axis::new(AxisConfig { raw_min: 2000, raw_zero: 2000, raw_max: 2000, ..AxisConfig::default() });
        assert!(a.fault().is_some());
        assert_eq!(a.update(3000), 0.0);
    }
}
