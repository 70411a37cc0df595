//! What a recording holds once: the box, the annotation of the collision kinds, the series'
//! styles, the description of the run and its parameters.

#[allow(unused_imports)]
use super::*;

impl Logger {
    pub(super) fn log_static(&self) -> LogResult {
        let rec = self.rec()?;
        self.static_scene(rec)?;
        if self.layer.is_some() {
            // The layer has its own series (logged with its scene) and no histograms.
            return Ok(());
        }
        self.static_histograms(rec)?;
        self.static_series(rec)
    }

    /// The description, the axes, the collision kinds' annotation, the radii, the container
    /// (and for the layer its box and lid at rest, plate, height images and count series: all
    /// it has).
    fn static_scene(&self, rec: &RecordingStream) -> LogResult {
        rr(rec.log_static(
            paths::DESCRIPTION,
            &TextDocument::from_markdown(self.description.clone()),
        ))?;
        rr(rec.log_static("box", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()))?;
        rr(rec.log_static(
            paths::EVENTS_ROOT,
            &AnnotationContext::new(
                CollisionKind::ALL.map(|k| (k.index() as u16, k.name(), KIND_COLORS[k.index()])),
            ),
        ))?;
        // What does not change from frame to frame is logged once: radii, the container's size
        // and look (only its centre moves).
        let equal = self.radii.iter().all(|&r| r == self.radius);
        rr(rec.log_static(
            paths::BALLS,
            &if equal {
                Points3D::update_fields().with_radii([self.radius])
            } else {
                Points3D::update_fields().with_radii(self.radii.clone())
            },
        ))?;
        rr(rec.log_static(
            paths::SPINS,
            &Arrows3D::update_fields().with_radii([self.radius * 0.15]),
        ))?;
        // Contact points are drawn small; one static radius instead of one per row.
        rr(rec.log_static(
            paths::EVENTS,
            &Points3D::update_fields().with_radii([self.radius * 0.3]),
        ))?;
        // A box that does not move (the cooling box) is drawn once with its centre; a driven
        // one gets its centre at every frame.
        let container = Boxes3D::update_fields()
            .with_half_sizes([self.container_half_size()])
            .with_fill_mode(if self.plate {
                FillMode::Solid
            } else {
                FillMode::MajorWireframe
            })
            .with_colors([Color::from_rgb(160, 160, 160)]);
        let container = match self.container.amp == 0.0 {
            true => container.with_centers([self.container_centre(0.0)]),
            false => container,
        };
        rr(rec.log_static(paths::CONTAINER, &container))?;
        if let Some(layer) = &self.layer {
            // The box and lid at rest (drawn once, here); the plate moves.
            let [w, g, _] = self.size;
            let lid = (self.container.lid_level(0.0) * self.length) as f32;
            let bottom = (-self.container.amp * self.length) as f32;
            rr(rec.log_static(
                paths::CONTAINER,
                &Boxes3D::from_centers_and_half_sizes(
                    [[w / 2.0, g / 2.0, 0.5 * (lid + bottom)]],
                    [[w / 2.0, g / 2.0, 0.5 * (lid - bottom)]],
                ),
            ))?;
            rr(rec.log_static(
                paths::PLATE,
                &Boxes3D::update_fields()
                    .with_half_sizes([[w / 2.0, g / 2.0, 0.05 * self.radius]])
                    .with_fill_mode(FillMode::Solid)
                    .with_colors([Color::from_rgb(120, 120, 120)]),
            ))?;
            layer.log_static(rec)?;
            self.static_counts(rec)?;
            return Ok(());
        }
        Ok(())
    }

    /// The names and colours of the cumulative collision counts, one series per kind.
    fn static_counts(&self, rec: &RecordingStream) -> LogResult {
        for k in CollisionKind::ALL {
            rr(rec.log_static(
                format!("{}/{}", paths::COUNTS, k.name()),
                &SeriesLines::new()
                    .with_names([k.name()])
                    .with_colors([KIND_COLORS[k.index()]]),
            ))?;
        }
        Ok(())
    }

