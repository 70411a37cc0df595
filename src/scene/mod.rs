//! Scenes: named constructors that turn validated parameters into an engine world and an initial
//! state, registered in one table ([`SCENES`]) that also feeds `sidewall scenes`.
//!
//! Each scene models only what it needs: the single-particle scenes have no pair work, the plate
//! scene has no side or end walls, the cooling box has no drive and no gravity.

mod layer;

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use crate::config::{out_of_range, validate_common, ConfigError, Params, Units, WallSlip};
use crate::engine::{Container, Drive, ParticleState, SimError, Simulation, Walls, World};
use crate::physics::model::{Material, Restitution, RestitutionLaw, TcModel};

/// The seeded random generator used everywhere (a stable algorithm: PCG-64).
pub type SimRng = Pcg64;

/// What kind of system a scene builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneKind {
    Monolayer,
    Single,
    Plate,
    Cooling,
    /// The 3-D layer of Bizon et al. 1998 on a vibrated plate (its Fig. 1 patterns).
    Layer,
    /// The paper's discrete map model of a damped, randomly kicked particle (no engine).
    Map,
}

/// A registered scene.
pub struct SceneInfo {
    pub name: &'static str,
    pub kind: SceneKind,
    pub summary: &'static str,
    pub defaults: fn() -> Params,
}

/// All scenes, in the order `sidewall scenes` lists them.
pub const SCENES: &[SceneInfo] = &[
    SceneInfo {
        name: "monolayer",
        kind: SceneKind::Monolayer,
        summary:
            "the paper's N=130 monolayer: 48 d x 1.1 d x 200 d box, f=50 Hz, Gamma=20, mu_w=0.075",
        defaults: Params::paper,
    },
    SceneInfo {
        name: "single",
        kind: SceneKind::Single,
        summary: "one ball in the same oscillating box (Fig. 3 staircase, mu_w=0.4)",
        defaults: single_defaults,
    },
    SceneInfo {
        name: "plate",
        kind: SceneKind::Plate,
        summary: "one ball on an oscillating plate, no side or end walls (bouncing-ball checks)",
        defaults: plate_defaults,
    },
    SceneInfo {
        name: "cooling",
        kind: SceneKind::Cooling,
        summary: "closed static box, no gravity, elastic smooth walls: homogeneous cooling",
        defaults: cooling_defaults,
    },
    SceneInfo {
        name: "layer",
        kind: SceneKind::Layer,
        summary: "Bizon et al. 1998's 3-D layer: 60,000 spheres on a plate under a 100 d x 100 d \
                  box (Fig. 1 patterns; case=a..h)",
        defaults: layer::defaults,
    },
    SceneInfo {
        name: "map",
        kind: SceneKind::Map,
        summary: "the paper's discrete map model: v -> v exp(-gamma), replaced by N(0,1) with probability p",
        defaults: map_defaults,
    },
];

/// The scenes, one line each: name and summary.
pub fn list() -> String {
    SCENES
        .iter()
        .map(|s| format!("{:<10} {}\n", s.name, s.summary))
        .collect()
}

fn map_defaults() -> Params {
    Params {
        n: 1,
        warmup_cycles: 0,
        ..Params::paper()
    }
}

fn single_defaults() -> Params {
    Params {
        n: 1,
        mu_wall: 0.4,
        cycles: 100,
        warmup_cycles: 0,
        ..Params::paper()
    }
}

fn plate_defaults() -> Params {
    Params {
        n: 1,
        initial_position: [0.0, 0.0, 1.5 * 1.6e-3],
        initial_velocity: [0.0, 0.0, 0.0],
        cycles: 100,
        warmup_cycles: 0,
        ..Params::paper()
    }
}

fn cooling_defaults() -> Params {
    Params {
        n: 2000,
        frequency: 0.0,
        gamma: 0.0,
        gravity: 0.0,
        restitution: 0.9,
        restitution_wall: Some(1.0),
        restitution_law: RestitutionLaw::Constant,
        mu_ball: 0.0,
        mu_wall: 0.0,
        tc: 0.0,
        packing_fraction: Some(0.05),
        initial_speed: 0.1,
        duration: Some(1.0),
        warmup_cycles: 0,
        ..Params::paper()
    }
}

