//! Scene parameters: the documented keys with SI units and defaults, TOML scene files,
//! `--set key=value` overrides, validation, and the conversion to the engine's reduced units.
//!
//! Owns the user-facing names (a contract: scripts rely on them). Does no I/O except reading the
//! scene file it is given.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::engine::{ParticleOrder, QueueKind};
use crate::physics::model::{MassLaw, RestitutionLaw, TcScope, TcTangential, TcWalls};

mod case;
mod input;
mod keys;
mod units;
mod validate;

pub use case::{CaseInfo, LayerCase};
use input::{clean_toml_message, suggest};
pub use input::{parse_set, read_scene_file};
pub use keys::{KeyDoc, KEYS};
pub use units::Units;
pub use validate::{validate_common, MAX_POLYDISPERSITY};

/// Standard gravity, used as the time unit's reference when the scene has no gravity.
pub const G_STANDARD: f64 = 9.80665;

/// Where the measurement band's heights are measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BandReference {
    /// Above the plate's mean position (default; docs/physics.md §7.4).
    Mean,
    /// Above the instantaneous plate.
    Plate,
}

/// How the contact slip at the side and end walls is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallSlip {
    /// The walls move with the box, so the slip includes the box velocity (physical; default).
    Moving,
    /// The slip ignores the walls' motion, as the rotating model of the 1998 Bizon et al. code
    /// does (docs/physics.md §1.7.3): for comparison with results from that code lineage.
    Static,
}

/// Which model of the paper's simulations a run follows: the behaviour keys' defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compat {
    /// The model the paper states (default). Written `none` (the key's value since it
    /// existed); `stated`, the name the reports use, is read as the same.
    #[default]
    #[serde(rename = "none", alias = "stated")]
    Stated,
    /// The model the 1998 Bizon et al. code implements as released (docs/physics.md, "The
    /// 1998 code"): `tc_walls = always`, `tc_tangential_bottom = walton`,
    /// `sidewall_slip = static`, `sidewall_spin = reversed`, `bottom_spin = reversed`,
    /// `mass_law = equal`.
    Bizon1998,
}

impl Compat {
    /// The behaviour keys this model sets, with their values (`None`: the key is unset).
    pub fn preset(self) -> Vec<(&'static str, Option<toml::Value>)> {
        let s = |v: &str| Some(toml::Value::String(v.to_string()));
        match self {
            Compat::Stated => vec![
                ("tc_walls", s("window")),
                ("tc_tangential_bottom", None),
                ("sidewall_slip", s("moving")),
                ("sidewall_spin", s("physical")),
                ("bottom_spin", s("physical")),
                ("mass_law", s("volume")),
            ],
            Compat::Bizon1998 => vec![
                ("tc_walls", s("always")),
                ("tc_tangential_bottom", s("walton")),
                ("sidewall_slip", s("static")),
                ("sidewall_spin", s("reversed")),
                ("bottom_spin", s("reversed")),
                ("mass_law", s("equal")),
            ],
        }
    }
}

/// The sign of the spin coupling of wall friction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpinCoupling {
    /// The contact point is at -R n from the centre, n the wall's inward normal (default).
    #[default]
    Physical,
    /// The 1998 code's contact vector, +R n: friction turns the spin the wrong way.
    Reversed,
}

impl SpinCoupling {
    pub fn sign(self) -> f64 {
        match self {
            SpinCoupling::Physical => 1.0,
            SpinCoupling::Reversed => -1.0,
        }
    }
}

/// How the band measurement estimates a ball's velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocityEstimator {
    /// The ball's velocity at the sampling instant (default).
    #[default]
    Instantaneous,
    /// As a camera measures it: the displacement between two frames `frame_interval` apart,
    /// centred on the sampling instant, over the interval (the ball is in the band if its
    /// centre is at the sampling instant).
    Displacement,
}

fn enabled() -> bool {
    true
}

/// The layer depth of the 1998 paper's f* (Bizon et al. 1998: H = 5.42 d).
fn default_layer_depth() -> f64 {
    5.42
}

/// The paper's camera: 1000 frames per second.
fn default_frame_interval() -> f64 {
    1e-3
}

