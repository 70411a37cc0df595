//! The mergeable record of a measurement ([`MeasurementResult`]: MD runs and the map model
//! alike), the band it was taken in, and its analysis ([`MeasurementResult::summary`]) into a
//! [`MeasurementSummary`] with block-jackknife error bars (docs/physics.md §6).
//!
//! Error bars ("block jackknife"): the data are cut into blocks (MD: consecutive runs of
//! `block_cycles` cycles, per seed; map: independent random streams), long enough to be nearly
//! independent. For every quantity theta (sigma, P(0) sigma, kurtosis, the fit parameters, the
//! local alpha, the collision ratio, per-phase values) the estimate is recomputed with each block
//! left out, and err = sqrt((n - 1)/n sum_i (theta_(i) - mean)^2). For a plain mean over equal
//! blocks this is exactly batch means (std of block means / sqrt(n)); for nonlinear estimators
//! (fits to sparse tails) it is better behaved, because every estimate uses (n - 1)/n of the data.
//! Leave-one-out fits use the full fit's |c| range. With fewer than two non-empty blocks the
//! `*_err` fields are `None`; the fits' formal errors are always reported as `*_formal_err`.
//!
//! Knows nothing of how the data were produced beyond its [`Source`] (`super::source`): the MD
//! observer is [`super::measure`], the map model [`crate::map`] (which adds its exact values to
//! a summary, [`crate::map::summary`]). The summary's types are in `super::summary`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::distribution::Distribution;
use super::fit::{
    fit_stretched, local_alpha, FitOptions, FitRange, LocalAlpha, LocalNorm, StretchedExpFit,
};
use super::histogram::{Axis, Histogram, Moments};
use super::source::{MapInfo, Source};
use super::summary::{
    AnalysisOptions, BandSummary, FitSummary, MeasurementSummary, PhaseSummary, PhaseVariation,
};
use super::AnalysisError;
use crate::config::{BandReference, Params};
use crate::engine::CollisionKind;

/// The measurement band (reduced units: heights in d): the balls whose centre is at a height h
/// with `lo <= h < hi`, h measured from the band's reference (the box's mean bottom, or the
/// moving plate). Half-open, so that adjacent bands share no ball; the measurement, the
/// recording's live histograms and the collision counts in the band all use [`Band::contains`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub lo: f64,
    pub hi: f64,
    pub reference: BandReference,
    /// Box width, d (the band's area is width * (hi - lo)).
    pub width: f64,
}

impl Band {
    /// The band of parameters `p` (`band_lo`, `band_hi`, `band_reference`) in a box `width` wide.
    pub fn of_params(p: &Params, width: f64) -> Band {
        Band {
            lo: p.band_lo,
            hi: p.band_hi,
            reference: p.band_reference,
            width,
        }
    }

    /// Whether a centre at lab height `z` is in the band while the plate is at `z_plate` (read
    /// only with [`BandReference::Plate`]).
    #[inline]
    pub fn contains(&self, z: f64, z_plate: f64) -> bool {
        let h = match self.reference {
            BandReference::Mean => z,
            BandReference::Plate => z - z_plate,
        };
        self.lo <= h && h < self.hi
    }
}

/// Accumulators of one sampling phase in one block.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PhaseAcc {
    /// Observations taken at this phase.
    pub observations: u64,
    /// Particles found in the band, summed over observations.
    pub in_band: u64,
    pub vx: Moments,
}

impl PhaseAcc {
    fn merge(&mut self, o: &PhaseAcc) {
        self.observations += o.observations;
        self.in_band += o.in_band;
        self.vx.merge(&o.vx);
    }
}

/// Everything accumulated in one block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// Independent stream: the seed of the run.
    pub stream: u64,
    /// Block index within the stream (MD: (cycle - warmup) / block_cycles).
    pub index: u64,
    /// Start of the block (MD: cycles; map: 0).
    pub start: f64,
    /// Latest time seen in the block (MD: cycles; map: iterations), for rates.
    pub end: f64,
    /// Histogram of v_x (reduced units for MD).
    pub vx_hist: Histogram,
    pub vx: Moments,
    pub vz: Moments,
    pub phases: Vec<PhaseAcc>,
    /// All collisions by kind ([`CollisionKind::index`]).
    pub collisions: [u64; 5],
    /// Collisions whose contact point is in the band, by kind.
    pub collisions_band: [u64; 5],
}

