//! The frames: the balls, their spins, the box, the counts, the single ball's series, the
//! layer's height images and pattern series, and the live histograms.

#[allow(unused_imports)]
use super::*;

impl Logger {
    /// A batch of frames: one `send_columns` per entity, N instances per row on `box/balls` and
    /// `box/spins`, one row per frame everywhere.
    pub(super) fn frames(&mut self, f: &Frames) -> LogResult {
        let k = f.heads.len();
        if k == 0 {
            return Ok(());
        }
        if self.layer.is_some() {
            return self.layer_frames(f);
        }
        let n = f.states.len() / k;
        debug_assert_eq!(n * k, f.states.len(), "every frame holds every ball");
        let rec = self.rec()?.clone();
        let times = [TimeColumn::new_duration_secs(
            TIMELINE,
            f.heads.iter().map(|h| h.t_s),
        )];
        self.last_frame_s = f.heads[k - 1].t_s;
        self.ball_columns(&rec, f, n, &times)?;
        let z_box = self.box_columns(&rec, f, &times)?;
        self.count_columns(&rec, f, &times)?;
        if self.single {
            self.single_ball_columns(&rec, f, n, &z_box, &times)?;
            self.frames_logged += k as u64;
            return Ok(());
        }
        self.fill_histograms(f, n, z_box)
    }

