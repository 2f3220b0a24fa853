//! Crane parameter sets (MODEL.md §6): the data, its validation, and the default crane.
//!
//! Parameters are kept in f64 (they are data, not state); [`crate::Coefficients`] turns a
//! validated set into the float type the model runs in.

/// Declares a parameter group and, on the host, its sparse TOML override (same field
/// list, every field optional, unknown keys rejected).
macro_rules! group {
    ($(#[$m:meta])* pub struct $name:ident / $over:ident { $($(#[$fm:meta])* pub $f:ident: f64,)* }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name { $($(#[$fm])* pub $f: f64,)* }

        #[cfg(feature = "std")]
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $over { $($f: Option<f64>,)* }

        #[cfg(feature = "std")]
        impl $over {
            fn apply(&self, to: &mut $name) { $(if let Some(v) = self.$f { to.$f = v; })* }
        }
    };
}

group! {
/// One drive mechanism: motor, gearing and rope drum or wheel (MODEL.md §3).
pub struct Drive / DriveOverride {
    /// Drum radius r1 (hoist) or wheel radius R2/R3 \[m\].
    pub radius: f64,
    /// Gear ratio j.
    pub ratio: f64,
    /// Mechanical efficiency η, in (0, 1].
    pub efficiency: f64,
    /// Slope k of the mechanical characteristic T = k (n0 − n) [N·m/rpm].
    pub k: f64,
    /// Largest commanded synchronous speed n0 \[rpm\].
    pub n0_max: f64,
    /// Motor flywheel moment GD² [N·m²].
    pub gd2: f64,
    /// Factor on GD² for the rest of the drive train (1.2 hoist, 1.3 travel).
    pub inertia_factor: f64,
    /// Installed motor power, all motors of the mechanism together \[kW\].
    pub rated_power_kw: f64,
    /// Motor rated speed \[rpm\].
    pub rated_rpm: f64,
    /// Drive current limit as a multiple of rated torque (assumed 2).
    pub torque_limit_factor: f64,
    /// Brake torque as a multiple of rated torque (assumed 1.5).
    pub brake_factor: f64,
    /// Rated mechanism speed at rated load [m/s] (hoist: loaded).
    pub rated_speed: f64,
}
}

impl Drive {
    /// Rated motor torque 9550·P/n [N·m].
    pub fn rated_torque(&self) -> f64 {
        9550.0 * self.rated_power_kw / self.rated_rpm
    }
    /// Drive current limit T_max [N·m].
    pub fn torque_limit(&self) -> f64 {
        self.torque_limit_factor * self.rated_torque()
    }
    /// Brake torque at the motor shaft [N·m].
    pub fn brake_torque(&self) -> f64 {
        self.brake_factor * self.rated_torque()
    }
    /// Load torque factor c = r/(j η) \[m\].
    pub fn load_factor(&self) -> f64 {
        self.radius / (self.ratio * self.efficiency)
    }
    /// Motor rpm per m/s of rope or travel speed, κ = 30 j/(π r).
    pub fn kappa(&self) -> f64 {
        30.0 * self.ratio / (core::f64::consts::PI * self.radius)
    }
    /// Reflected rotor inertia factor I = factor·GD²/375 [N·m per rpm/s].
    pub fn inertia(&self) -> f64 {
        self.inertia_factor * self.gd2 / 375.0
    }
    /// Mechanism speed [m/s] at motor speed `n` \[rpm\].
    pub fn speed_at_rpm(&self, n: f64) -> f64 {
        n / self.kappa()
    }
}

group! {
/// Running resistance of a travel mechanism (paper 3.2.2–3.2.3): c = (2f + μ d)/D · K.
pub struct Resistance / ResistanceOverride {
    /// Rolling friction arm f \[m\].
    pub f: f64,
    /// Bearing friction coefficient μ.
    pub mu: f64,
    /// Bearing (axle) diameter d \[m\].
    pub d: f64,
    /// Wheel diameter D \[m\].
    pub wheel_d: f64,
    /// Rim and flange friction factor K.
    pub k_add: f64,
}
}

impl Resistance {
    pub fn coefficient(&self) -> f64 {
        (2.0 * self.f + self.mu * self.d) / self.wheel_d * self.k_add
    }
}

group! {
/// Payload: spreader plus container, a point mass with the container's windage.
pub struct Payload / PayloadOverride {
    /// Container mass \[kg\].
    pub container_mass: f64,
    /// Spreader mass \[kg\].
    pub spreader_mass: f64,
    /// Container length l_j (its long side faces X) \[m\].
    pub length: f64,
    /// Container width b_j \[m\].
    pub width: f64,
    /// Container height h_j \[m\].
    pub height: f64,
}
}

impl Payload {
    pub fn mass(&self) -> f64 {
        self.container_mass + self.spreader_mass
    }
}

group! {
/// The crane structure and its travel ranges.
pub struct Structure / StructureOverride {
    /// Trolley mass including the cab, m_t \[kg\].
    pub trolley_mass: f64,
    /// Gantry mass without trolley, m_g \[kg\].
    pub gantry_mass: f64,
    /// Trolley windage along X, A_t \[m²\].
    pub trolley_area: f64,
    /// Gantry windage along Y, A_g \[m²\].
    pub gantry_area: f64,
    /// Suspension point height H above the quay \[m\].
    pub suspension_height: f64,
    /// Working rope length range \[m\].
    pub l_min: f64,
    pub l_max: f64,
    /// Trolley travel range \[m\] (backreach negative).
    pub x_min: f64,
    pub x_max: f64,
    /// Gantry travel range \[m\].
    pub y_min: f64,
    pub y_max: f64,
}
}

group! {
/// Landing contact (docs/CONTACT.md): the elastic rope used while the payload is at or near a
/// support, the support contact, and the spreader's geometry.
pub struct Contact / ContactOverride {
    /// Axial stiffness E·A of the hoist ropes, all falls together \[N\]; k = E·A / l.
    pub rope_ea: f64,
    /// Damping ratio of the payload's bounce on the rope.
    pub rope_damping: f64,
    /// Natural frequency of the payload on a support, normal and tangential [rad/s].
    pub support_frequency: f64,
    /// Damping ratio of the support contact.
    pub support_damping: f64,
    /// Friction coefficient between the payload and a support.
    pub friction: f64,
    /// Clearance above the support at which the rigid-rope model takes over again \[m\].
    pub release_height: f64,
    /// Rope end (the payload point) down to the spreader's twistlock plane \[m\].
    pub spreader_height: f64,
    /// A support whose top is this far above the payload's bottom is hit from the side \[m\].
    pub collision_margin: f64,
}
}

group! {
/// Environment and numerical constants.
pub struct Environment / EnvironmentOverride {
    /// Gravity g [m/s²].
    pub g: f64,
    /// Wind force factor C·K_h·0.613 (GB/T 3811) [kg/m³].
    pub wind_factor: f64,
    /// Width ε of the regularised sign tanh(v/ε) [m/s].
    pub sign_eps: f64,
    /// Speed below which a braking mechanism locks [m/s].
    pub brake_lock_speed: f64,
}
}

/// A complete parameter set. Field groups are TOML tables; any field may be overridden.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub payload: Payload,
    pub hoist: Drive,
    pub trolley: Drive,
    pub gantry: Drive,
    pub trolley_resistance: Resistance,
    pub gantry_resistance: Resistance,
    pub structure: Structure,
    pub environment: Environment,
    pub contact: Contact,
    /// Hoist rated speed with an empty spreader [m/s] (`hoist.rated_speed` is loaded).
    pub hoist_speed_empty: f64,
    /// Rated load under the spreader \[kg\].
    pub rated_load: f64,
}