    /// The live histograms' bars and the stems of their Gaussian reference: where they stand.
    fn static_histograms(&self, rec: &RecordingStream) -> LogResult {
        // The bars' positions and widths never change: once, statically.
        let centres: Vec<f64> = (0..HIST_BINS)
            .map(|b| HIST_LO + (b as f64 + 0.5) * HIST_WIDTH)
            .collect();
        // The bars leave a gap at every bin edge, where the Gaussian's stems stand: both stay
        // visible wherever the histogram is above or below its reference.
        let edges: Vec<f64> = (0..=HIST_BINS).map(bin_edge).collect();
        for (path, gauss) in [
            (paths::HIST_VX, paths::HIST_VX_GAUSS),
            (paths::HIST_VZ, paths::HIST_VZ_GAUSS),
        ] {
            rr(rec.log_static(
                path,
                &BarChart::update_fields()
                    .with_abscissa(centres.clone())
                    .with_widths(std::iter::repeat_n((0.7 * HIST_WIDTH) as f32, HIST_BINS))
                    .with_color(HIST_COLOR),
            ))?;
            // Its values come with the histogram's first samples (a reference curve over
            // empty bars would read as a result).
            rr(rec.log_static(
                gauss,
                &BarChart::update_fields()
                    .with_abscissa(edges.clone())
                    .with_widths(std::iter::repeat_n(
                        (0.25 * HIST_WIDTH) as f32,
                        HIST_BINS + 1,
                    ))
                    .with_color(GAUSS_COLOR),
            ))?;
        }
        Ok(())
    }

    /// The measurement band, and the names and colours of every time series.
    fn static_series(&self, rec: &RecordingStream) -> LogResult {
        if !self.whole_box && !self.single {
            // The measurement band across the box (moving with the plate when measured from it).
            let [w, g, _] = self.size;
            let (lo, hi) = (
                (self.band.lo * self.length) as f32,
                (self.band.hi * self.length) as f32,
            );
            rr(rec.log_static(
                paths::BAND,
                &Boxes3D::from_centers_and_half_sizes(
                    [[w / 2.0, g / 2.0, 0.5 * (lo + hi)]],
                    [[w / 2.0, g / 2.0, 0.5 * (hi - lo)]],
                )
                .with_fill_mode(FillMode::Solid)
                // Named, but its label not drawn: over the balls it was unreadable and hid
                // them (the view's title names the band).
                .with_colors([Color::from_unmultiplied_rgba(230, 159, 0, 70)])
                .with_labels(["measurement band"])
                .with_show_labels(false),
            ))?;
        }
        self.static_counts(rec)?;
        if self.single {
            let series = [
                ("vx", "v_x [m/s]", Color::from_rgb(230, 60, 60)),
                ("vy", "v_y [m/s]", Color::from_rgb(60, 160, 60)),
                ("vz", "v_z [m/s]", Color::from_rgb(60, 100, 230)),
                ("spin_x", "ω_x [rad/s]", Color::from_rgb(230, 60, 60)),
                ("spin_y", "ω_y [rad/s]", Color::from_rgb(60, 160, 60)),
                ("spin_z", "ω_z [rad/s]", Color::from_rgb(60, 100, 230)),
            ];
            for (path, name, color) in series {
                rr(rec.log_static(
                    format!("{}/{path}", paths::BALL),
                    &SeriesLines::new().with_names([name]).with_colors([color]),
                ))?;
            }
            for (path, name, color) in [
                (
                    paths::BALL_BOTTOM,
                    "ball's lowest point z - d/2 [m]",
                    Color::from_rgb(86, 180, 233),
                ),
                (
                    paths::PLATE_Z,
                    "plate (box bottom) z_box(t) [m]",
                    Color::from_rgb(230, 159, 0),
                ),
            ] {
                rr(rec.log_static(
                    path,
                    &SeriesLines::new().with_names([name]).with_colors([color]),
                ))?;
            }
            for k in CollisionKind::ALL {
                rr(rec.log_static(
                    marker_path(k),
                    &SeriesPoints::new()
                        .with_names([format!("{} collision (v_x after)", short_name(k))])
                        .with_colors([KIND_COLORS[k.index()]])
                        .with_marker_sizes([4.0f32]),
                ))?;
            }
        }
        Ok(())
    }

