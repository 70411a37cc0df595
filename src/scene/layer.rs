//! The `layer` scene: the 3-D vibrated layer of Bizon et al., Phys. Rev. Lett. 80, 57 (1998),
//! Fig. 1, as the 1998 code sets it up (docs/physics.md §9): 60,000 spheres of 1 %
//! polydispersity on a plate oscillating under a stationary square box and lid, and the
//! code's fresh start.

use glam::DVec3;
use rand::Rng;

use super::SimRng;
use crate::config::{ConfigError, LayerCase, Params};
use crate::engine::{ParticleState, World};
use crate::physics::model::RestitutionLaw;

/// The 1998 code's length unit, a "cell", in d: its mean diameter is 0.95 cells.
const D_PER_CELL: f64 = 1.0 / 0.95;
/// Height of the code's lid above the plate's lowest position: 50 cells less the 0.001-cell
/// offsets of lid and plate (`ZBSIZE - WOFFSET`, `WOFFSET`).
const CODE_BOX_HEIGHT: f64 = (50.0 - 0.002) * D_PER_CELL;
/// The code's fresh-start speeds: v_z uniform in [-0.05, 0.05) cells per sqrt(cell/g), that is
/// half-width 0.05 / sqrt(0.95) in sqrt(g d); its rms is that over sqrt(3).
const CODE_VZ_HALF_WIDTH: f64 = 0.05 * 1.025_978_352_085_154_2; // 0.05 sqrt(D_PER_CELL)

/// The layer's defaults: the 1998 code's set-up (`configure_source` of the benchmark), panel h.
pub(super) fn defaults() -> Params {
    let case = LayerCase::H;
    let info = case.info();
    let diameter = 1e-3;
    let gravity = 9.81;
    let mut p = Params {
        n: 60_000,
        diameter,
        gamma: info.gamma,
        f_star: Some(info.f_star),
        case: Some(case),
        restitution: 0.7,
        restitution_wall: None,
        restitution_law: RestitutionLaw::Velocity,
        mu_ball: 0.5,
        mu_wall: 0.5,
        mu_bottom: None,
        beta0: 0.35,
        beta0_wall: None,
        tc: 0.0,
        polydispersity: 0.01,
        gravity,
        box_width: 100.0,
        box_gap: None,
        box_height: CODE_BOX_HEIGHT,
        initial_speed: CODE_VZ_HALF_WIDTH / 3f64.sqrt() * (gravity * diameter).sqrt(),
        initial_spin_rms: 0.0,
        cycles: case.cycles(),
        warmup_cycles: 0,
        phases: 32,
        ..Params::paper()
    };
    p.frequency = p.frequency_of_f_star(info.f_star);
    p
}

/// The 1998 code's fresh start (`pl_init` in `plist.c`), in d: square layers of
/// `nx` x `ny` sites, `nx = floor(0.75 W_x / d)`, at spacings `s = W / (nx + 1)`, shifted by
/// -s/4 and +s/4 on alternate layers (in x and y), 1.3 d apart from 0.55 d above the plate's
/// mean position, each site jittered one-sidedly by U (s_x - d)/4 in x and 0.05 d U in y and z;
/// the balls left over after the full layers sit on evenly spread sites of one more layer (the
/// code puts them on a coarser square grid and a row; docs/physics.md §9.2).
pub(super) fn lattice(
    world: &World,
    n: usize,
    rng: &mut SimRng,
) -> Result<Vec<DVec3>, ConfigError> {
    let c = &world.container;
    let d_max = 2.0 * world.max_radius;
    let sites = |w: f64| (0.75 * w).floor().max(1.0) as usize;
    let (nx, ny) = (sites(c.width), sites(c.gap));
    let (sx, sy) = (c.width / (nx + 1) as f64, c.gap / (ny + 1) as f64);
    let jitter_x = 0.25 * (sx - 1.0);
    let (jitter_y, jitter_z, layer_dz, z0) = (0.05, 0.05, 1.3, 0.55);
    // Neighbours on a layer are at least s - jitter apart, and the lowest layer clears the plate.
    if 0.75 * sx.min(sy) + 0.25 < d_max + jitter_y || z0 - world.max_radius <= 0.0 {
        return Err(ConfigError::DoesNotFit(format!(
            "the {} d x {} d layer box is too small for the starting lattice ({nx} x {ny} sites \
             at {sx:.3} d x {sy:.3} d)",
            c.width, c.gap
        )));
    }
    let per_layer = nx * ny;
    let layers = n.div_ceil(per_layer);
    let top = z0 + layer_dz * (layers.saturating_sub(1)) as f64 + jitter_z + world.max_radius;
    let lid = c.lid_level(0.0);
    if top >= lid {
        return Err(ConfigError::DoesNotFit(format!(
            "`n` = {n}: {layers} starting layers of {nx} x {ny} reach z = {top:.3} d, above the lid \
             at {lid:.3} d: make the box wider or taller"
        )));
    }
    let full = n / per_layer;
    let rest = n - full * per_layer;
    let mut out = Vec::with_capacity(n);
    let mut place = |layer: usize, site: usize, rng: &mut SimRng| {
        let shift = if layer.is_multiple_of(2) { -0.25 } else { 0.25 };
        let (m, k) = (site / ny, site % ny);
        out.push(DVec3::new(
            sx * ((m + 1) as f64 + shift) + jitter_x * rng.random::<f64>(),
            sy * ((k + 1) as f64 + shift) + jitter_y * rng.random::<f64>(),
            z0 + layer_dz * layer as f64 + jitter_z * rng.random::<f64>(),
        ));
    };
    for layer in 0..full {
        for site in 0..per_layer {
            place(layer, site, rng);
        }
    }
    for k in 0..rest {
        place(full, k * per_layer / rest, rng);
    }
    Ok(out)
}

/// The code's fresh-start velocities: v_x = v_y = 0, no spin, v_z uniform with rms
/// `rms_vz` (reduced), less its mean so that the layer starts without momentum (the code
/// instead gives the last ball minus the sum of the others, -7.3 sqrt(g d) in panel h).
pub(super) fn velocities(
    positions: Vec<DVec3>,
    rms_vz: f64,
    rng: &mut SimRng,
) -> Vec<ParticleState> {
    let half = 3f64.sqrt() * rms_vz;
    let vz: Vec<f64> = (0..positions.len())
        .map(|_| half * (2.0 * rng.random::<f64>() - 1.0))
        .collect();
    let mean = vz.iter().sum::<f64>() / vz.len().max(1) as f64;
    positions
        .into_iter()
        .zip(vz)
        .map(|(r, vz)| ParticleState {
            r,
            v: DVec3::new(0.0, 0.0, vz - mean),
            w: DVec3::ZERO,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_code_constants_in_diameters() {
        assert!((CODE_BOX_HEIGHT - 49.998 / 0.95).abs() < 1e-12);
        assert!((CODE_VZ_HALF_WIDTH - 0.05 * D_PER_CELL.sqrt()).abs() < 1e-15);
        let p = defaults();
        // f* = f sqrt(H / g).
        let f_star = p.frequency * (p.layer_depth * p.diameter / p.gravity).sqrt();
        assert!((f_star - 0.75).abs() < 1e-14, "{f_star}");
    }
}