/// Every parameter of a scene. SI units unless stated; box sizes in diameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub n: usize,
    pub diameter: f64,
    pub density: f64,
    pub frequency: f64,
    /// f* = f sqrt(H/g) with H = `layer_depth` d; when set, it fixes `frequency`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_star: Option<f64>,
    #[serde(default = "default_layer_depth")]
    pub layer_depth: f64,
    /// A panel of the 1998 paper's Fig. 1 (the `layer` scene): sets `gamma`, `f_star` and
    /// `cycles`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case: Option<LayerCase>,
    pub gamma: f64,
    pub restitution: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution_wall: Option<f64>,
    pub restitution_law: RestitutionLaw,
    pub mu_ball: f64,
    pub mu_wall: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu_bottom: Option<f64>,
    pub beta0: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta0_wall: Option<f64>,
    pub tc: f64,
    pub tc_scope: TcScope,
    pub tc_tangential: TcTangential,
    /// Keys added with `compat` default, when absent (older checkpoints and summaries), to
    /// the behaviour the runs had then: the stated model.
    #[serde(default)]
    pub compat: Compat,
    #[serde(default)]
    pub tc_walls: TcWalls,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tc_tangential_bottom: Option<TcTangential>,
    pub sidewall_slip: WallSlip,
    #[serde(default)]
    pub sidewall_spin: SpinCoupling,
    #[serde(default)]
    pub bottom_spin: SpinCoupling,
    /// Diameters uniform in d [1 - p, 1 + p] (0: equal spheres).
    #[serde(default)]
    pub polydispersity: f64,
    #[serde(default)]
    pub mass_law: MassLaw,
    pub gravity: f64,
    pub tilt_deg: f64,
    pub tilt_azimuth_deg: f64,
    pub box_width: f64,
    /// Unset: the same as `box_width` (a square box, the layer scene).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_gap: Option<f64>,
    pub box_height: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packing_fraction: Option<f64>,
    pub seed: u64,
    pub initial_position: [f64; 3],
    pub initial_velocity: [f64; 3],
    pub initial_spin: [f64; 3],
    pub initial_speed: f64,
    pub initial_spin_rms: f64,
    pub cycles: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    pub min_recoil_speed: f64,
    pub max_event_rate: f64,
    pub plate_root_tol: f64,
    pub position_correction: bool,
    pub plate_prefilter: bool,
    /// Defaults to on when absent, as it was before the key existed (checkpoints and
    /// summaries written then), like `event_queue` below.
    #[serde(default = "enabled")]
    pub plate_band_entry: bool,
    pub cell_factor: f64,
    /// Defaults to off when absent: checkpoints and summaries written before the key existed
    /// searched the whole neighbourhood at every crossing, and resume that way.
    #[serde(default)]
    pub crossing_new_cells: bool,
    #[serde(default)]
    pub event_queue: QueueKind,
    #[serde(default)]
    pub particle_order: ParticleOrder,
    pub band_lo: f64,
    pub band_hi: f64,
    pub band_reference: BandReference,
    pub phases: u32,
    #[serde(default)]
    pub velocity_estimator: VelocityEstimator,
    #[serde(default = "default_frame_interval")]
    pub frame_interval: f64,
    pub warmup_cycles: u64,
    pub damping: f64,
    pub kick_probability: f64,
    pub iterations: u64,
}

/// What went wrong with a configuration. Every message names the key and the allowed range.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    #[error("unknown scene `{name}`; known scenes: {known}")]
    UnknownScene { name: String, known: String },
    #[error("unknown key `{key}`{hint}; `sidewall run SCENE --print-config` lists the keys")]
    UnknownKey { key: String, hint: String },
    #[error("`{key}` = {value}: {message}")]
    WrongType {
        key: String,
        value: String,
        message: String,
    },
    #[error("`{key}` = {value}: must be {allowed}")]
    OutOfRange {
        key: &'static str,
        value: String,
        allowed: String,
    },
    #[error("cannot read scene file {path}: {message}")]
    Read { path: String, message: String },
    #[error("scene file {path} is not valid TOML: {message}")]
    Toml { path: String, message: String },
    #[error("--set `{0}`: expected KEY=VALUE")]
    SetSyntax(String),
    #[error("{0}")]
    DoesNotFit(String),
    #[error("{0}")]
    Invalid(String),
}

/// An out-of-range error of `key`.
pub(crate) fn out_of_range(key: &'static str, value: impl Shown, allowed: &str) -> ConfigError {
    ConfigError::OutOfRange {
        key,
        value: value.shown(),
        allowed: allowed.to_string(),
    }
}

/// How a value appears in an error message: numbers as given (a float in its shortest form
/// that reads back the same, `1e300` rather than three hundred digits), text as it is.
pub(crate) trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        format!("{self:?}")
    }
}