/// Look a scene up by name.
pub fn find(name: &str) -> Result<&'static SceneInfo, ConfigError> {
    SCENES
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| ConfigError::UnknownScene {
            name: name.to_string(),
            known: SCENES.iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
        })
}

/// A scene ready to run.
#[derive(Debug, Clone)]
pub struct Setup {
    pub scene: &'static str,
    pub kind: SceneKind,
    pub params: Params,
    pub units: Units,
    pub world: World,
    pub initial: Vec<ParticleState>,
    /// Each sphere's radius, reduced units (all `world.max_radius` without polydispersity).
    pub radii: Vec<f64>,
}

impl Setup {
    /// Whether the scene has a single ball (its summary reports the final state).
    pub fn single_particle(&self) -> bool {
        matches!(self.kind, SceneKind::Single | SceneKind::Plate)
    }
    /// Drive period in seconds, if driven.
    pub fn period_s(&self) -> Option<f64> {
        (self.params.frequency > 0.0).then(|| 1.0 / self.params.frequency)
    }
    /// A simulation of the scene from its initial state.
    pub fn simulation(&self) -> Result<Simulation, SimError> {
        Simulation::with_radii(self.world.clone(), &self.initial, &self.radii)
    }
}

/// Build scene `info` from parameters `p` (validated here).
pub fn build(info: &'static SceneInfo, p: &Params) -> Result<Setup, ConfigError> {
    validate_common(p)?;
    let p = scene_params(info, p)?;
    let units = Units::new(&p);
    let walls = match info.kind {
        SceneKind::Plate => Walls {
            ends: false,
            sides: false,
            lid: false,
        },
        _ => Walls {
            ends: true,
            sides: true,
            lid: true,
        },
    };
    let drive = match info.kind {
        SceneKind::Layer => Drive::Plate,
        _ => Drive::Box,
    };
    let world = world_from(
        &p,
        &units,
        walls,
        drive,
        matches!(
            info.kind,
            SceneKind::Monolayer | SceneKind::Cooling | SceneKind::Layer
        ),
    )?;
    check_grid(&world)?;
    let mut rng = SimRng::seed_from_u64(p.seed);
    let initial = initial_states(info.kind, &p, &units, &world, &mut rng)?;
    // Drawn last, so that equal spheres leave the initial state's draws as they were.
    let radii = radii(p.polydispersity, initial.len(), &mut rng);
    Ok(Setup {
        scene: info.name,
        kind: info.kind,
        params: p,
        units,
        world,
        initial,
        radii,
    })
}

/// The keys that only some scenes accept, checked, and what a scene derives from its keys
/// (the cooling box's side from its packing fraction).
fn scene_params(info: &SceneInfo, p: &Params) -> Result<Params, ConfigError> {
    let mut p = p.clone();
    match info.kind {
        SceneKind::Single | SceneKind::Plate => {
            if p.n != 1 {
                return Err(out_of_range(
                    "n",
                    p.n,
                    &format!("1 (scene `{}` has one ball)", info.name),
                ));
            }
        }
        SceneKind::Cooling => {
            if p.gamma != 0.0 || p.frequency != 0.0 {
                return Err(out_of_range(
                    "gamma",
                    p.gamma,
                    "0 with frequency = 0 (the cooling box is not driven)",
                ));
            }
            if let Some(phi) = p.packing_fraction {
                let side = (p.n as f64 * PI / 6.0 / phi).cbrt();
                p.box_width = side;
                p.box_gap = Some(side);
                p.box_height = side;
            }
        }
        // The map model has no engine state; its world is built from the (valid) box
        // defaults and never simulated.
        SceneKind::Monolayer | SceneKind::Layer | SceneKind::Map => {}
    }
    if p.case.is_some() && info.kind != SceneKind::Layer {
        return Err(out_of_range(
            "case",
            format!("\"{}\"", p.case.map_or("", |c| c.name())),
            "unset: `case` is a panel of the `layer` scene",
        ));
    }
    if info.kind != SceneKind::Cooling && p.frequency <= 0.0 {
        return Err(out_of_range(
            "frequency",
            p.frequency,
            "> 0 (the box is driven; gamma = 0 gives a static box)",
        ));
    }
    Ok(p)
}

