//! The run's bay as the page draws it: the supports, targets and crane geometry the run
//! started with, and the layout kept up to date from the cab's twistlocks as the model keeps
//! its own: a container locked on leaves the layout, one unlocked stands where it was set
//! down. The bus does not carry the layout, only the lock state and the payload position.

use serde::{Deserialize, Serialize};

/// Supports kept at most (the model holds 24; set-downs add one each).
pub const MAX_SUPPORTS: usize = 64;

/// One support box: ground, a hatch cover, a chassis or a container.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SupportView {
    /// x range \[m\].
    pub x: [f32; 2],
    /// y range \[m\].
    pub y: [f32; 2],
    /// Top \[m\].
    pub top: f32,
    /// A container the spreader can lock onto.
    pub container: bool,
}

/// The crane's geometry the drawing needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Height of the rope's suspension point \[m\].
    pub suspension_height: f32,
    /// Headblock to twistlock plane \[m\].
    pub spreader_height: f32,
    /// The container's footprint in x and y and its height \[m\].
    pub container: [f32; 3],
    /// The trolley's travel in x and the gantry's in y \[m\].
    pub trolley_x: [f32; 2],
    #[allow(missing_docs)]
    pub gantry_y: [f32; 2],
}

/// A bay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BayView {
    /// The supports now.
    pub supports: Vec<SupportView>,
    /// The spreader's targets in order (centres x, y) \[m\].
    pub targets: Vec<[f32; 2]>,
    /// The crane.
    pub geometry: Geometry,
    /// A container hangs on the spreader now.
    pub loaded: bool,
}

impl BayView {
    /// Follows the cab's twistlocks (`locked`, the headblock's position `p`); true when the
    /// layout changed. Locked on: the container under the spreader leaves the layout;
    /// unlocked: a container stands under the twistlock plane, as the model sets it down.
    pub fn follow(&mut self, locked: bool, p: [f32; 3]) -> bool {
        if locked == self.loaded {
            return false;
        }
        self.loaded = locked;
        let g = self.geometry;
        let plane = p[2] - g.spreader_height;
        if locked {
            let under = |s: &SupportView| {
                s.container && (s.x[0]..=s.x[1]).contains(&p[0]) && (s.y[0]..=s.y[1]).contains(&p[1])
            };
            let nearest = self
                .supports
                .iter()
                .enumerate()
                .filter(|(_, s)| under(s))
                .min_by(|a, b| (a.1.top - plane).abs().total_cmp(&(b.1.top - plane).abs()))
                .map(|(i, _)| i);
            if let Some(i) = nearest {
                self.supports.remove(i);
            }
        } else if self.supports.len() < MAX_SUPPORTS {
            let [w, l, _] = g.container;
            self.supports.push(SupportView {
                x: [p[0] - w / 2.0, p[0] + w / 2.0],
                y: [p[1] - l / 2.0, p[1] + l / 2.0],
                top: plane,
                container: true,
            });
        }
        true
    }
}

/// The default bay's shape, for tests: ground, a hatch cover and the box on it at x = 45 m.
#[cfg(test)]
pub(crate) fn test_bay() -> BayView {
    let s = |x0: f32, x1: f32, top, container| SupportView { x: [x0, x1], y: [0.0, 100.0], top, container };
    BayView {
        supports: vec![s(-20.0, 80.0, 0.0, false), s(30.0, 60.0, 10.0, false), s(43.8, 46.2, 12.6, true)],
        targets: vec![[45.0, 50.0]],
        geometry: Geometry {
            suspension_height: 34.0,
            spreader_height: 0.6,
            container: [2.4, 12.0, 2.6],
            trolley_x: [-12.0, 62.0],
            gantry_y: [0.0, 300.0],
        },
        loaded: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bay() -> BayView {
        test_bay()
    }

    #[test]
    fn a_locked_container_leaves_the_layout_and_an_unlocked_one_stands_where_set_down() {
        let mut b = bay();
        assert!(!b.follow(false, [45.0, 50.0, 13.2]), "no change without an edge");
        // Locked on the box (twistlock plane on its top, 12.6 m): it leaves; the hatch stays.
        assert!(b.follow(true, [45.0, 50.0, 13.2]));
        assert_eq!(b.supports.len(), 2);
        assert!(b.supports.iter().all(|s| !s.container));
        assert!(!b.follow(true, [20.0, 50.0, 30.0]));
        // Set down on the ground at x = 5: a container with its top under the plane.
        assert!(b.follow(false, [5.0, 50.0, 3.2]));
        let c = b.supports.last().unwrap();
        assert!(c.container && (c.top - 2.6).abs() < 1e-6 && (c.x[0] - 3.8).abs() < 1e-6, "{c:?}");
        assert!(!b.loaded);
    }
}
