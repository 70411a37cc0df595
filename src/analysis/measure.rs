//! The velocity-distribution measurement of MD runs: [`Measurement`], an [`Observer`], takes
//! v_x and v_z of the particles in the height band at the sampling phases, and counts collisions
//! in the band, in blocks of cycles, into a [`MeasurementResult`] (docs/physics.md §6).
//!
//! Owns the band selection at sampling times and the block bookkeeping; the analysis of what it
//! gathered is [`super::result`].

use serde::{Deserialize, Serialize};

use super::histogram::Axis;
use super::result::{Band, Block, MeasurementResult, PhaseAcc};
use super::source::Source;
use super::AnalysisError;
use crate::config::BandReference;
use crate::engine::{CollisionRecord, Container};
use crate::run::{Observation, Observer};
use crate::scene::Setup;

/// Options of the MD measurement. Default: blocks of 50 cycles; v_x histogram on an asinh axis
/// of scale 0.01 sqrt(g d), |v_x| < 200 sqrt(g d), 500 bins per unit of asinh (0.2 % relative
/// resolution).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeasureOptions {
    pub block_cycles: u64,
    pub fine_axis: Axis,
}

impl MeasureOptions {
    /// `blocks` blocks over the measured part of a run of `total_cycles` cycles.
    pub fn for_run(setup: &Setup, total_cycles: u64, blocks: u64) -> MeasureOptions {
        let measured = total_cycles.saturating_sub(setup.params.warmup_cycles);
        MeasureOptions {
            block_cycles: (measured / blocks.max(1)).max(1),
            ..MeasureOptions::default()
        }
    }
}

impl Default for MeasureOptions {
    fn default() -> MeasureOptions {
        MeasureOptions {
            block_cycles: 50,
            fine_axis: Axis::Asinh {
                scale: 0.01,
                // As Axis::asinh(0.01, 200.0, 500): 500 bins per unit of u, |v| < 200.
                u_max: (20_000f64.asinh() * 500.0).ceil() / 500.0,
                bins: 2 * (20_000f64.asinh() * 500.0).ceil() as usize,
            },
        }
    }
}

/// The MD measurement observer (see the module documentation).
pub struct Measurement {
    band: Band,
    container: Container,
    period: f64,
    warmup: u64,
    block_cycles: u64,
    stream: u64,
    phases: u32,
    axis: Axis,
    result: MeasurementResult,
    /// Sorted by index. Events come in time order, so the block wanted is nearly always the
    /// last one (a map lookup per collision cost 1.4 % of the paper's run).
    blocks: Vec<Block>,
}

impl Measurement {
    pub fn new(setup: &Setup, opts: &MeasureOptions) -> Result<Measurement, AnalysisError> {
        if opts.block_cycles == 0 {
            return Err(AnalysisError::InvalidParameter("block_cycles = 0".into()));
        }
        let p = &setup.params;
        let band = Band::of_params(p, setup.world.container.width);
        Ok(Measurement {
            band,
            container: setup.world.container,
            period: setup.world.period,
            warmup: p.warmup_cycles,
            block_cycles: opts.block_cycles,
            stream: p.seed,
            phases: p.phases.max(1),
            axis: opts.fine_axis,
            result: MeasurementResult {
                source: Source::Md,
                velocity_unit_si: Some(setup.units.velocity()),
                band: Some(band),
                particles: setup.initial.len(),
                phases: p.phases.max(1),
                block_length: opts.block_cycles,
                map: None,
                blocks: Vec::new(),
            },
            blocks: Vec::new(),
        })
    }

    /// Height of the plate at time-within-period `tau`, when the band is measured from it.
    fn z_plate(&self, tau: f64) -> f64 {
        match self.band.reference {
            BandReference::Mean => 0.0,
            BandReference::Plate => self.container.z_box(self.container.omega * tau),
        }
    }