/// The scene's initial state (positions, velocities, spins) in reduced units.
fn initial_states(
    kind: SceneKind,
    p: &Params,
    units: &Units,
    world: &World,
    rng: &mut SimRng,
) -> Result<Vec<ParticleState>, ConfigError> {
    Ok(match kind {
        SceneKind::Single | SceneKind::Plate => {
            let s = ParticleState {
                r: DVec3::from_array(p.initial_position) / units.length,
                v: DVec3::from_array(p.initial_velocity) / units.velocity(),
                w: DVec3::from_array(p.initial_spin) * units.time,
            };
            check_inside(world, s.r)?;
            vec![s]
        }
        SceneKind::Monolayer => {
            let positions = layered_lattice(world, p.n, rng)?;
            let mut states = random_velocities(positions, p, units, rng);
            if world.container.gap <= 1.0 {
                // A gap of exactly one diameter leaves no room across it: a ball with v_y != 0
                // would bounce between the touching sidewalls at zero distance for ever. With
                // v_y = 0 and spins about y only, every normal and slip stays in the x-z plane,
                // so v_y stays exactly 0.
                for s in &mut states {
                    s.v.y = 0.0;
                    s.w.x = 0.0;
                    s.w.z = 0.0;
                }
            }
            states
        }
        SceneKind::Cooling => {
            let positions = cubic_lattice(world, p.n, rng)?;
            random_velocities(positions, p, units, rng)
        }
        SceneKind::Layer => {
            let positions = layer::lattice(world, p.n, rng)?;
            layer::velocities(positions, p.initial_speed / units.velocity(), rng)
        }
        SceneKind::Map => Vec::new(),
    })
}

/// A radius as the engine stores it (an f32 value, exactly).
pub fn radius_on_f32_grid(r: f64) -> f64 {
    f64::from(r as f32)
}

/// Radii of `n` spheres whose diameters are uniform in d [1 - p, 1 + p] (the 1998 code's
/// `PDIAM (1 + 2 PDISP (U - 1/2))`), on the f32 grid; no draws for p = 0.
fn radii(p: f64, n: usize, rng: &mut SimRng) -> Vec<f64> {
    if p == 0.0 {
        return vec![0.5; n];
    }
    (0..n)
        .map(|_| radius_on_f32_grid(0.5 * (1.0 + p * (2.0 * rng.random::<f64>() - 1.0))))
        .collect()
}

/// The engine's world in reduced units.
fn world_from(
    p: &Params,
    u: &Units,
    walls: Walls,
    drive: Drive,
    pairs: bool,
) -> Result<World, ConfigError> {
    let g_red = p.gravity * u.time * u.time / u.length;
    let (st, ct) = p.tilt_deg.to_radians().sin_cos();
    let (sa, ca) = p.tilt_azimuth_deg.to_radians().sin_cos();
    let gravity = -g_red * DVec3::new(st * ca, st * sa, ct);
    let Oscillation { amp, omega, period } = oscillation(p, u);
    let gap = p.box_gap.unwrap_or(p.box_width);
    // The largest sphere (the radii drawn by `radii` round to at most this).
    let max_radius = radius_on_f32_grid(0.5 * (1.0 + p.polydispersity));
    check_room(p, walls, gap, gravity, 2.0 * max_radius, amp)?;
    let (ball, wall, bottom) = materials(p, g_red);
    Ok(World {
        max_radius,
        mass_law: p.mass_law,
        gravity,
        container: Container {
            width: p.box_width,
            gap,
            height: p.box_height,
            walls,
            amp,
            omega,
            drive,
        },
        ball,
        wall,
        bottom,
        tc: TcModel {
            tc: p.tc / u.time,
            scope: p.tc_scope,
            tangential: p.tc_tangential,
            bottom_tangential: p.tc_tangential_bottom.unwrap_or(p.tc_tangential),
            walls: p.tc_walls,
        },
        v_floor: p.min_recoil_speed / u.velocity(),
        max_event_rate: p.max_event_rate * u.time,
        root_tol: p.plate_root_tol * period,
        position_correction: p.position_correction,
        plate_prefilter: p.plate_prefilter,
        plate_band_entry: p.plate_band_entry,
        moving_wall_slip: p.sidewall_slip == WallSlip::Moving,
        wall_spin_sign: p.sidewall_spin.sign(),
        bottom_spin_sign: p.bottom_spin.sign(),
        pairs,
        cell_factor: p.cell_factor,
        crossing_new_cells: p.crossing_new_cells,
        event_queue: p.event_queue,
        particle_order: p.particle_order,
        period,
    })
}