    /// Half size of the drawn container, m: the box, or a thin square plate 20 d across.
    pub(super) fn container_half_size(&self) -> [f32; 3] {
        if self.plate {
            let half = 10.0 * 2.0 * self.radius;
            [half, half, 0.05 * self.radius]
        } else {
            let [w, g, h] = self.size;
            [w / 2.0, g / 2.0, h / 2.0]
        }
    }

    /// Centre of the drawn container when the box bottom is at `z` (m).
    pub(super) fn container_centre(&self, z: f32) -> [f32; 3] {
        if self.plate {
            // Under the ball's starting point, its top face at the plate height.
            let t = 0.05 * self.radius;
            [self.plate_centre[0], self.plate_centre[1], z - t]
        } else {
            let [w, g, h] = self.size;
            [w / 2.0, g / 2.0, z + h / 2.0]
        }
    }
}

/// The run description: what the recording holds, the scene and its parameters.
pub(super) fn description(setup: &Setup, v_ref: f64, frames: FrameSchedule) -> String {
    if let (SceneKind::Layer, FrameSchedule::Phases { dense_from_cycle }) = (setup.kind, frames) {
        return layer_description(setup, dense_from_cycle);
    }
    let p = &setup.params;
    let u = &setup.units;
    let walls: Vec<&str> = WallId::ALL
        .iter()
        .filter(|w| setup.world.container.walls.has(**w))
        .map(|w| match w {
            WallId::EndLeft => "left end wall",
            WallId::EndRight => "right end wall",
            WallId::SideFront => "front sidewall",
            WallId::SideBack => "back sidewall",
            WallId::Bottom => "bottom",
            WallId::Lid => "lid",
        })
        .collect();
    let kinds: Vec<String> = CollisionKind::ALL
        .iter()
        .map(|k| format!("{} = {}", k.index(), k.name()))
        .collect();
    format!(
        "# sidewall `{scene}`\n\n\
         sidewall {version}, seed {seed}, N = {n}, d = {d} m, f = {f} Hz, Γ = {gamma}.\n\
         Walls: {walls}.\n\n\
         All positions in metres, velocities in m/s, spins in rad/s, timeline `sim_time` in \
         seconds. Time unit of the engine sqrt(d/g) = {tu:.6e} s.\n\n\
         - `box/balls`: ball centres, radius d/2, coloured by speed (blue 0 → red ≥ {v_ref:.4} \
         m/s{speed_ref}); `velocity`: each ball's velocity [m/s].\n\
         - `box/spins`: spin arrows, length (d/2)·|ω|/ω_ref, ω_ref = {w_ref:.4e} rad/s, every \
         {spin_every} frames.\n\
         - `box/container`: {container}.\n\
         - `events/collisions`: one row per collision, each at its own nanosecond of `sim_time` \
         (a collision that would share the nanosecond of the previous one is placed 1 ns later; \
         `t` is exact): contact point, `class_ids` = kind ({kinds}), `t` [s], `i`, `j` (empty \
         for walls), `v_n` [m/s], `e`, `beta`, `tc`.\n\
         - `counts/*`: cumulative collisions per kind, at frames.\n\
         - `histograms/vx`, `histograms/vz` (many-ball scenes): live densities of v/σ \
         (σ² = <v²>) for {region}, over every frame so far {warmup}; `histograms/*/gaussian`: \
         the Gaussian of the same σ; `histograms/stats`: the samples and σ.\n\
         - `box/band` (scenes with gravity): the measurement band.\n\
         - `ball/*` (single-particle scenes): post-collision and per-frame v and ω; \
         `ball/collisions/*` marks each collision on the v_x curve; `ball/bottom_z` and \
         `ball/plate_z`: the heights of the ball's lowest point and of the plate [m].\n\n\
         ## Parameters\n\n```toml\n{toml}```\n",
        scene = setup.scene,
        version = env!("CARGO_PKG_VERSION"),
        seed = p.seed,
        n = p.n,
        d = p.diameter,
        f = p.frequency,
        gamma = p.gamma,
        walls = walls.join(", "),
        tu = u.time,
        w_ref = v_ref / (setup.world.max_radius * u.length),
        spin_every = SPIN_EVERY,
        container = match setup.world.container.amp * u.length {
            0.0 => "the box, at rest".to_string(),
            amp => format!("the container at z_box(t) = A sin(ωt), A = {amp:.4e} m"),
        },
        region = if setup.kind == SceneKind::Cooling {
            "every ball (the box has no gravity and no band)".to_string()
        } else {
            format!(
                "balls with {} d ≤ z < {} d ({:?} reference)",
                p.band_lo, p.band_hi, p.band_reference
            )
        },
        warmup = if p.warmup_cycles == 0 {
            "(no warm-up)".to_string()
        } else {
            format!("from cycle {} on (the warm-up excluded)", p.warmup_cycles)
        },
        speed_ref = if setup.world.container.driven() {
            ", the plate's peak speed A·ω"
        } else {
            ", three times the initial rms speed"
        },
        kinds = kinds.join(", "),
        toml = wrap_toml(&p.to_toml_documented(setup.scene), TOML_WIDTH),
    )
}