/// Values of the default set that the paper does not give (MODEL.md §6): field and note.
pub const ASSUMED: &[(&str, &str)] = &[
    ("*.torque_limit_factor", "drive current limit, twice rated torque (assumed)"),
    ("*.brake_factor", "brake torque 1.5 x rated (assumed)"),
    ("structure.trolley_mass", "30 000 kg incl. cab (assumed)"),
    ("structure.trolley_area", "20 m2 (assumed)"),
    ("trolley_resistance.{f,d,wheel_d}", "0.0006 / 0.15 / 0.68 m (assumed)"),
    ("gantry.{radius,ratio,efficiency}", "0.315 m, 58, 0.85 (assumed)"),
    ("gantry.{k,gd2}", "24 N·m/rpm, 9.6 N·m2 for 16 motors (assumed)"),
    ("structure.gantry_mass", "700 000 kg (assumed)"),
    ("gantry_resistance.*", "f 0.0006, mu 0.02, d 0.15, D 0.63 (assumed; mu 0.1 stalls the gantry)"),
    ("structure.gantry_area", "0 m2: the paper neglects wind on the gantry (assumed)"),
    ("structure.suspension_height", "34 m, l in [6, 46] m (assumed)"),
    ("structure.{x,y}_{min,max}", "-12..62 m, 0..300 m (assumed)"),
    ("environment.g", "9.81 m/s2 (assumed)"),
    ("contact.rope_ea", "2.0e8 N: 8 falls of 28 mm wire rope, 2.5e7 N each (assumed)"),
    ("contact.rope_damping", "0.05 (assumed)"),
    ("contact.support_*", "150 rad/s, damping 0.7: 0.44 mm static set, < 5 mm at 1 m/s (assumed)"),
    ("contact.friction", "0.5 steel on steel/concrete (assumed)"),
    ("contact.release_height", "0.3 m (assumed)"),
    ("contact.spreader_height", "0.6 m headblock to twistlock plane (assumed)"),
    ("contact.collision_margin", "0.05 m (assumed)"),
];