/// The drive in reduced units: amplitude (d), angular frequency and period (time units).
struct Oscillation {
    amp: f64,
    omega: f64,
    period: f64,
}

fn oscillation(p: &Params, u: &Units) -> Oscillation {
    let omega_si = TAU * p.frequency;
    let driven = p.frequency > 0.0 && p.gamma > 0.0;
    Oscillation {
        amp: if driven {
            p.gamma * p.gravity / (omega_si * omega_si) / p.diameter
        } else {
            0.0
        },
        omega: if p.frequency > 0.0 {
            omega_si * u.time
        } else {
            0.0
        },
        period: if p.frequency > 0.0 {
            1.0 / (p.frequency * u.time)
        } else {
            1.0
        },
    }
}

/// Room for the largest sphere (diameter `d_max`) between the walls the box has.
fn check_room(
    p: &Params,
    walls: Walls,
    gap: f64,
    gravity: DVec3,
    d_max: f64,
    amp: f64,
) -> Result<(), ConfigError> {
    if walls.sides && gap <= 1.0 && gravity.y != 0.0 {
        return Err(out_of_range(
            "tilt_azimuth_deg",
            p.tilt_azimuth_deg,
            "0 or 180 when box_gap = 1 (a ball pressed onto both sidewalls cannot be simulated)",
        ));
    }
    if walls.lid && p.box_height <= d_max + 2.0 * amp {
        return Err(out_of_range(
            "box_height",
            p.box_height,
            &format!(
                "> {:.4} diameters (the largest diameter + 2 A/d)",
                d_max + 2.0 * amp
            ),
        ));
    }
    Ok(())
}

/// The ball-ball, ball-wall and ball-bottom materials (restitution laws scaled by sqrt(g d),
/// `g_red` being g in reduced units).
fn materials(p: &Params, g_red: f64) -> (Material, Material, Material) {
    let v_scale = g_red.sqrt();
    let restitution = |e: f64| Restitution {
        e_min: e,
        law: p.restitution_law,
        v_scale,
    };
    let e_wall = p.restitution_wall.unwrap_or(p.restitution);
    let beta_wall = p.beta0_wall.unwrap_or(p.beta0);
    (
        Material {
            restitution: restitution(p.restitution),
            mu: p.mu_ball,
            beta0: p.beta0,
        },
        Material {
            restitution: restitution(e_wall),
            mu: p.mu_wall,
            beta0: beta_wall,
        },
        Material {
            restitution: restitution(e_wall),
            mu: p.mu_bottom.unwrap_or(p.mu_wall),
            beta0: beta_wall,
        },
    )
}

fn check_inside(world: &World, r: DVec3) -> Result<(), ConfigError> {
    let c = &world.container;
    let rad = world.max_radius;
    let bad = |axis: &str, lo: f64, hi: f64, v: f64| ConfigError::OutOfRange {
        key: "initial_position",
        value: format!("{axis} = {v} d"),
        allowed: format!(
            "{axis} in [{lo}, {hi}] d (the ball must start inside the box, clear of the walls)"
        ),
    };
    if c.walls.ends && !(rad..=c.width - rad).contains(&r.x) {
        return Err(bad("x", rad, c.width - rad, r.x));
    }
    if c.walls.sides && !(rad..=c.gap - rad).contains(&r.y) {
        return Err(bad("y", rad, c.gap - rad, r.y));
    }
    let top = if c.walls.lid {
        c.height - rad
    } else {
        f64::INFINITY
    };
    if !(rad..=top).contains(&r.z) {
        return Err(bad("z", rad, top, r.z));
    }
    Ok(())
}

/// The pair search's grid has at most this many cells (4 bytes each, 512 MiB).
const MAX_CELLS: f64 = (1u64 << 27) as f64;

/// Refuse a box whose pair-search grid would not fit in memory (checked before it is built).
fn check_grid(world: &World) -> Result<(), ConfigError> {
    if !world.pairs {
        return Ok(());
    }
    let c = &world.container;
    let cell = world.cell_factor * 2.0 * world.max_radius;
    let (z_lo, z_hi) = c.z_range();
    let cells: f64 = [c.width, c.gap, z_hi - z_lo]
        .iter()
        .map(|e| (e / cell).floor().max(1.0) + 2.0)
        .product();
    if cells > MAX_CELLS {
        return Err(ConfigError::DoesNotFit(format!(
            "the {} d x {} d x {} d box needs {cells:.2e} cells of {cell} d for the pair search, \
             more than {MAX_CELLS:.2e}: make the box smaller or cell_factor larger",
            c.width, c.gap, c.height
        )));
    }
    Ok(())
}