    fn block(&mut self, cycle: u64, tau: f64) -> &mut Block {
        let idx = (cycle - self.warmup) / self.block_cycles;
        let start = (self.warmup + idx * self.block_cycles) as f64;
        let k = match self.blocks.last() {
            Some(b) if b.index == idx => self.blocks.len() - 1,
            _ => match self.blocks.binary_search_by_key(&idx, |b| b.index) {
                Ok(k) => k,
                Err(k) => {
                    let b = Block::new(self.stream, idx, start, self.axis, self.phases as usize);
                    self.blocks.insert(k, b);
                    k
                }
            },
        };
        let b = &mut self.blocks[k];
        let t = cycle as f64 + tau / self.period;
        if t > b.end {
            b.end = t;
        }
        b
    }

    /// The result so far.
    pub fn result(&self) -> MeasurementResult {
        let mut r = self.result.clone();
        r.blocks = self.blocks.clone();
        r
    }

    pub fn into_result(self) -> MeasurementResult {
        let mut r = self.result;
        r.blocks = self.blocks;
        r
    }
}

impl Observer for Measurement {
    fn collision(&mut self, rec: &CollisionRecord) {
        if rec.time.cycle < self.warmup {
            return;
        }
        let in_band = self.band.contains(rec.point.z, self.z_plate(rec.time.tau));
        let b = self.block(rec.time.cycle, rec.time.tau);
        let k = rec.kind.index();
        b.collisions[k] += 1;
        if in_band {
            b.collisions_band[k] += 1;
        }
    }

    fn observe(&mut self, obs: &Observation<'_>) {
        let Some(j) = obs.phase else { return };
        if obs.time.cycle < self.warmup {
            return;
        }
        let z_plate = self.z_plate(obs.time.tau);
        let band = self.band;
        let b = self.block(obs.time.cycle, obs.time.tau);
        let j = j as usize;
        if b.phases.len() <= j {
            b.phases.resize(j + 1, PhaseAcc::default());
        }
        let mut count = 0;
        for (k, s) in obs.states.iter().enumerate() {
            if band.contains(s.r.z, z_plate) {
                // The camera's estimate: the displacement between the two frames over their
                // interval (the ball is in the band by its centre at the sampling instant).
                let v = match &obs.displacement {
                    Some(d) => (d.after[k].r - d.before[k].r) / d.interval,
                    None => s.v,
                };
                b.vx_hist.fill(v.x);
                b.vx.push(v.x);
                b.vz.push(v.z);
                b.phases[j].vx.push(v.x);
                count += 1;
            }
        }
        b.phases[j].observations += 1;
        b.phases[j].in_band += count;
    }

    fn save(&self) -> Option<(String, toml::Value)> {
        toml::Value::try_from(self.result())
            .ok()
            .map(|v| ("measurement".to_string(), v))
    }

    fn load(&mut self, _name: &str, state: &toml::Value) -> Result<(), String> {
        let r: MeasurementResult = state.clone().try_into().map_err(|e| e.to_string())?;
        if r.block_length == 0 {
            return Err("the saved measurement has blocks of 0 cycles".into());
        }
        // The blocks measured so far fix the block length: a run resumed to another end than
        // it was started for goes on filling blocks of that length (set from the new end,
        // the new cycles would fall into the saved blocks and overlap their spans).
        self.block_cycles = r.block_length;
        self.result.block_length = r.block_length;
        let mut blocks = r.blocks;
        blocks.sort_by_key(|b| b.index);
        if let Some(w) = blocks.windows(2).find(|w| w[0].index == w[1].index) {
            return Err(format!(
                "the saved measurement has block {} twice",
                w[0].index
            ));
        }
        self.blocks = blocks;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_fine_axis_is_the_documented_one() {
        assert_eq!(
            MeasureOptions::default().fine_axis,
            Axis::asinh(0.01, 200.0, 500).unwrap()
        );
    }
}