impl Block {
    pub fn new(stream: u64, index: u64, start: f64, axis: Axis, phases: usize) -> Block {
        Block {
            stream,
            index,
            start,
            end: start,
            vx_hist: Histogram::new(axis),
            vx: Moments::default(),
            vz: Moments::default(),
            phases: vec![PhaseAcc::default(); phases],
            collisions: [0; 5],
            collisions_band: [0; 5],
        }
    }

    /// Add another accumulation of the same block (e.g. a resumed run's part).
    pub fn merge(&mut self, o: &Block) -> Result<(), AnalysisError> {
        self.vx_hist.merge(&o.vx_hist)?;
        self.start = self.start.min(o.start);
        self.end = self.end.max(o.end);
        self.vx.merge(&o.vx);
        self.vz.merge(&o.vz);
        if self.phases.len() < o.phases.len() {
            self.phases.resize(o.phases.len(), PhaseAcc::default());
        }
        for (a, b) in self.phases.iter_mut().zip(&o.phases) {
            a.merge(b);
        }
        for k in 0..5 {
            self.collisions[k] += o.collisions[k];
            self.collisions_band[k] += o.collisions_band[k];
        }
        Ok(())
    }

    /// Covered length (cycles or iterations).
    pub fn span(&self) -> f64 {
        (self.end - self.start).max(0.0)
    }
}

/// The mergeable record of a measurement (serialisable; merge shards and seeds with
/// [`MeasurementResult::merge`], then call [`MeasurementResult::summary`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementResult {
    pub source: Source,
    /// Velocity unit in m/s (sqrt(g d)) for MD; `None` for the map.
    pub velocity_unit_si: Option<f64>,
    pub band: Option<Band>,
    /// Particles in the system (for rates per particle).
    pub particles: usize,
    /// Sampling phases per cycle (0 for the map).
    pub phases: u32,
    /// Block length: cycles (MD) or iterations (map).
    pub block_length: u64,
    pub map: Option<MapInfo>,
    /// Sorted by (stream, index).
    pub blocks: Vec<Block>,
}

impl MeasurementResult {
    /// A result of caller-supplied samples: one [`Block`] per independent batch (each filled
    /// with `vx_hist` and `vx`; all on the same axis), analysed like a measurement.
    pub fn from_blocks(mut blocks: Vec<Block>) -> MeasurementResult {
        blocks.sort_by_key(|b| (b.stream, b.index));
        MeasurementResult {
            source: Source::Samples,
            velocity_unit_si: None,
            band: None,
            particles: 1,
            phases: 0,
            block_length: 0,
            map: None,
            blocks,
        }
    }

    /// Combine with another result of the same measurement (another seed, or another part of the
    /// same run): blocks with the same (stream, index) are added, others kept side by side.
    /// Counts add exactly, so the merge is associative and order-independent for the histograms.
    pub fn merge(&mut self, other: &MeasurementResult) -> Result<(), AnalysisError> {
        let same = self.source == other.source
            && self.velocity_unit_si == other.velocity_unit_si
            && self.band == other.band
            && self.particles == other.particles
            && self.phases == other.phases
            && self.block_length == other.block_length
            && match (&self.map, &other.map) {
                (Some(a), Some(b)) => a.damping == b.damping && a.p == b.p,
                (None, None) => true,
                _ => false,
            };
        if !same {
            return Err(AnalysisError::Incompatible(
                "results of different measurements (source, band, units, phases, block length or map parameters differ)".into(),
            ));
        }
        if let (Some(a), Some(b)) = (&mut self.map, &other.map) {
            a.iterations += b.iterations;
        }
        for ob in &other.blocks {
            match self
                .blocks
                .binary_search_by_key(&(ob.stream, ob.index), |b| (b.stream, b.index))
            {
                Ok(i) => self.blocks[i].merge(ob)?,
                Err(i) => self.blocks.insert(i, ob.clone()),
            }
        }
        Ok(())
    }

    /// The summary with default options (of a map result, [`crate::map::summary`] adds the
    /// exact values).
    pub fn summary(&self) -> Result<MeasurementSummary, AnalysisError> {
        self.summary_with(&AnalysisOptions::default())
    }

