//! Lever potentiometers behind a 12-bit ADC: calibrated counts from a lever position, seeded
//! noise, wire-break and short injection.

use firmware::AxisConfig;
use model_core::Rng;
use std::cell::RefCell;
use std::rc::Rc;

/// A wiring fault of one lever.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Wiring {
    /// Healthy.
    #[default]
    Ok,
    /// Wiper wire broken: the input is pulled to 0 V (counts near 0).
    Break,
    /// Wiper shorted to the supply rail (counts near 4095).
    Short,
}

#[derive(Debug)]
struct Inner {
    cal: [AxisConfig; 3],
    pos: [f32; 3],
    wiring: [Wiring; 3],
    noise: f32,
    rng: Rng,
}

/// Shared handle to the three levers.
#[derive(Clone, Debug)]
pub struct Levers(Rc<RefCell<Inner>>);

impl Levers {
    /// Levers with the Controller's calibration, at neutral, noise σ of `noise_counts`.
    pub fn new(cal: [AxisConfig; 3], noise_counts: f32, seed: u64) -> Levers {
        Levers(Rc::new(RefCell::new(Inner {
            cal,
            pos: [0.0; 3],
            wiring: [Wiring::Ok; 3],
            noise: noise_counts,
            rng: Rng::new(seed),
        })))
    }
    /// Physical position of lever `axis` (0 hoist, 1 trolley, 2 gantry) in −1…1.
    pub fn set_position(&self, axis: usize, p: f32) {
        self.0.borrow_mut().pos[axis] = p.clamp(-1.0, 1.0);
    }
    /// Moves the lever so the Controller sees demand `d` (accounts for an inverted axis).
    pub fn set_demand(&self, axis: usize, d: f32) {
        let inv = self.0.borrow().cal[axis].invert;
        self.set_position(axis, if inv { -d } else { d });
    }
    /// Physical positions.
    pub fn positions(&self) -> [f32; 3] {
        self.0.borrow().pos
    }
    /// Injects (or clears) a wiring fault.
    pub fn set_wiring(&self, axis: usize, w: Wiring) {
        self.0.borrow_mut().wiring[axis] = w;
    }
    /// Noise σ \[counts\].
    pub fn set_noise(&self, counts: f32) {
        self.0.borrow_mut().noise = counts;
    }
    /// The count a healthy, noise-free pot gives at position `p` (the calibration's
    /// piecewise-linear map: min / zero / max at −1 / 0 / +1).
    pub fn ideal_count(cal: &AxisConfig, p: f32) -> f32 {
        let z = f32::from(cal.raw_zero);
        if p >= 0.0 {
            z + p * (f32::from(cal.raw_max) - z)
        } else {
            z + p * (z - f32::from(cal.raw_min))
        }
    }
}

/// The Controller's ADC.
#[derive(Debug)]
pub struct Adc(pub Levers);

impl firmware::io::LeverAdc for Adc {
    fn sample(&mut self) -> firmware::Axes<u16> {
        let mut s = self.0 .0.borrow_mut();
        let mut out = [0u16; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let n = adc_noise(&mut s.rng);
            let noise = s.noise * n;
            // A broken or shorted wiper still picks up a few counts of noise at the rail.
            let rail = (n.abs() * 3.0).min(8.0);
            let v = match s.wiring[i] {
                Wiring::Ok => Levers::ideal_count(&s.cal[i], s.pos[i]) + noise,
                Wiring::Break => rail,
                Wiring::Short => 4095.0 - rail,
            };
            // In range, so truncating v + ½ rounds (and is cheaper than a libm round).
            *o = (v.clamp(0.0, 4095.0) + 0.5) as u16;
        }
        firmware::Axes::from_array(out)
    }
}

/// Unit-variance ADC noise: the Irwin–Hall sum of the four bytes of one draw, centred (mean 0,
/// σ 1, |n| ≤ 3.45). Converter noise is a few counts and needs no far tails; one draw per
/// channel instead of `Rng::normal`'s twelve keeps the emulated cab cheap beside the Controller.
pub fn adc_noise(rng: &mut Rng) -> f32 {
    let r = rng.next_u32();
    let sum = (r & 0xFF) + ((r >> 8) & 0xFF) + ((r >> 16) & 0xFF) + (r >> 24);
    // Each byte: mean 127.5, variance (256² − 1)/12.
    (sum as f32 - 510.0) * (1.0 / 147.800_54)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adc_noise_is_centred_with_unit_variance_and_bounded() {
        let mut rng = Rng::new(7);
        let n = 200_000;
        let (mut sum, mut sq, mut worst) = (0.0f64, 0.0f64, 0.0f32);
        for _ in 0..n {
            let x = adc_noise(&mut rng);
            sum += f64::from(x);
            sq += f64::from(x) * f64::from(x);
            worst = worst.max(x.abs());
        }
        let mean = sum / f64::from(n);
        let var = sq / f64::from(n) - mean * mean;
        // Standard errors at n = 200 000: mean 0.0022, variance ≈ 0.003.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert!(worst <= 3.451 && worst > 3.0, "worst {worst}");
    }
}
