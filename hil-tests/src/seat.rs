//! The seat command's envelope: the largest |command|, |velocity| and |acceleration| of the
//! 1 ms commands while the cylinder is enabled, against the cylinder's limits.

use crate::sitl::job::CmdRates;
use firmware::CylinderLimits;
use firmware::Snapshot;

/// Largest magnitudes of the seat command over a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Envelope {
    rates: CmdRates,
    prev_cmd: f32,
    prev_enabled: bool,
    /// |command| [m] the command moved out to (homing from beyond the stroke, where the seat
    /// stood at power-up, only moves inwards).
    pub cmd: f32,
    /// |velocity| [m/s].
    pub vel: f32,
    /// |acceleration| [m/s²].
    pub acc: f32,
    /// Ticks with the enable on.
    pub enabled_ticks: u64,
}

impl Envelope {
    /// Takes one tick's snapshot. The rates run over every tick (a disabled command follows
    /// the seat, so a jump at the enable is seen); only enabled ticks count, since a
    /// disabled cylinder is not driven.
    pub fn push(&mut self, s: &Snapshot) {
        self.rates.push(s.cylinder.cmd);
        let c = s.cylinder.cmd.abs();
        // The enabling tick takes the measured position (noise and all) as it is.
        let outwards = c > self.prev_cmd && self.prev_enabled;
        self.prev_cmd = c;
        self.prev_enabled = s.cylinder.enable;
        if s.cylinder.enable {
            self.enabled_ticks += 1;
            if outwards {
                self.cmd = self.cmd.max(c);
            }
            self.vel = self.vel.max(self.rates.vel.abs());
            self.acc = self.acc.max(self.rates.acc.abs());
        }
    }

    /// Within the limits, allowing the f32 rounding of the second difference of a command
    /// of up to 50 mm (a few 1e-9 m per tick, so ~1e-2 m/s² at most).
    pub fn check(&self, lim: &CylinderLimits) -> Result<(), String> {
        let over = |v: f32, l: f32, tol: f32| v > l * (1.0 + 1e-4) + tol;
        if over(self.cmd, lim.stroke, 1e-6)
            || over(self.vel, lim.v_max, 1e-4)
            || over(self.acc, lim.a_max, 0.02)
        {
            return Err(format!(
                "seat command {} beyond ±{:.3} m, {:.2} m/s, {:.1} m/s²",
                self.line(),
                lim.stroke,
                lim.v_max,
                lim.a_max
            ));
        }
        Ok(())
    }

    /// `|cmd| … mm  |vel| … m/s  |acc| … m/s²`.
    pub fn line(&self) -> String {
        format!("|cmd| {:6.2} mm  |vel| {:.4} m/s  |acc| {:.3} m/s²", self.cmd * 1e3, self.vel, self.acc)
    }
}