    /// The length each block covers. A block followed by a later one of its stream is
    /// complete and covers its whole length; the last of a stream covers up to its last
    /// event. (Every block's span up to its last event cost it about one mean time between
    /// events, so the covered time, and the rates per unit time, depended on the blocking:
    /// a run resumed with a different block length did not agree with one run.)
    fn spans(&self) -> Vec<f64> {
        let len = self.block_length as f64;
        self.blocks
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let complete = self
                    .blocks
                    .get(k + 1)
                    .is_some_and(|n| n.stream == b.stream && n.index > b.index);
                if complete {
                    len.max(b.span())
                } else {
                    b.span()
                }
            })
            .collect()
    }

    /// All blocks added together.
    pub fn pooled(&self) -> Result<Block, AnalysisError> {
        let first = self
            .blocks
            .first()
            .ok_or_else(|| AnalysisError::NoData("no blocks".into()))?;
        let mut total = Block::new(0, 0, first.start, first.vx_hist.axis, self.phases as usize);
        total.end = first.start;
        let mut span = 0.0;
        for (b, s) in self.blocks.iter().zip(self.spans()) {
            total.merge(b)?;
            span += s;
        }
        // `start`/`end` of the pooled block: total covered length.
        total.start = 0.0;
        total.end = span;
        Ok(total)
    }

    /// The analysis (see the module documentation for the error bars).
    pub fn summary_with(
        &self,
        opts: &AnalysisOptions,
    ) -> Result<MeasurementSummary, AnalysisError> {
        let total = self.pooled()?;
        if total.vx.count == 0 {
            return Err(AnalysisError::NoData("no velocity samples".into()));
        }
        let c_axis = Axis::centred(opts.c_bin, opts.c_half_bins)?;
        let full = estimate(&total, &c_axis, opts, None)?;
        let (blocks, jk) = self.leave_one_out(&total, &full, &c_axis, opts)?;
        let unit = self.velocity_unit_si;
        let local = full.local.as_ref().ok();
        let (wall_ball_ratio, wall_ball_ratio_err) = match (self.source, full.ratio.is_finite()) {
            (Source::Md, true) => (Some(full.ratio), jk.err(|e| e.ratio)),
            _ => (None, None),
        };
        let sigma_x_err = jk.err(|e| e.sigma_x);
        Ok(MeasurementSummary {
            source: self.source,
            samples: total.vx.count,
            blocks,
            error_method: if blocks >= 2 {
                "block_jackknife".into()
            } else {
                "none (fewer than 2 blocks)".into()
            },
            sigma_x: full.sigma_x,
            sigma_x_err,
            sigma_x_si: unit.map(|u| full.sigma_x * u),
            sigma_x_si_err: unit.and_then(|u| sigma_x_err.map(|e| e * u)),
            sigma_z: (total.vz.count > 0).then_some(full.sigma_z),
            sigma_z_err: jk.err(|e| e.sigma_z),
            mean_c: full.mean_c,
            p0_sigma: full.p0_sigma,
            p0_sigma_err: jk.err(|e| e.p0_sigma),
            kurtosis: full.kurtosis,
            kurtosis_err: jk.err(|e| e.kurtosis),
            fit: fit_summary(&full, &jk),
            fit_error: full.fit.as_ref().err().map(|e| e.to_string()),
            alpha_local: local.map(|l| l.alpha),
            alpha_local_err: jk.err(|e| e.local.as_ref().map_or(f64::NAN, |l| l.alpha)),
            alpha_local_formal_err: local.map(|l| l.alpha_err),
            alpha_local_norm: opts.local.norm,
            alpha_local_error: full.local.as_ref().err().map(|e| e.to_string()),
            wall_ball_ratio,
            wall_ball_ratio_err,
            wall_ball_ratio_per_ball: wall_ball_ratio.map(|r| r / 2.0),
            band: self.band_summary(&total, &jk),
            collision_rates: self.collision_rates(&total),
            phases: phase_summaries(&total, &jk),
            phase_variation: (self.source == Source::Md && total.phases.len() >= 2)
                .then(|| phase_variation(&full, &jk)),
            exact: None,
            histogram: full.dist.bins.clone(),
        })
    }

    /// The blocks with samples, and the estimates without each of them in turn (with the full
    /// fit's range) when there are at least two.
    fn leave_one_out(
        &self,
        total: &Block,
        full: &Estimates,
        c_axis: &Axis,
        opts: &AnalysisOptions,
    ) -> Result<(usize, LeaveOneOut), AnalysisError> {
        let used: Vec<(&Block, f64)> = (self.blocks.iter().zip(self.spans()))
            .filter(|(b, _)| b.vx.count > 0)
            .collect();
        let fixed = full.fit.as_ref().ok().map(|f| FitOptions {
            range: FitRange::Fixed {
                c_min: f.range[0],
                c_max: f.range[1],
            },
            ..opts.fit
        });
        let mut loo = Vec::new();
        if used.len() >= 2 {
            for &(b, span) in &used {
                let rest = without(total, b, span)?;
                loo.push(estimate(&rest, c_axis, opts, fixed.as_ref())?);
            }
        }
        Ok((used.len(), LeaveOneOut(loo)))
    }

    /// Collisions and band statistics (MD only).
    fn band_summary(&self, total: &Block, jk: &LeaveOneOut) -> Option<BandSummary> {
        self.band.map(|band| {
            let obs: u64 = total.phases.iter().map(|p| p.observations).sum();
            let in_band: u64 = total.phases.iter().map(|p| p.in_band).sum();
            let mean_count = in_band as f64 / obs.max(1) as f64;
            let cycles = total.span();
            let sw = total.collisions_band[CollisionKind::BallSidewall.index()] as f64;
            let bb = total.collisions_band[CollisionKind::BallBall.index()] as f64;
            let per_band =
                |n: f64| (mean_count > 0.0 && cycles > 0.0).then(|| n / (mean_count * cycles));
            BandSummary {
                mean_count,
                mean_count_err: jk.err(|e| e.mean_count),
                areal_density: mean_count / (band.width * (band.hi - band.lo)),
                collisions: named(&total.collisions_band),
                sidewall_rate_per_band_particle: per_band(sw),
                ball_ball_rate_per_band_particle: per_band(2.0 * bb),
            }
        })
    }

    /// Collisions of each kind per particle and cycle (MD only).
    fn collision_rates(&self, total: &Block) -> Option<BTreeMap<String, f64>> {
        (self.source == Source::Md).then(|| {
            let denom = self.particles as f64 * total.span();
            named(&total.collisions)
                .into_iter()
                .map(|(k, n)| (k, if denom > 0.0 { n as f64 / denom } else { 0.0 }))
                .collect()
        })
    }
}

