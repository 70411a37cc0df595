//! Checks of a resolved configuration that every scene shares; scene-specific checks live with
//! the scenes. Each refusal names the key, the value and the allowed range.

use super::{out_of_range, ConfigError, Params, BOX_MAX, MAX_PARTICLES, MAX_PHASES};

/// The widest size distribution, diameters in d [1 - p, 1 + p]: the starting lattices of the
/// scenes are spaced for spheres up to 1 + p diameters.
pub const MAX_POLYDISPERSITY: f64 = 0.2;
use crate::physics::model::{RestitutionLaw, TcScope, TcWalls};

/// Checks shared by every scene; scene-specific checks live with the scenes.
pub fn validate_common(p: &Params) -> Result<(), ConfigError> {
    check_sizes(p)?;
    check_materials(p)?;
    check_gravity(p)?;
    check_box(p)?;
    check_start(p)?;
    check_run(p)?;
    check_map(p)?;
    check_consistency(p)
}

/// `v` finite and > 0.
fn finite_pos(key: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(key, v, "a finite number > 0"))
    }
}

/// `v` finite and >= 0.
fn finite_nonneg(key: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(key, v, "a finite number >= 0"))
    }
}

/// A coefficient of restitution, in (0, 1].
fn restitution(key: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(out_of_range(key, v, "in (0, 1]"))
    }
}

/// A tangential restitution, in [-1, 1].
fn beta(key: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && (-1.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(out_of_range(key, v, "in [-1, 1]"))
    }
}

/// A side of the box, in [1, BOX_MAX] diameters (`why` adds to the message).
fn box_side(key: &'static str, v: f64, why: &str) -> Result<(), ConfigError> {
    if v.is_finite() && (1.0..=BOX_MAX).contains(&v) {
        Ok(())
    } else {
        Err(out_of_range(
            key,
            v,
            &format!("a number in [1, 1e6] (diameters){why}"),
        ))
    }
}

/// The number of spheres.
fn check_sizes(p: &Params) -> Result<(), ConfigError> {
    if p.n == 0 || p.n > MAX_PARTICLES {
        return Err(out_of_range(
            "n",
            p.n,
            &format!(
                "in [1, {MAX_PARTICLES}] (about 400 bytes of engine state a sphere; see \
                 config::MAX_PARTICLES)"
            ),
        ));
    }
    Ok(())
}

/// Sizes, density, the drive and the contact laws.
fn check_materials(p: &Params) -> Result<(), ConfigError> {
    finite_pos("diameter", p.diameter)?;
    finite_pos("density", p.density)?;
    finite_nonneg("frequency", p.frequency)?;
    finite_nonneg("gamma", p.gamma)?;
    restitution("restitution", p.restitution)?;
    if let Some(e) = p.restitution_wall {
        restitution("restitution_wall", e)?;
    }
    finite_nonneg("mu_ball", p.mu_ball)?;
    finite_nonneg("mu_wall", p.mu_wall)?;
    if let Some(m) = p.mu_bottom {
        finite_nonneg("mu_bottom", m)?;
    }
    beta("beta0", p.beta0)?;
    if let Some(b) = p.beta0_wall {
        beta("beta0_wall", b)?;
    }
    finite_nonneg("tc", p.tc)?;
    finite_nonneg("gravity", p.gravity)?;
    Ok(())
}

/// The tilt of gravity.
fn check_gravity(p: &Params) -> Result<(), ConfigError> {
    if !(p.tilt_deg.is_finite() && (0.0..90.0).contains(&p.tilt_deg)) {
        return Err(out_of_range("tilt_deg", p.tilt_deg, "in [0, 90)"));
    }
    if !p.tilt_azimuth_deg.is_finite() {
        return Err(out_of_range(
            "tilt_azimuth_deg",
            p.tilt_azimuth_deg,
            "a finite angle",
        ));
    }
    Ok(())
}

/// The box, the size distribution, the layer's depth and the packing.
fn check_box(p: &Params) -> Result<(), ConfigError> {
    box_side("box_width", p.box_width, "")?;
    if let Some(gap) = p.box_gap {
        box_side("box_gap", gap, ": the spheres must fit")?;
    }
    if !(p.polydispersity.is_finite() && (0.0..=MAX_POLYDISPERSITY).contains(&p.polydispersity)) {
        return Err(out_of_range(
            "polydispersity",
            p.polydispersity,
            &format!(
                "in [0, {MAX_POLYDISPERSITY}] (the starting lattices leave room for diameters up \
                 to {} d)",
                1.0 + MAX_POLYDISPERSITY
            ),
        ));
    }
    let d_max = 1.0 + p.polydispersity;
    let gap = p.box_gap.unwrap_or(p.box_width);
    if gap < d_max {
        return Err(out_of_range(
            "box_gap",
            gap,
            &format!(
                "at least the largest diameter, {d_max} d (polydispersity {})",
                p.polydispersity
            ),
        ));
    }
    finite_pos("layer_depth", p.layer_depth)?;
    if let Some(f_star) = p.f_star {
        finite_pos("f_star", f_star)?;
        let f = p.frequency_of_f_star(f_star);
        if (p.frequency - f).abs() > 1e-12 * f.abs() {
            return Err(out_of_range(
                "frequency",
                p.frequency,
                &format!("{f} Hz, what f_star = {f_star} gives: give one of frequency and f_star"),
            ));
        }
    }
    box_side("box_height", p.box_height, "")?;
    if let Some(phi) = p.packing_fraction {
        if !(phi.is_finite() && phi > 0.0 && phi <= 0.5) {
            return Err(out_of_range("packing_fraction", phi, "in (0, 0.5]"));
        }
    }
    Ok(())
}