/// Characters per line of the parameters in the description: a code block does not wrap, and
/// the Description view is about this wide at the default window.
const TOML_WIDTH: usize = 64;

/// `toml` with every line longer than `width` broken: a value's trailing comment goes onto
/// comment lines of its own, after the value, and long comments are wrapped at spaces. What
/// TOML reads is unchanged.
fn wrap_toml(toml: &str, width: usize) -> String {
    let mut out = String::new();
    for line in toml.lines() {
        if line.chars().count() <= width {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        // A value line's comment starts at the first `#` outside a string.
        let mut in_string = false;
        let mut split = None;
        for (i, ch) in line.char_indices() {
            match ch {
                '"' => in_string = !in_string,
                '#' if !in_string => {
                    split = Some(i);
                    break;
                }
                _ => {}
            }
        }
        let (head, comment) = match split {
            Some(i) => (line[..i].trim_end(), line[i + 1..].trim()),
            None => (line, ""),
        };
        if !head.is_empty() {
            out.push_str(head);
            out.push('\n');
        }
        let indent = if head.is_empty() { "# " } else { "  # " };
        let mut current = String::new();
        for word in comment.split_whitespace() {
            if !current.is_empty() && indent.len() + current.len() + 1 + word.len() > width {
                out.push_str(indent);
                out.push_str(&current);
                out.push('\n');
                current.clear();
            }
            if !current.is_empty() {
                current.push(' ');
            }
            current.push_str(word);
        }
        if !current.is_empty() {
            out.push_str(indent);
            out.push_str(&current);
            out.push('\n');
        }
    }
    out
}

/// What a layer recording holds (its entities differ from the other scenes').
pub(super) fn layer_description(setup: &Setup, dense_from_cycle: u64) -> String {
    let p = &setup.params;
    let u = &setup.units;
    let c = &setup.world.container;
    format!(
        "# sidewall `layer`\n\n\
         sidewall {version}, seed {seed}, N = {n}, d = {d} m (mean; polydispersity {pd}), \
         Γ = {gamma}, f* = {f_star} (f = {f} Hz), case {case}. A {w} d x {g} d box and a lid \
         {lid:.3} d above the plate's mean position, at rest; the plate at z = A sin(ωt), \
         A = {amp:.4} d.\n\n\
         Positions in metres, timeline `sim_time` in seconds (the engine's unit sqrt(d/g) = \
         {tu:.6e} s). One frame per drive cycle (phase 0) while the layer settles, and all \
         {phases} phases per cycle in the run's last cycles (from cycle {dense}).\n\n\
         - `layer/height`: the top surface seen from above (x right, y up): per cell of about \
         one d the highest sphere top above the plate, smoothed (Gaussian, 2 cells), coloured \
         from its mean - 2.5 sd (dark) to mean + 2.5 sd (bright) in each frame.\n\
         - `pattern/*`: the surface's contrast (d), dominant wavelength (d) and angular orders \
         Q2, Q4, Q6 (the benchmark's metrics; docs/physics.md §9.4).\n\
         - `box/balls`: ball centres with their own radii, coloured by height above the plate \
         (dark 0 to bright {range} d), at phase 0 of every 10th cycle and every frame of the \
         last cycles.\n\
         - `box/container`: the box and lid; `box/plate`: the plate.\n\
         - `counts/*`: cumulative collisions per kind. Single collisions are not logged by \
         default (`--log-events all` logs them: billions for a settled layer).\n\n\
         ## Parameters\n\n```toml\n{toml}```\n",
        version = env!("CARGO_PKG_VERSION"),
        seed = p.seed,
        n = p.n,
        d = p.diameter,
        pd = p.polydispersity,
        gamma = p.gamma,
        f_star = p.f_star.map_or("unset".into(), |f| f.to_string()),
        f = p.frequency,
        case = p.case.map_or("none".into(), |c| c.to_string()),
        w = c.width,
        g = c.gap,
        lid = c.lid_level(0.0),
        amp = c.amp,
        tu = u.time,
        phases = p.phases,
        dense = dense_from_cycle,
        range = super::super::layer::BALL_HEIGHT_RANGE,
        toml = wrap_toml(&p.to_toml_documented(setup.scene), TOML_WIDTH),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_urls() {
        assert_eq!(connect_url(""), rerun::DEFAULT_CONNECT_URL);
        assert_eq!(
            connect_url("10.0.0.2:9876"),
            "rerun+http://10.0.0.2:9876/proxy"
        );
        assert_eq!(
            connect_url("rerun+http://h:1/proxy"),
            "rerun+http://h:1/proxy"
        );
    }

    #[test]
    fn long_parameter_lines_wrap_and_read_back_the_same() {
        let text = "# a header comment that is much longer than the width we allow here\n\
                    n = 130                # number of spheres\n\
                    name = \"a # b\"         # a string with a hash, and a comment that goes on and on\n\
                    short = 1\n";
        let wrapped = wrap_toml(text, 30);
        assert!(
            wrapped.lines().all(|l| l.chars().count() <= 30),
            "{wrapped}"
        );
        let a: toml::Table = toml::from_str(text).unwrap();
        let b: toml::Table = toml::from_str(&wrapped).unwrap();
        assert_eq!(a, b);
        assert!(
            wrapped.contains("name = \"a # b\"\n  # a string"),
            "{wrapped}"
        );
        // Every word of the comments is kept.
        let words = |t: &str| t.split_whitespace().filter(|w| *w != "#").count();
        assert_eq!(words(text), words(&wrapped));
    }

    #[test]
    fn every_scene_s_parameters_read_back_after_wrapping() {
        for info in crate::scene::SCENES {
            let p = (info.defaults)();
            let text = p.to_toml_documented(info.name);
            let wrapped = wrap_toml(&text, TOML_WIDTH);
            let a: toml::Table = toml::from_str(&text).unwrap();
            let b: toml::Table = toml::from_str(&wrapped).unwrap();
            assert_eq!(a, b, "{}", info.name);
            assert!(
                wrapped.lines().all(|l| l.chars().count() <= TOML_WIDTH),
                "{}",
                info.name
            );
        }
    }

    #[test]
    fn speed_colours_run_from_blue_to_red() {
        assert_eq!(speed_color(0.0), Color::from_rgb(40, 60, 200));
        assert_eq!(speed_color(2.0), Color::from_rgb(220, 40, 30));
    }
}