impl Params {
    /// The 40 ft quayside crane of the paper's case study (MODEL.md §6).
    pub const fn default_crane() -> Self {
        Params {
            payload: Payload {
                container_mass: 22_000.0,
                spreader_mass: 3_813.0,
                length: 12.192,
                width: 2.438,
                height: 2.591,
            },
            hoist: Drive {
                radius: 0.45,
                ratio: 31.5,
                efficiency: 0.75,
                k: 64.58,
                n0_max: 1480.0,
                gd2: 225.4,
                inertia_factor: 1.2,
                rated_power_kw: 2.0 * 260.0,
                rated_rpm: 900.0,
                torque_limit_factor: 2.0,
                brake_factor: 1.5,
                rated_speed: 1.0, // 60 m/min
            },
            trolley: Drive {
                radius: 0.34,
                ratio: 39.0,
                efficiency: 0.75,
                k: 28.5,
                n0_max: 1480.0,
                gd2: 57.23,
                inertia_factor: 1.3,
                rated_power_kw: 2.0 * 75.0,
                rated_rpm: 1750.0,
                torque_limit_factor: 2.0,
                brake_factor: 1.5,
                rated_speed: 150.0 / 60.0,
            },
            gantry: Drive {
                radius: 0.315,
                ratio: 58.0,
                efficiency: 0.85,
                k: 24.0,
                n0_max: 1480.0,
                gd2: 9.6,
                inertia_factor: 1.3,
                rated_power_kw: 16.0 * 11.0,
                rated_rpm: 1750.0,
                torque_limit_factor: 2.0,
                brake_factor: 1.5,
                rated_speed: 45.0 / 60.0,
            },
            trolley_resistance: Resistance { f: 0.0006, mu: 0.1, d: 0.15, wheel_d: 0.68, k_add: 1.5 },
            gantry_resistance: Resistance { f: 0.0006, mu: 0.02, d: 0.15, wheel_d: 0.63, k_add: 1.5 },
            structure: Structure {
                trolley_mass: 30_000.0,
                gantry_mass: 700_000.0,
                trolley_area: 20.0,
                gantry_area: 0.0,
                suspension_height: 34.0,
                l_min: 6.0,
                l_max: 46.0,
                x_min: -12.0,
                x_max: 62.0,
                y_min: 0.0,
                y_max: 300.0,
            },
            environment: Environment { g: 9.81, wind_factor: 0.736, sign_eps: 0.005, brake_lock_speed: 0.01 },
            contact: Contact {
                rope_ea: 2.0e8,
                rope_damping: 0.05,
                support_frequency: 150.0,
                support_damping: 0.7,
                friction: 0.5,
                release_height: 0.3,
                spreader_height: 0.6,
                collision_margin: 0.05,
            },
            hoist_speed_empty: 120.0 / 60.0,
            rated_load: 45_000.0,
        }
    }