/// The initial state.
fn check_start(p: &Params) -> Result<(), ConfigError> {
    for (key, v) in [
        ("initial_position", p.initial_position),
        ("initial_velocity", p.initial_velocity),
        ("initial_spin", p.initial_spin),
    ] {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(out_of_range(key, format!("{v:?}"), "three finite numbers"));
        }
    }
    finite_nonneg("initial_speed", p.initial_speed)?;
    finite_nonneg("initial_spin_rms", p.initial_spin_rms)?;
    Ok(())
}

/// The run's length, the engine's tolerances, the band, the sampling and the frames.
fn check_run(p: &Params) -> Result<(), ConfigError> {
    if p.cycles == 0 {
        return Err(out_of_range("cycles", p.cycles, "at least 1"));
    }
    if let Some(d) = p.duration {
        finite_pos("duration", d)?;
    }
    finite_nonneg("min_recoil_speed", p.min_recoil_speed)?;
    finite_pos("max_event_rate", p.max_event_rate)?;
    if !(p.plate_root_tol.is_finite() && p.plate_root_tol > 0.0 && p.plate_root_tol <= 1e-3) {
        return Err(out_of_range(
            "plate_root_tol",
            p.plate_root_tol,
            "in (0, 1e-3] drive periods",
        ));
    }
    if !(p.cell_factor.is_finite() && p.cell_factor >= 1.0) {
        return Err(out_of_range(
            "cell_factor",
            p.cell_factor,
            "a finite number >= 1",
        ));
    }
    if !(p.band_lo.is_finite() && p.band_hi.is_finite() && p.band_lo < p.band_hi) {
        return Err(out_of_range(
            "band_lo",
            p.band_lo,
            &format!("finite and below band_hi = {}", p.band_hi),
        ));
    }
    if p.phases == 0 || p.phases > MAX_PHASES {
        return Err(out_of_range(
            "phases",
            p.phases,
            &format!(
                "in [1, {MAX_PHASES}] (a sample every 0.36 degrees of the cycle at most; every \
                 measurement block keeps an accumulator per phase)"
            ),
        ));
    }
    if !(p.frame_interval.is_finite() && p.frame_interval > 0.0) {
        return Err(out_of_range(
            "frame_interval",
            p.frame_interval,
            "a finite number > 0 (seconds)",
        ));
    }
    if p.frequency > 0.0 && p.frame_interval > 1.0 / p.frequency {
        return Err(out_of_range(
            "frame_interval",
            p.frame_interval,
            &format!("at most one drive period ({} s)", 1.0 / p.frequency),
        ));
    }
    if p.tc_walls == TcWalls::Always && p.tc_scope == TcScope::Pairs {
        return Err(out_of_range(
            "tc_walls",
            "\"always\"",
            "`window` when tc_scope = \"pairs\" (TC then never touches a wall)",
        ));
    }
    Ok(())
}

/// The map model.
fn check_map(p: &Params) -> Result<(), ConfigError> {
    finite_nonneg("damping", p.damping)?;
    if !(p.kick_probability.is_finite() && p.kick_probability > 0.0 && p.kick_probability <= 1.0) {
        return Err(out_of_range(
            "kick_probability",
            p.kick_probability,
            "in (0, 1]",
        ));
    }
    if p.iterations == 0 {
        return Err(out_of_range("iterations", p.iterations, "at least 1"));
    }
    Ok(())
}

/// Keys that must agree with each other.
fn check_consistency(p: &Params) -> Result<(), ConfigError> {
    // The drive needs gravity to define Gamma, and the velocity law needs it for sqrt(g d).
    if p.gamma > 0.0 && p.frequency > 0.0 && p.gravity <= 0.0 {
        return Err(out_of_range(
            "gravity",
            p.gravity,
            "> 0 when the box is driven (gamma > 0)",
        ));
    }
    if p.gamma > 0.0 && p.frequency == 0.0 {
        return Err(out_of_range("frequency", p.frequency, "> 0 when gamma > 0"));
    }
    if p.restitution_law == RestitutionLaw::Velocity && p.gravity <= 0.0 {
        return Err(out_of_range(
            "restitution_law",
            "\"velocity\"",
            "`constant` when gravity = 0 (the velocity law's scale is sqrt(g d))",
        ));
    }
    Ok(())
}