    /// The balls' positions, speed colours and velocities, and on every `SPIN_EVERY`-th frame
    /// their spins.
    fn ball_columns(
        &self,
        rec: &RecordingStream,
        f: &Frames,
        n: usize,
        times: &[TimeColumn; 1],
    ) -> LogResult {
        let k = f.heads.len();
        let rows = || std::iter::repeat_n(n, k);
        let (len, vel, inv_t) = (self.length, self.velocity, 1.0 / self.time);
        let mut positions = Vec::with_capacity(3 * n * k);
        let mut velocities = Vec::with_capacity(3 * n * k);
        let mut colours = Vec::with_capacity(n * k);
        let top = (SPEED_COLOURS - 1) as f64;
        let colour_scale = vel / f64::from(self.v_ref) * top;
        for s in &f.states {
            positions.extend_from_slice(&scaled(s.r, len));
            velocities.extend_from_slice(&scaled(s.v, vel));
            let at = (s.v.length() * colour_scale).min(top) as usize;
            colours.push(self.colours[at]);
        }
        // Spins on every SPIN_EVERY-th frame (counted from the first): arrows need their own
        // copy of the centres, which would otherwise double what a frame costs.
        let spin_frames: Vec<usize> = (0..k)
            .filter(|i| (self.frames_logged + *i as u64).is_multiple_of(SPIN_EVERY))
            .collect();
        if !spin_frames.is_empty() {
            // Arrow length (d/2)·|ω|/ω_ref with ω_ref = v_ref/(d/2): a ball rolling at the
            // reference speed shows an arrow one radius long.
            let spin_scale = inv_t * f64::from(self.radius * self.radius / self.v_ref);
            let mut vectors = Vec::with_capacity(3 * n * spin_frames.len());
            let mut origins = Vec::with_capacity(3 * n * spin_frames.len());
            for &i in &spin_frames {
                origins.extend_from_slice(&positions[3 * n * i..3 * n * (i + 1)]);
                for s in &f.states[n * i..n * (i + 1)] {
                    vectors.extend_from_slice(&scaled(s.w, spin_scale));
                }
            }
            let rows = || std::iter::repeat_n(n, spin_frames.len());
            rr(rec.send_columns(
                paths::SPINS,
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    spin_frames.iter().map(|&i| f.heads[i].t_s),
                )],
                [
                    batch_rows(vec3_array(vectors), Arrows3D::descriptor_vectors(), rows())?,
                    batch_rows(vec3_array(origins), Arrows3D::descriptor_origins(), rows())?,
                ],
            ))?;
        }
        let [p, c] = ball_points(positions, colours, rows)?;
        rr(rec.send_columns(
            paths::BALLS,
            times.clone(),
            [
                p,
                c,
                batch_rows(
                    vec3_array(velocities),
                    ComponentDescriptor::partial(BALL_VELOCITY),
                    rows(),
                )?,
            ],
        ))?;
        Ok(())
    }

    /// The measurement band (where it moves with the plate) and the box at each frame; returns
    /// the box's bottom at each frame (reduced).
    fn box_columns(
        &self,
        rec: &RecordingStream,
        f: &Frames,
        times: &[TimeColumn; 1],
    ) -> Result<Vec<f64>, String> {
        let len = self.length;
        let c = self.container;
        let z_box: Vec<f64> = f.heads.iter().map(|h| c.z_box(c.omega * h.tau)).collect();
        if !self.whole_box && !self.single && self.band.reference == BandReference::Plate {
            let [w, g, _] = self.size;
            let mid = 0.5 * (self.band.lo + self.band.hi);
            let centres = z_box
                .iter()
                .flat_map(|&z| [w / 2.0, g / 2.0, ((z + mid) * len) as f32])
                .collect();
            rr(rec.send_columns(
                paths::BAND,
                times.clone(),
                [unit_batches(
                    vec3_array(centres),
                    Boxes3D::descriptor_centers(),
                )?],
            ))?;
        }
        if c.amp == 0.0 {
            // At rest: its centre is static (`log_static`).
            return Ok(z_box);
        }
        let centres = z_box
            .iter()
            .flat_map(|&z| self.container_centre((z * len) as f32))
            .collect();
        rr(rec.send_columns(
            paths::CONTAINER,
            times.clone(),
            [unit_batches(
                vec3_array(centres),
                Boxes3D::descriptor_centers(),
            )?],
        ))?;
        Ok(z_box)
    }

    /// The cumulative collision counts by kind.
    fn count_columns(
        &self,
        rec: &RecordingStream,
        f: &Frames,
        times: &[TimeColumn; 1],
    ) -> LogResult {
        for kind in CollisionKind::ALL {
            let counts = f.heads.iter().map(|h| h.counts[kind.index()] as f64);
            rr(rec.send_columns(
                format!("{}/{}", paths::COUNTS, kind.name()),
                times.clone(),
                rr(Scalars::new(counts).columns_of_unit_batches())?,
            ))?;
        }
        Ok(())
    }

    /// The single ball: the transform the camera follows, its height and the plate's, its
    /// velocity and spin.
    fn single_ball_columns(
        &self,
        rec: &RecordingStream,
        f: &Frames,
        n: usize,
        z_box: &[f64],
        times: &[TimeColumn; 1],
    ) -> LogResult {
        let k = f.heads.len();
        let (len, vel, inv_t) = (self.length, self.velocity, 1.0 / self.time);
        // The camera follows the ball: a transform that moves with it (a view can track
        // an entity's transform, not a point).
        let centres: Vec<f32> = (0..k)
            .flat_map(|i| {
                let r = f.states[i * n].r;
                [(r.x * len) as f32, (r.y * len) as f32, (r.z * len) as f32]
            })
            .collect();
        rr(rec.send_columns(
            paths::TRACK,
            times.clone(),
            [unit_batches(
                vec3_array(centres),
                Transform3D::descriptor_translation(),
            )?],
        ))?;
        let first = |frame: usize| f.states[frame * n];
        let series: [&dyn Fn(usize) -> f64; 6] = [
            &|i| first(i).v.x * vel,
            &|i| first(i).v.y * vel,
            &|i| first(i).v.z * vel,
            &|i| first(i).w.x * inv_t,
            &|i| first(i).w.y * inv_t,
            &|i| first(i).w.z * inv_t,
        ];
        if n > 0 {
            // Heights: the ball's lowest point and the plate under it.
            let bottom = (0..k).map(|i| first(i).r.z * len - f64::from(self.radius));
            rr(rec.send_columns(
                paths::BALL_BOTTOM,
                times.clone(),
                rr(Scalars::new(bottom).columns_of_unit_batches())?,
            ))?;
            rr(rec.send_columns(
                paths::PLATE_Z,
                times.clone(),
                rr(Scalars::new(z_box.iter().map(|z| z * len)).columns_of_unit_batches())?,
            ))?;
            for (name, value) in BALL_SERIES.iter().zip(series) {
                // Through f32, as the per-frame values always were.
                let v = (0..k).map(|i| f64::from(value(i) as f32));
                rr(rec.send_columns(
                    format!("{}/{name}", paths::BALL),
                    times.clone(),
                    rr(Scalars::new(v).columns_of_unit_batches())?,
                ))?;
            }
        }
        Ok(())
    }

    /// The live histograms' samples of these frames (after the warm-up, in the band or the
    /// whole box), and the histograms every `HISTOGRAM_INTERVAL_S`.
    fn fill_histograms(&mut self, f: &Frames, n: usize, z_box: Vec<f64>) -> LogResult {
        let vel = self.velocity;
        for (i, (head, z)) in f.heads.iter().zip(z_box).enumerate() {
            // As the measurement: nothing of the warm-up.
            if head.cycle >= self.warmup {
                for s in &f.states[i * n..(i + 1) * n] {
                    if self.whole_box || self.band.contains(s.r.z, z) {
                        self.vx.push(s.v.x * vel);
                        self.vz.push(s.v.z * vel);
                    }
                }
            }
            self.frames_logged += 1;
            if head.t_s >= self.next_histogram_s {
                self.histograms(head.t_s)?;
                self.next_histogram_s = head.t_s + HISTOGRAM_INTERVAL_S;
            }
        }
        Ok(())
    }

    /// The layer's frames: the balls (on the frames that carry them) coloured by their height
    /// above the plate, the plate, the counts, the height images and the pattern series.
    pub(super) fn layer_frames(&mut self, f: &Frames) -> LogResult {
        let Some(layer) = self.layer.as_mut() else {
            return Ok(());
        };
        let rec = self.rec.clone().ok_or("the recording is closed")?;
        let k = f.heads.len();
        let n = f.states.len() / k;
        let len = self.length;
        let times = [TimeColumn::new_duration_secs(
            TIMELINE,
            f.heads.iter().map(|h| h.t_s),
        )];
        self.last_frame_s = f.heads[k - 1].t_s;
        let with_balls: Vec<usize> = (0..k).filter(|&i| layer.has_balls(&f.heads[i])).collect();
        if !with_balls.is_empty() {
            let mut positions = Vec::with_capacity(3 * n * with_balls.len());
            let mut colours = Vec::with_capacity(n * with_balls.len());
            for &i in &with_balls {
                let plate = layer.plate_z(f.heads[i].tau);
                for s in &f.states[i * n..(i + 1) * n] {
                    positions.extend_from_slice(&scaled(s.r, len));
                    colours.push(height_colour(s.r.z - plate).0);
                }
            }
            let rows = || std::iter::repeat_n(n, with_balls.len());
            rr(rec.send_columns(
                paths::BALLS,
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    with_balls.iter().map(|&i| f.heads[i].t_s),
                )],
                ball_points(positions, colours, rows)?,
            ))?;
        }
        let [w, g, _] = self.size;
        let centres = f
            .heads
            .iter()
            .flat_map(|h| {
                let z = (layer.plate_z(h.tau) * len) as f32;
                [w / 2.0, g / 2.0, z - 0.05 * self.radius]
            })
            .collect();
        rr(rec.send_columns(
            paths::PLATE,
            times.clone(),
            [unit_batches(
                vec3_array(centres),
                Boxes3D::descriptor_centers(),
            )?],
        ))?;
        for kind in CollisionKind::ALL {
            let counts = f.heads.iter().map(|h| h.counts[kind.index()] as f64);
            rr(rec.send_columns(
                format!("{}/{}", paths::COUNTS, kind.name()),
                times.clone(),
                rr(Scalars::new(counts).columns_of_unit_batches())?,
            ))?;
        }
        layer.frames(&rec, &f.heads, &f.states)?;
        self.frames_logged += k as u64;
        Ok(())
    }

    /// Log the densities of v_x/σ_x and v_z/σ_z at `t_s`, σ² = <v²> over all samples so far,
    /// and what they count.
    pub(super) fn histograms(&mut self, t_s: f64) -> LogResult {
        let rec = self.rec()?.clone();
        rec.set_duration_secs(TIMELINE, t_s);
        for (k, (path, gauss, samples)) in [
            (paths::HIST_VX, paths::HIST_VX_GAUSS, &self.vx),
            (paths::HIST_VZ, paths::HIST_VZ_GAUSS, &self.vz),
        ]
        .into_iter()
        .enumerate()
        {
            rr(rec.log(path, &BarChart::new(samples.density())))?;
            // The reference appears with the first samples, once (it never changes).
            if !self.gaussian_shown[k] && samples.sigma().is_some() {
                rr(rec.log(gauss, &BarChart::new(gaussian_stems())))?;
                self.gaussian_shown[k] = true;
            }
        }
        rr(rec.log(
            paths::HIST_STATS,
            &TextDocument::from_markdown(self.histogram_text()),
        ))?;
        Ok(())
    }

    /// What the live histograms hold so far: region, cycles, samples and σ.
    pub(super) fn histogram_text(&self) -> String {
        let region = if self.whole_box {
            "every ball in the box".to_string()
        } else {
            format!("the balls with {} d ≤ z < {} d", self.band.lo, self.band.hi)
        };
        let cycles = if self.warmup == 0 {
            "every frame from the start".to_string()
        } else {
            format!(
                "every frame from cycle {} on (the warm-up excluded)",
                self.warmup
            )
        };
        let stat = |c: &str, h: &BandHistogram| match h.sigma() {
            Some(s) => format!("v_{c}: {} samples, σ_{c} = {s:.4e} m/s", h.samples()),
            None => format!("v_{c}: no samples yet"),
        };
        format!(
            "**Live** histograms of {region}, {cycles}: {}; {}. Blue bars: bins 0.1 σ wide; orange \
             stems between them: the Gaussian exp(-x²/2)/√(2π). The summary's measurement samples only its phases.",
            stat("x", &self.vx),
            stat("z", &self.vz),
        )
    }
}

