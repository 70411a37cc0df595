//! The collisions: one row each on `events/collisions` with its own columns, and the single
//! ball's markers.

#[allow(unused_imports)]
use super::*;

impl Logger {
    pub(super) fn events(&mut self, ev: &[CollisionRecord]) -> LogResult {
        if ev.is_empty() {
            return Ok(());
        }
        let rec = self.rec()?.clone();
        let (len, period, time) = (self.length, self.period, self.time);
        let t: Vec<f64> = ev.iter().map(|e| e.time.absolute(period) * time).collect();
        // One row per collision, each at its own nanosecond of `sim_time`: a collision that
        // rounds to the nanosecond of the one before it goes 1 ns later (the exact time is `t`),
        // so that no reader that merges rows of equal time (a dataframe query on `sim_time`)
        // can lose one.
        let nanos: Vec<i64> = t
            .iter()
            .map(|&s| {
                let ns = ((1e9 * s).round() as i64).max(self.last_event_ns + 1);
                self.last_event_ns = ns;
                ns
            })
            .collect();
        let times = TimeColumn::new_duration_nanos(TIMELINE, nanos);
        let points = ev
            .iter()
            .flat_map(|e| {
                [
                    (e.point.x * len) as f32,
                    (e.point.y * len) as f32,
                    (e.point.z * len) as f32,
                ]
            })
            .collect();
        let f64_col = |name: &'static str, f: &dyn Fn(&CollisionRecord) -> f64| {
            unit_batches(
                Arc::new(Float64Array::from_iter_values(ev.iter().map(f))),
                ComponentDescriptor::partial(name),
            )
        };
        let vel = self.velocity;
        let columns = [
            unit_batches(vec3_array(points), Points3D::descriptor_positions())?,
            unit_batches(
                Arc::new(UInt16Array::from_iter_values(
                    ev.iter().map(|e| e.kind.index() as u16),
                )),
                Points3D::descriptor_class_ids(),
            )?,
            unit_batches(
                Arc::new(Float64Array::from(t)),
                ComponentDescriptor::partial(EV_T),
            )?,
            f64_col(EV_VN, &|e| e.vn * vel)?,
            f64_col(EV_E, &|e| e.e)?,
            f64_col(EV_BETA, &|e| e.beta)?,
            unit_batches(
                Arc::new(UInt32Array::from_iter_values(ev.iter().map(|e| e.i))),
                ComponentDescriptor::partial(EV_I),
            )?,
            // j: one value for ball-ball rows, none for wall rows (an empty list, not a sentinel).
            batch_rows(
                Arc::new(UInt32Array::from_iter_values(ev.iter().filter_map(|e| e.j))),
                ComponentDescriptor::partial(EV_J),
                ev.iter().map(|e| usize::from(e.j.is_some())),
            )?,
            unit_batches(
                Arc::new(BooleanArray::from_iter(ev.iter().map(|e| Some(e.tc)))),
                ComponentDescriptor::partial(EV_TC),
            )?,
        ];
        rr(rec.send_columns(paths::EVENTS, [times.clone()], columns))?;
        self.events_logged += ev.len() as u64;

        if self.single {
            self.ball_series(ev, &times)?;
        }
        Ok(())
    }

    /// Post-collision velocity and spin of the single ball, and markers at the collision
    /// instants (on the v_x curve, so that the staircase's steps are labelled by wall).
    pub(super) fn ball_series(&self, ev: &[CollisionRecord], times: &TimeColumn) -> LogResult {
        let rec = self.rec()?;
        let (vel, inv_t) = (self.velocity, 1.0 / self.time);
        let comps: [&dyn Fn(&CollisionRecord) -> f64; 6] = [
            &|e| e.v_i.x * vel,
            &|e| e.v_i.y * vel,
            &|e| e.v_i.z * vel,
            &|e| e.w_i.x * inv_t,
            &|e| e.w_i.y * inv_t,
            &|e| e.w_i.z * inv_t,
        ];
        for (name, f) in BALL_SERIES.iter().zip(comps) {
            let cols = rr(Scalars::new(ev.iter().map(f)).columns_of_unit_batches())?;
            rr(rec.send_columns(format!("{}/{name}", paths::BALL), [times.clone()], cols))?;
        }
        let (period, time) = (self.period, self.time);
        // At a bottom collision the ball touches the plate: both heights are the contact's.
        let bottom: Vec<&CollisionRecord> = ev
            .iter()
            .filter(|e| e.kind == CollisionKind::BallBottom)
            .collect();
        if !bottom.is_empty() {
            let t = TimeColumn::new_duration_secs(
                TIMELINE,
                bottom.iter().map(|e| e.time.absolute(period) * time),
            );
            let c = self.container;
            let len = self.length;
            let plate = bottom.iter().map(|e| c.z_box(c.omega * e.time.tau) * len);
            rr(rec.send_columns(
                paths::PLATE_Z,
                [t.clone()],
                rr(Scalars::new(plate).columns_of_unit_batches())?,
            ))?;
            let contact = bottom.iter().map(|e| e.point.z * len);
            rr(rec.send_columns(
                paths::BALL_BOTTOM,
                [t],
                rr(Scalars::new(contact).columns_of_unit_batches())?,
            ))?;
        }
        for k in CollisionKind::ALL {
            let of_kind: Vec<&CollisionRecord> = ev.iter().filter(|e| e.kind == k).collect();
            if of_kind.is_empty() {
                continue;
            }
            let t = TimeColumn::new_duration_secs(
                TIMELINE,
                of_kind.iter().map(|e| e.time.absolute(period) * time),
            );
            let cols =
                rr(Scalars::new(of_kind.iter().map(|e| e.v_i.x * vel)).columns_of_unit_batches())?;
            rr(rec.send_columns(marker_path(k), [t], cols))?;
        }
        Ok(())
    }
}

/// The balls' velocities (m/s, f32) on `box/balls`, one per instance.
pub(crate) const BALL_VELOCITY: &str = "velocity";

/// Custom event columns (component names on `events/collisions`).
pub(crate) const EV_T: &str = "t";
pub(crate) const EV_I: &str = "i";
pub(crate) const EV_J: &str = "j";
pub(crate) const EV_VN: &str = "v_n";
pub(crate) const EV_E: &str = "e";
pub(crate) const EV_BETA: &str = "beta";
pub(crate) const EV_TC: &str = "tc";

/// The single ball's series under `ball/`: velocity (m/s), then spin (rad/s).
pub(crate) const BALL_SERIES: [&str; 6] = ["vx", "vy", "vz", "spin_x", "spin_y", "spin_z"];

pub(super) fn short_name(k: CollisionKind) -> &'static str {
    k.name().trim_start_matches("ball_")
}

pub(crate) fn marker_path(k: CollisionKind) -> String {
    format!("{}/collisions/{}", paths::BALL, short_name(k))
}