    /// Rejects impossible sets, naming the first offending field.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn positive(field: &'static str, v: f64) -> Result<(), ParamError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamError { field, problem: Problem::NotPositive, value: v })
            }
        }
        fn non_negative(field: &'static str, v: f64) -> Result<(), ParamError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ParamError { field, problem: Problem::Negative, value: v })
            }
        }
        fn efficiency(field: &'static str, v: f64) -> Result<(), ParamError> {
            if v.is_finite() && v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(ParamError { field, problem: Problem::NotEfficiency, value: v })
            }
        }
        fn range(field: &'static str, lo: f64, hi: f64) -> Result<(), ParamError> {
            if lo.is_finite() && hi.is_finite() && lo < hi {
                Ok(())
            } else {
                Err(ParamError { field, problem: Problem::EmptyRange, value: hi - lo })
            }
        }
        let p = &self.payload;
        positive("payload.container_mass", p.container_mass)?;
        positive("payload.spreader_mass", p.spreader_mass)?;
        positive("payload.length", p.length)?;
        positive("payload.width", p.width)?;
        positive("payload.height", p.height)?;
        for (name, d) in [("hoist", &self.hoist), ("trolley", &self.trolley), ("gantry", &self.gantry)] {
            let f = |s: &'static [&'static str; 3]| match name {
                "hoist" => s[0],
                "trolley" => s[1],
                _ => s[2],
            };
            positive(f(&["hoist.radius", "trolley.radius", "gantry.radius"]), d.radius)?;
            positive(f(&["hoist.ratio", "trolley.ratio", "gantry.ratio"]), d.ratio)?;
            efficiency(f(&["hoist.efficiency", "trolley.efficiency", "gantry.efficiency"]), d.efficiency)?;
            non_negative(f(&["hoist.k", "trolley.k", "gantry.k"]), d.k)?;
            positive(f(&["hoist.n0_max", "trolley.n0_max", "gantry.n0_max"]), d.n0_max)?;
            positive(f(&["hoist.gd2", "trolley.gd2", "gantry.gd2"]), d.gd2)?;
            positive(
                f(&["hoist.inertia_factor", "trolley.inertia_factor", "gantry.inertia_factor"]),
                d.inertia_factor,
            )?;
            positive(
                f(&["hoist.rated_power_kw", "trolley.rated_power_kw", "gantry.rated_power_kw"]),
                d.rated_power_kw,
            )?;
            positive(f(&["hoist.rated_rpm", "trolley.rated_rpm", "gantry.rated_rpm"]), d.rated_rpm)?;
            positive(
                f(&[
                    "hoist.torque_limit_factor",
                    "trolley.torque_limit_factor",
                    "gantry.torque_limit_factor",
                ]),
                d.torque_limit_factor,
            )?;
            positive(
                f(&["hoist.brake_factor", "trolley.brake_factor", "gantry.brake_factor"]),
                d.brake_factor,
            )?;
            positive(f(&["hoist.rated_speed", "trolley.rated_speed", "gantry.rated_speed"]), d.rated_speed)?;
        }
        for (fields, r) in [
            (
                [
                    "trolley_resistance.f",
                    "trolley_resistance.mu",
                    "trolley_resistance.d",
                    "trolley_resistance.wheel_d",
                    "trolley_resistance.k_add",
                ],
                &self.trolley_resistance,
            ),
            (
                [
                    "gantry_resistance.f",
                    "gantry_resistance.mu",
                    "gantry_resistance.d",
                    "gantry_resistance.wheel_d",
                    "gantry_resistance.k_add",
                ],
                &self.gantry_resistance,
            ),
        ] {
            non_negative(fields[0], r.f)?;
            non_negative(fields[1], r.mu)?;
            non_negative(fields[2], r.d)?;
            positive(fields[3], r.wheel_d)?;
            non_negative(fields[4], r.k_add)?;
        }
        let s = &self.structure;
        positive("structure.trolley_mass", s.trolley_mass)?;
        positive("structure.gantry_mass", s.gantry_mass)?;
        non_negative("structure.trolley_area", s.trolley_area)?;
        non_negative("structure.gantry_area", s.gantry_area)?;
        positive("structure.suspension_height", s.suspension_height)?;
        positive("structure.l_min", s.l_min)?;
        range("structure.l_min..l_max", s.l_min, s.l_max)?;
        range("structure.x_min..x_max", s.x_min, s.x_max)?;
        range("structure.y_min..y_max", s.y_min, s.y_max)?;
        let e = &self.environment;
        positive("environment.g", e.g)?;
        non_negative("environment.wind_factor", e.wind_factor)?;
        positive("environment.sign_eps", e.sign_eps)?;
        positive("environment.brake_lock_speed", e.brake_lock_speed)?;
        let c = &self.contact;
        positive("contact.rope_ea", c.rope_ea)?;
        non_negative("contact.rope_damping", c.rope_damping)?;
        positive("contact.support_frequency", c.support_frequency)?;
        non_negative("contact.support_damping", c.support_damping)?;
        non_negative("contact.friction", c.friction)?;
        positive("contact.release_height", c.release_height)?;
        non_negative("contact.spreader_height", c.spreader_height)?;
        positive("contact.collision_margin", c.collision_margin)?;
        positive("hoist_speed_empty", self.hoist_speed_empty)?;
        positive("rated_load", self.rated_load)?;
        Ok(())
    }
}