/// The leave-one-block-out estimates, for jackknife error bars.
struct LeaveOneOut(Vec<Estimates>);

impl LeaveOneOut {
    /// The jackknife error of the quantity `f` picks from each estimate.
    fn err(&self, f: impl Fn(&Estimates) -> f64) -> Option<f64> {
        jackknife(&self.0.iter().map(f).collect::<Vec<_>>())
    }
}

fn fit_summary(full: &Estimates, jk: &LeaveOneOut) -> Option<FitSummary> {
    full.fit.as_ref().ok().map(|f| FitSummary {
        a: f.a,
        b: f.b,
        alpha: f.alpha,
        a_err: jk.err(|e| e.fit.as_ref().map_or(f64::NAN, |g| g.a)),
        b_err: jk.err(|e| e.fit.as_ref().map_or(f64::NAN, |g| g.b)),
        alpha_err: jk.err(|e| e.fit.as_ref().map_or(f64::NAN, |g| g.alpha)),
        a_formal_err: f.a_err,
        b_formal_err: f.b_err,
        alpha_formal_err: f.alpha_err,
        range: f.range,
        chi2: f.chi2,
        ndf: f.ndf,
        points: f.points,
    })
}

fn phase_summaries(total: &Block, jk: &LeaveOneOut) -> Vec<PhaseSummary> {
    (0..total.phases.len())
        .map(|j| {
            let p = &total.phases[j];
            PhaseSummary {
                phase: j as u32,
                observations: p.observations,
                mean_count: p.in_band as f64 / p.observations.max(1) as f64,
                mean_count_err: jk.err(|e| e.phase_count.get(j).copied().unwrap_or(f64::NAN)),
                sigma_x: p.vx.rms(),
                sigma_x_err: jk.err(|e| e.phase_sigma.get(j).copied().unwrap_or(f64::NAN)),
            }
        })
        .collect()
}

fn phase_variation(full: &Estimates, jk: &LeaveOneOut) -> PhaseVariation {
    let v = |k: usize| (full.variation[k], jk.err(|e| e.variation[k]));
    PhaseVariation {
        density: v(0).0,
        density_err: v(0).1,
        sigma_x: v(1).0,
        sigma_x_err: v(1).1,
        kurtosis: v(2).0,
        kurtosis_err: v(2).1,
    }
}

fn named(counts: &[u64; 5]) -> BTreeMap<String, u64> {
    CollisionKind::ALL
        .iter()
        .map(|k| (k.name().to_string(), counts[k.index()]))
        .collect()
}