/// `v` times `k`, as the f32 triple a column of 3-vectors holds.
#[inline]
fn scaled(v: glam::DVec3, k: f64) -> [f32; 3] {
    [(v.x * k) as f32, (v.y * k) as f32, (v.z * k) as f32]
}

/// The two columns every frame of `box/balls` carries: positions (flat, m) and colours, rows of
/// the lengths `rows` gives.
fn ball_points<I: IntoIterator<Item = usize>>(
    positions: Vec<f32>,
    colours: Vec<u32>,
    rows: impl Fn() -> I,
) -> Result<[rerun::SerializedComponentColumn; 2], String> {
    Ok([
        batch_rows(
            vec3_array(positions),
            Points3D::descriptor_positions(),
            rows(),
        )?,
        batch_rows(
            Arc::new(UInt32Array::from(colours)),
            Points3D::descriptor_colors(),
            rows(),
        )?,
    ])
}

/// The Gaussian exp(-x²/2)/√(2π) at the histograms' bin edges, where its stems stand.
fn gaussian_stems() -> Vec<f64> {
    (0..=HIST_BINS)
        .map(bin_edge)
        .map(|x| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt())
        .collect()
}

/// A column of 3-vectors (positions, vectors, centres) from flat x, y, z values, without copying.
pub(super) fn vec3_array(flat: Vec<f32>) -> ArrayRef {
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    Arc::new(FixedSizeListArray::new(
        item,
        3,
        Arc::new(Float32Array::from(flat)),
        None,
    ))
}

/// A perceptually ordered blue-to-yellow-to-red ramp for speed / v_ref in [0, 1].
pub(super) fn speed_color(x: f32) -> Color {
    let x = x.clamp(0.0, 1.0);
    let stops: [(f32, [f32; 3]); 4] = [
        (0.0, [40.0, 60.0, 200.0]),
        (0.35, [40.0, 190.0, 220.0]),
        (0.7, [250.0, 220.0, 40.0]),
        (1.0, [220.0, 40.0, 30.0]),
    ];
    let mut rgb = stops[3].1;
    for w in stops.windows(2) {
        let ((x0, c0), (x1, c1)) = (w[0], w[1]);
        if x <= x1 {
            let s = (x - x0) / (x1 - x0);
            rgb = [0, 1, 2].map(|i| c0[i] + s * (c1[i] - c0[i]));
            break;
        }
    }
    Color::from_rgb(rgb[0] as u8, rgb[1] as u8, rgb[2] as u8)
}