impl Default for Params {
    fn default() -> Self {
        Self::default_crane()
    }
}

/// What is wrong with a parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Problem {
    NotPositive,
    Negative,
    NotEfficiency,
    EmptyRange,
}

/// A rejected parameter set: the field, what is wrong, the offending value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamError {
    pub field: &'static str,
    pub problem: Problem,
    pub value: f64,
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let what = match self.problem {
            Problem::NotPositive => "must be a finite number > 0",
            Problem::Negative => "must be a finite number >= 0",
            Problem::NotEfficiency => "must be in (0, 1]",
            Problem::EmptyRange => "is an empty range (min must be < max)",
        };
        write!(f, "parameter `{}` {} (got {})", self.field, what, self.value)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParamError {}

#[cfg(feature = "std")]
mod file {
    use super::*;

    /// A sparse override of [`Params`]: every table and key optional, unknown ones rejected.
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct ParamsOverride {
        payload: Option<PayloadOverride>,
        hoist: Option<DriveOverride>,
        trolley: Option<DriveOverride>,
        gantry: Option<DriveOverride>,
        trolley_resistance: Option<ResistanceOverride>,
        gantry_resistance: Option<ResistanceOverride>,
        structure: Option<StructureOverride>,
        environment: Option<EnvironmentOverride>,
        contact: Option<ContactOverride>,
        hoist_speed_empty: Option<f64>,
        rated_load: Option<f64>,
    }

    /// A parameter file that could not be used.
    #[derive(Debug)]
    pub enum ParamFileError {
        Io {
            path: std::path::PathBuf,
            source: std::io::Error,
        },
        /// TOML syntax, an unknown key or a wrong type; the message has line and column.
        Parse {
            path: std::path::PathBuf,
            message: String,
        },
        Invalid {
            path: std::path::PathBuf,
            error: ParamError,
        },
    }

    impl core::fmt::Display for ParamFileError {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            match self {
                ParamFileError::Io { path, source } => write!(f, "{}: {}", path.display(), source),
                ParamFileError::Parse { path, message } => {
                    write!(f, "{}: {}", path.display(), message.trim_end())
                }
                ParamFileError::Invalid { path, error } => write!(f, "{}: {}", path.display(), error),
            }
        }
    }

    impl std::error::Error for ParamFileError {}

    impl Params {
        /// `self` with the keys of a TOML text applied (tables as the fields of [`Params`]).
        /// Unknown tables or keys and wrong types are errors naming line and column.
        pub fn with_overrides_toml(&self, text: &str) -> Result<Params, String> {
            let o: ParamsOverride = toml::from_str(text).map_err(|e| e.to_string())?;
            let mut p = *self;
            let apply = |o: &Option<DriveOverride>, d: &mut Drive| {
                if let Some(o) = o {
                    o.apply(d)
                }
            };
            if let Some(x) = &o.payload {
                x.apply(&mut p.payload);
            }
            apply(&o.hoist, &mut p.hoist);
            apply(&o.trolley, &mut p.trolley);
            apply(&o.gantry, &mut p.gantry);
            if let Some(x) = &o.trolley_resistance {
                x.apply(&mut p.trolley_resistance);
            }
            if let Some(x) = &o.gantry_resistance {
                x.apply(&mut p.gantry_resistance);
            }
            if let Some(x) = &o.structure {
                x.apply(&mut p.structure);
            }
            if let Some(x) = &o.environment {
                x.apply(&mut p.environment);
            }
            if let Some(x) = &o.contact {
                x.apply(&mut p.contact);
            }
            if let Some(v) = o.hoist_speed_empty {
                p.hoist_speed_empty = v;
            }
            if let Some(v) = o.rated_load {
                p.rated_load = v;
            }
            Ok(p)
        }

        /// The default crane with a TOML override file applied, validated.
        pub fn from_toml_file(path: &std::path::Path) -> Result<Params, ParamFileError> {
            let text = std::fs::read_to_string(path)
                .map_err(|source| ParamFileError::Io { path: path.to_path_buf(), source })?;
            let p = Params::default_crane()
                .with_overrides_toml(&text)
                .map_err(|message| ParamFileError::Parse { path: path.to_path_buf(), message })?;
            p.validate().map_err(|error| ParamFileError::Invalid { path: path.to_path_buf(), error })?;
            Ok(p)
        }
    }
}

#[cfg(feature = "std")]
pub use file::ParamFileError;