/// `total` without block `b`, which covers `span` (exact for counts).
fn without(total: &Block, b: &Block, span: f64) -> Result<Block, AnalysisError> {
    let mut r = total.clone();
    r.vx_hist.subtract(&b.vx_hist)?;
    r.vx = total.vx.without(&b.vx);
    r.vz = total.vz.without(&b.vz);
    for (p, q) in r.phases.iter_mut().zip(&b.phases) {
        p.observations -= q.observations;
        p.in_band -= q.in_band;
        p.vx = p.vx.without(&q.vx);
    }
    for k in 0..5 {
        r.collisions[k] -= b.collisions[k];
        r.collisions_band[k] -= b.collisions_band[k];
    }
    r.end -= span;
    Ok(r)
}

/// Delete-one jackknife error of leave-one-out estimates (non-finite ones dropped).
fn jackknife(loo: &[f64]) -> Option<f64> {
    let v: Vec<f64> = loo.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n < 2 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let ss: f64 = v.iter().map(|x| (x - mean).powi(2)).sum();
    Some(((n as f64 - 1.0) / n as f64 * ss).sqrt())
}

/// All estimates from one (pooled or leave-one-out) accumulation.
struct Estimates {
    sigma_x: f64,
    sigma_z: f64,
    mean_c: f64,
    p0_sigma: f64,
    kurtosis: f64,
    dist: Distribution,
    fit: Result<StretchedExpFit, AnalysisError>,
    local: Result<LocalAlpha, AnalysisError>,
    ratio: f64,
    mean_count: f64,
    phase_count: Vec<f64>,
    phase_sigma: Vec<f64>,
    variation: [f64; 3],
}

/// (max - min) / mean of the finite values (NaN if fewer than two).
fn relative_range(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return f64::NAN;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    (hi - lo) / mean
}

fn estimate(
    b: &Block,
    c_axis: &Axis,
    opts: &AnalysisOptions,
    fixed: Option<&FitOptions>,
) -> Result<Estimates, AnalysisError> {
    let sigma_x = b.vx.rms();
    let dist = Distribution::rescaled(&b.vx_hist, sigma_x, c_axis)?;
    let p0_sigma = dist.central_density().unwrap_or(f64::NAN);
    let folded = dist.fold()?;
    let fit = fit_stretched(&folded, fixed.unwrap_or(&opts.fit));
    let a = match opts.local.norm {
        LocalNorm::GlobalFit => fit.as_ref().map(|f| f.a).unwrap_or(f64::NAN),
        LocalNorm::PeakHeight => p0_sigma,
    };
    let local = local_alpha(&folded, a, &opts.local);
    let obs: u64 = b.phases.iter().map(|p| p.observations).sum();
    let in_band: u64 = b.phases.iter().map(|p| p.in_band).sum();
    let bb = b.collisions_band[CollisionKind::BallBall.index()] as f64;
    let sw = b.collisions_band[CollisionKind::BallSidewall.index()] as f64;
    Ok(Estimates {
        sigma_x,
        sigma_z: b.vz.rms(),
        mean_c: b.vx.mean() / sigma_x,
        p0_sigma,
        kurtosis: b.vx.kurtosis(),
        dist,
        fit,
        local,
        ratio: if bb > 0.0 { sw / bb } else { f64::NAN },
        mean_count: in_band as f64 / obs as f64,
        phase_count: b
            .phases
            .iter()
            .map(|p| p.in_band as f64 / p.observations as f64)
            .collect(),
        phase_sigma: b.phases.iter().map(|p| p.vx.rms()).collect(),
        variation: [
            relative_range(
                b.phases
                    .iter()
                    .map(|p| p.in_band as f64 / p.observations as f64),
            ),
            relative_range(b.phases.iter().map(|p| p.vx.rms())),
            relative_range(b.phases.iter().map(|p| p.vx.kurtosis())),
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jackknife_of_means_is_batch_means() {
        // Equal blocks: leave-one-out means m_(i) = (S - x_i) / (n - 1); the jackknife error
        // equals std(x) / sqrt(n) with the (n - 1) normalisation.
        let xs = [1.0, 2.0, 4.0, 7.0, 11.0];
        let n = xs.len() as f64;
        let s: f64 = xs.iter().sum();
        let loo: Vec<f64> = xs.iter().map(|x| (s - x) / (n - 1.0)).collect();
        let mean = s / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!((jackknife(&loo).unwrap() - (var / n).sqrt()).abs() < 1e-12);
        assert!(jackknife(&[1.0]).is_none());
    }
}