macro_rules! shown_as_display {
    ($($t:ty),*) => {$(
        impl Shown for $t {
            fn shown(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
shown_as_display!(u32, u64, usize, i64, &str, String);

/// The largest box side, in diameters: far beyond any granular experiment, and small enough
/// that the cell arithmetic of the pair search cannot overflow.
pub const BOX_MAX: f64 = 1e6;

/// The most spheres a run may have: 10^7. The engine keeps about 400 bytes a sphere (its state,
/// caches, grid lists and queued event), 4 GB at the bound, and a checkpoint is text of about
/// 800 bytes a sphere; beyond it a typing slip would exhaust the memory before any check.
pub const MAX_PARTICLES: usize = 10_000_000;

/// The most sampling phases per cycle: 1000, a sample every 0.36 degrees of the drive. Every
/// measurement block keeps one accumulator per phase and every cycle visits each phase, so a
/// larger count costs memory and time with nothing to resolve (frames come at most every
/// `frame_interval`).
pub const MAX_PHASES: u32 = 1000;

impl Params {
    /// Defaults shared by the scenes: the paper's monolayer (van Zon et al. 2004).
    pub fn paper() -> Params {
        Params {
            n: 130,
            diameter: 1.6e-3,
            density: 7800.0,
            frequency: 50.0,
            f_star: None,
            layer_depth: default_layer_depth(),
            case: None,
            gamma: 20.0,
            restitution: 0.7,
            restitution_wall: None,
            restitution_law: RestitutionLaw::Velocity,
            mu_ball: 0.5,
            mu_wall: 0.075,
            mu_bottom: None,
            beta0: 0.35,
            beta0_wall: None,
            tc: 3.7e-4,
            tc_scope: TcScope::All,
            tc_tangential: TcTangential::Smooth,
            compat: Compat::Stated,
            tc_walls: TcWalls::Window,
            tc_tangential_bottom: None,
            sidewall_slip: WallSlip::Moving,
            sidewall_spin: SpinCoupling::Physical,
            bottom_spin: SpinCoupling::Physical,
            polydispersity: 0.0,
            mass_law: MassLaw::Volume,
            gravity: 9.81,
            tilt_deg: 0.0,
            tilt_azimuth_deg: 0.0,
            box_width: 48.0,
            box_gap: Some(1.1),
            box_height: 200.0,
            packing_fraction: None,
            seed: 1,
            initial_position: [0.0384, 0.00088, 0.016],
            initial_velocity: [0.2, 0.1, 0.0],
            initial_spin: [0.0, 0.0, 0.0],
            initial_speed: 0.125,
            initial_spin_rms: 0.0,
            cycles: 1000,
            duration: None,
            min_recoil_speed: 1e-4 * (9.81f64 * 1.6e-3).sqrt(),
            max_event_rate: 1e7,
            plate_root_tol: 1e-13,
            position_correction: true,
            plate_prefilter: true,
            plate_band_entry: true,
            cell_factor: 1.0,
            crossing_new_cells: true,
            event_queue: QueueKind::Auto,
            particle_order: ParticleOrder::Auto,
            band_lo: 11.0,
            band_hi: 12.0,
            band_reference: BandReference::Mean,
            phases: 20,
            velocity_estimator: VelocityEstimator::Instantaneous,
            frame_interval: default_frame_interval(),
            warmup_cycles: 100,
            damping: 0.01,
            kick_probability: 0.01,
            iterations: 1_000_000_000,
        }
    }

    /// The resolved parameters as a TOML table.
    pub fn to_table(&self) -> toml::Table {
        match toml::Table::try_from(self) {
            Ok(t) => t,
            // Params holds only numbers, booleans, strings and arrays: serialisation cannot fail.
            Err(e) => unreachable!("Params serialises to TOML: {e}"),
        }
    }

    /// Apply overrides (from a scene file and `--set`) on top of `self`.
    pub fn with_overrides(&self, overrides: &toml::Table) -> Result<Params, ConfigError> {
        let mut table = self.to_table();
        for (key, value) in overrides {
            if !KEYS.iter().any(|k| k.key == key) {
                return Err(ConfigError::UnknownKey {
                    key: key.clone(),
                    hint: suggest(key),
                });
            }
            table.insert(key.clone(), value.clone());
        }
        // `compat` sets the defaults of its behaviour keys; a key given in the same overrides
        // wins.
        if let Some(value) = overrides.get("compat") {
            let compat: Compat =
                value
                    .clone()
                    .try_into()
                    .map_err(|e: toml::de::Error| ConfigError::WrongType {
                        key: "compat".into(),
                        value: value.to_string(),
                        message: clean_toml_message(&e.to_string()),
                    })?;
            for (key, preset) in compat.preset() {
                if overrides.contains_key(key) {
                    continue;
                }
                match preset {
                    Some(v) => table.insert(key.to_string(), v),
                    None => table.remove(key),
                };
            }
        }
        // Deserialise key by key first so that a type error names its key.
        for (key, value) in overrides {
            let mut probe = self.to_table();
            probe.insert(key.clone(), value.clone());
            if let Err(e) = probe.try_into::<Params>() {
                return Err(ConfigError::WrongType {
                    key: key.clone(),
                    value: value.to_string(),
                    message: clean_toml_message(&e.to_string()),
                });
            }
        }
        let mut params = table
            .try_into::<Params>()
            .map_err(|e| ConfigError::Invalid(clean_toml_message(&e.to_string())))?;
        params.resolve_drive(overrides)?;
        Ok(params)
    }

    /// The frequency f* gives, Hz: f = f* sqrt(g / (H d)), H = `layer_depth` (Bizon et al.
    /// 1998; docs/physics.md §9.1).
    pub fn frequency_of_f_star(&self, f_star: f64) -> f64 {
        f_star * (self.gravity / (self.layer_depth * self.diameter)).sqrt()
    }

    /// Make the drive keys agree after `overrides` (docs/physics.md §9.1; the README's "layer"):
    /// a `case` fixes gamma, f_star and (unless given) cycles; `frequency` given without
    /// `f_star` unsets f_star; f_star fixes the frequency; a value given explicitly that
    /// contradicts the panel or f_star is an error. The case label stays only while the
    /// drive is the panel's.
    fn resolve_drive(&mut self, overrides: &toml::Table) -> Result<(), ConfigError> {
        let given = |key: &str| overrides.contains_key(key);
        if let (true, Some(case)) = (given("case"), self.case) {
            let info = case.info();
            let clash = |key: &'static str, value: String, wanted: f64| ConfigError::OutOfRange {
                key,
                value,
                allowed: format!(
                    "{wanted} with `case` = \"{case}\" (the panel fixes it; leave {key} out or \
                     drop case)"
                ),
            };
            if given("gamma") && self.gamma != info.gamma {
                return Err(clash("gamma", self.gamma.shown(), info.gamma));
            }
            if given("f_star") && self.f_star != Some(info.f_star) {
                let v = self.f_star.map_or("unset".into(), |f| f.shown());
                return Err(clash("f_star", v, info.f_star));
            }
            self.gamma = info.gamma;
            self.f_star = Some(info.f_star);
            if !given("cycles") {
                self.cycles = case.cycles();
            }
        } else if given("frequency") && !given("f_star") {
            self.f_star = None;
        }
        if let Some(f_star) = self.f_star {
            let f = self.frequency_of_f_star(f_star);
            if given("frequency") && (self.frequency - f).abs() > 1e-12 * f.abs() {
                return Err(ConfigError::OutOfRange {
                    key: "frequency",
                    value: self.frequency.shown(),
                    allowed: format!(
                        "{f} Hz, what f_star = {f_star} gives (layer_depth = {} d, d = {} m, \
                         g = {} m/s^2): give one of frequency and f_star",
                        self.layer_depth, self.diameter, self.gravity
                    ),
                });
            }
            self.frequency = f;
        }
        if let Some(case) = self.case {
            let info = case.info();
            if self.gamma != info.gamma || self.f_star != Some(info.f_star) {
                self.case = None;
            }
        }
        Ok(())
    }

    /// The configuration as TOML with units, readable back with `--config`.
    pub fn to_toml_documented(&self, scene: &str) -> String {
        let table = self.to_table();
        let mut out = format!(
            "# sidewall scene `{scene}`: resolved configuration.\n# SI units; box sizes in sphere \
             diameters. Feed it back with `sidewall run {scene} --config FILE`.\n\n"
        );
        for k in KEYS {
            let line = match table.get(k.key) {
                Some(v) => format!("{} = {}", k.key, v),
                None => format!("# {} (unset)", k.key),
            };
            let unit = if k.unit.is_empty() {
                String::new()
            } else {
                format!("[{}] ", k.unit)
            };
            let _ = writeln!(out, "{line:<44} # {unit}{}", k.doc);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parameters written before `plate_band_entry`, `event_queue` and `crossing_new_cells`
    /// existed (in checkpoints and summaries) read back with the behaviour they ran with: band
    /// entry on, queue `auto`, the whole neighbourhood searched at crossings.
    #[test]
    fn keys_added_later_default_to_the_old_behaviour() {
        let mut t = toml::Table::try_from(Params {
            plate_band_entry: false,
            event_queue: QueueKind::Heap,
            crossing_new_cells: true,
            ..Params::paper()
        })
        .unwrap();
        t.remove("plate_band_entry").unwrap();
        t.remove("event_queue").unwrap();
        t.remove("crossing_new_cells").unwrap();
        let p: Params = t.try_into().unwrap();
        assert!(p.plate_band_entry);
        assert!(!p.crossing_new_cells);
        assert_eq!(p.event_queue, QueueKind::Auto);
    }

    #[test]
    fn every_key_is_documented_and_round_trips() {
        let p = Params {
            restitution_wall: Some(1.0),
            mu_bottom: Some(0.1),
            beta0_wall: Some(0.2),
            tc_tangential_bottom: Some(TcTangential::Walton),
            packing_fraction: Some(0.1),
            duration: Some(2.0),
            f_star: Some(0.75),
            case: Some(LayerCase::H),
            ..Params::paper()
        };
        let t = p.to_table();
        for key in t.keys() {
            assert!(KEYS.iter().any(|k| k.key == key), "undocumented key {key}");
        }
        assert_eq!(t.len(), KEYS.len(), "documented keys that Params lacks");
        let text = p.to_toml_documented("monolayer");
        let back: Params = text.parse::<toml::Table>().unwrap().try_into().unwrap();
        assert_eq!(back, p);
    }

    /// `compat = "stated"`, the reports' name of the stated model, reads as `none`, which stays
    /// what summaries write.
    #[test]
    fn compat_stated_is_none() {
        let mut t = toml::Table::new();
        t.insert("compat".into(), toml::Value::String("stated".into()));
        let p = Params::paper().with_overrides(&t).unwrap();
        assert_eq!(p.compat, Compat::Stated);
        assert_eq!(p.to_table()["compat"].as_str(), Some("none"));
    }

    #[test]
    fn overrides_and_errors() {
        let p = Params::paper();
        let mut o = toml::Table::new();
        let (k, v) = parse_set("mu_wall=0.2").unwrap();
        o.insert(k, v);
        let (k, v) = parse_set("restitution_law=constant").unwrap();
        o.insert(k, v);
        let (k, v) = parse_set("diameter=2").unwrap();
        o.insert(k, v);
        let q = p.with_overrides(&o).unwrap();
        assert_eq!(q.mu_wall, 0.2);
        assert_eq!(q.restitution_law, RestitutionLaw::Constant);
        assert_eq!(q.diameter, 2.0);

        let mut bad = toml::Table::new();
        bad.insert("mu_wal".into(), toml::Value::Float(0.1));
        let e = p.with_overrides(&bad).unwrap_err();
        assert!(e.to_string().contains("did you mean `mu_wall`"), "{e}");

        let mut bad = toml::Table::new();
        bad.insert("n".into(), toml::Value::String("many".into()));
        let e = p.with_overrides(&bad).unwrap_err();
        assert!(
            matches!(&e, ConfigError::WrongType { key, .. } if key == "n"),
            "{e}"
        );
        assert!(parse_set("novalue").is_err());
    }

    #[test]
    fn validation_names_the_key() {
        let bad = |f: fn(&mut Params), key: &str| {
            let mut p = Params::paper();
            f(&mut p);
            let e = validate_common(&p).unwrap_err().to_string();
            assert!(e.contains(key), "{e} should name {key}");
        };
        bad(|p| p.restitution = 1.5, "restitution");
        bad(|p| p.restitution = 0.0, "restitution");
        bad(|p| p.beta0 = -2.0, "beta0");
        bad(|p| p.mu_wall = -0.1, "mu_wall");
        bad(|p| p.diameter = f64::NAN, "diameter");
        bad(|p| p.box_gap = Some(0.9), "box_gap");
        bad(|p| p.gamma = -1.0, "gamma");
        bad(|p| p.cycles = 0, "cycles");
        bad(|p| p.gravity = f64::INFINITY, "gravity");
        assert!(validate_common(&Params::paper()).is_ok());
    }
}
