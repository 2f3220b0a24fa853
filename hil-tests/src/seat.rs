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
    /// |command| \[m\] the command moved out to (homing from beyond the stroke, where the seat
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
    pub fn check(&self, lim: &CylinderLimits) -> Result<(), SeatBeyond> {
        let over = |v: f32, l: f32, tol: f32| v > l * (1.0 + 1e-4) + tol;
        if over(self.cmd, lim.stroke, 1e-6)
            || over(self.vel, lim.v_max, 1e-4)
            || over(self.acc, lim.a_max, 0.02)
        {
            return Err(SeatBeyond {
                seen: self.line(),
                stroke: lim.stroke,
                v_max: lim.v_max,
                a_max: lim.a_max,
            });
        }
        Ok(())
    }

    /// `|cmd| … mm  |vel| … m/s  |acc| … m/s²`.
    pub fn line(&self) -> String {
        format!("|cmd| {:6.2} mm  |vel| {:.4} m/s  |acc| {:.3} m/s²", self.cmd * 1e3, self.vel, self.acc)
    }
}

/// The seat's command went beyond its limits: what was seen, and the limits.
#[derive(Debug, Clone, PartialEq)]
pub struct SeatBeyond {
    /// The envelope seen ([`Envelope::line`]).
    pub seen: String,
    /// Stroke \[m\].
    pub stroke: f32,
    /// Velocity [m/s].
    pub v_max: f32,
    /// Acceleration [m/s²].
    pub a_max: f32,
}

impl std::fmt::Display for SeatBeyond {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "seat command {} beyond ±{:.3} m, {:.2} m/s, {:.1} m/s²",
            self.seen, self.stroke, self.v_max, self.a_max
        )
    }
}

impl std::error::Error for SeatBeyond {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_limit_is_checked_and_a_breach_names_the_limits() {
        let lim = firmware::Limits::default().cylinder;
        let within = Envelope { cmd: lim.stroke, vel: lim.v_max, acc: lim.a_max, ..Default::default() };
        assert_eq!(within.check(&lim), Ok(()));
        for beyond in [
            Envelope { cmd: lim.stroke * 1.01, ..within },
            Envelope { vel: lim.v_max * 1.01, ..within },
            Envelope { acc: lim.a_max * 1.01, ..within },
        ] {
            let e = beyond.check(&lim).unwrap_err();
            assert_eq!((e.stroke, e.v_max, e.a_max), (lim.stroke, lim.v_max, lim.a_max));
            assert_eq!(e.seen, beyond.line());
            assert!(e.to_string().starts_with("seat command |cmd|"), "{e}");
        }
    }
}