/// Balls on a square lattice in x-z (spacing 1.1 times the largest diameter, small jitter,
/// random y in the gap), rows from just above the plate's highest position upward.
fn layered_lattice(world: &World, n: usize, rng: &mut SimRng) -> Result<Vec<DVec3>, ConfigError> {
    let c = &world.container;
    let rad = world.max_radius;
    let spacing = 1.1 * (2.0 * rad);
    let jitter = 0.02;
    let per_row = (((c.width - 2.0 * rad - 2.0 * jitter) / spacing).floor() as usize) + 1;
    let z0 = c.amp + rad + jitter + 0.01;
    let z_top = c.height - c.amp - rad - jitter;
    let rows = if z_top >= z0 {
        ((z_top - z0) / spacing).floor() as usize + 1
    } else {
        0
    };
    let capacity = per_row * rows;
    if n > capacity {
        return Err(ConfigError::DoesNotFit(format!(
            "`n` = {n}: at most {capacity} spheres fit the {} d x {} d box on the starting lattice \
             ({per_row} per row, {rows} rows)",
            c.width, c.height
        )));
    }
    let x_span = (per_row - 1) as f64 * spacing;
    let x0 = 0.5 * (c.width - x_span);
    let y_free = (c.gap - 2.0 * rad).max(0.0);
    Ok((0..n)
        .map(|k| {
            let (row, col) = (k / per_row, k % per_row);
            let jx = jitter * (2.0 * rng.random::<f64>() - 1.0);
            let jz = jitter * (2.0 * rng.random::<f64>() - 1.0);
            DVec3::new(
                x0 + col as f64 * spacing + jx,
                rad + y_free * rng.random::<f64>(),
                z0 + row as f64 * spacing + jz,
            )
        })
        .collect())
}

/// Balls on a cubic lattice filling a box (cooling), with small jitter.
fn cubic_lattice(world: &World, n: usize, rng: &mut SimRng) -> Result<Vec<DVec3>, ConfigError> {
    let c = &world.container;
    let rad = world.max_radius;
    let d_max = 2.0 * rad;
    let k = (n as f64).cbrt().ceil() as usize;
    let spacing = |l: f64| (l - 2.0 * rad) / (k as f64);
    let (sx, sy, sz) = (spacing(c.width), spacing(c.gap), spacing(c.height));
    let s_min = sx.min(sy).min(sz);
    if s_min < 1.001 * d_max {
        return Err(ConfigError::DoesNotFit(format!(
            "`n` = {n}: does not fit the {:.3} d cubic box on the starting lattice (spacing {s_min:.4} d < 1)",
            c.width
        )));
    }
    let jitter = 0.25 * (s_min - d_max).min(1.0);
    let mut out = Vec::with_capacity(n);
    'fill: for iz in 0..k {
        for iy in 0..k {
            for ix in 0..k {
                if out.len() == n {
                    break 'fill;
                }
                let mut j = || jitter * (2.0 * rng.random::<f64>() - 1.0);
                out.push(DVec3::new(
                    rad + (ix as f64 + 0.5) * sx + j(),
                    rad + (iy as f64 + 0.5) * sy + j(),
                    rad + (iz as f64 + 0.5) * sz + j(),
                ));
            }
        }
    }
    Ok(out)
}

fn random_velocities(
    positions: Vec<DVec3>,
    p: &Params,
    u: &Units,
    rng: &mut SimRng,
) -> Vec<ParticleState> {
    let sv = p.initial_speed / u.velocity();
    let sw = p.initial_spin_rms * u.time;
    let mut gauss3 = |s: f64| {
        let x: f64 = rng.sample(StandardNormal);
        let y: f64 = rng.sample(StandardNormal);
        let z: f64 = rng.sample(StandardNormal);
        s * DVec3::new(x, y, z)
    };
    positions
        .into_iter()
        .map(|r| ParticleState {
            r,
            v: gauss3(sv),
            w: gauss3(sw),
        })
        .collect()
}
