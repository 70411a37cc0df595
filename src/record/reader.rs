//! Reading recordings back with Rerun's own decoder and chunk store: the `inspect` report, the
//! logged events as rows, one frame's positions, and the CSV export.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::Path;

use rerun::external::arrow::array::{
    Array, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, ListArray, UInt16Array,
    UInt32Array,
};
use rerun::{ChunkStore, ChunkStoreConfig, ComponentIdentifier, EntityPath, StoreKind};
use serde::Serialize;

use super::logger::{EV_BETA, EV_E, EV_I, EV_J, EV_T, EV_TC, EV_VN};
use super::{paths, RecordError, TIMELINE};
use crate::engine::CollisionKind;

/// What `sidewall inspect` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    pub path: String,
    /// Entity paths, sorted.
    pub entities: Vec<String>,
    /// First and last time on `sim_time`, s.
    pub time_range_s: Option<(f64, f64)>,
    /// Rows of `box/balls`.
    pub frames: u64,
    /// Rows of `events/collisions` per kind name.
    pub events: BTreeMap<String, u64>,
    pub total_events: u64,
    /// Set when the file ends early (a crash or a full disk): what was read up to there is
    /// reported, and this says why the rest is missing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truncated: Option<String>,
}

impl InspectReport {
    /// The report as `sidewall inspect` prints it.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut text = String::new();
        let _ = writeln!(text, "{}", self.path);
        let _ = match self.time_range_s {
            Some((a, b)) => writeln!(text, "time range: {a} .. {b} s"),
            None => writeln!(text, "time range: (empty)"),
        };
        let _ = writeln!(text, "frames: {}", self.frames);
        let _ = writeln!(text, "collisions: {}", self.total_events);
        for (kind, n) in &self.events {
            let _ = writeln!(text, "  {kind:<14} {n}");
        }
        let _ = writeln!(text, "entities:");
        for e in &self.entities {
            let _ = writeln!(text, "  {e}");
        }
        if let Some(why) = &self.truncated {
            let _ = writeln!(text, "truncated: {why}");
        }
        text
    }
}

/// One logged collision, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRow {
    pub t: f64,
    pub kind: CollisionKind,
    pub i: u32,
    pub j: Option<u32>,
    pub point: [f32; 3],
    pub v_n: f64,
    pub e: f64,
    pub beta: f64,
    pub tc: bool,
}

/// A recording loaded into memory.
pub struct Recording {
    path: String,
    store: ChunkStore,
    truncated: Option<String>,
}

fn content(path: &str, message: impl Into<String>) -> RecordError {
    RecordError::Content {
        path: path.to_string(),
        message: message.into(),
    }
}

fn column<'a, T: 'static>(
    path: &str,
    chunk: &'a rerun::log::Chunk,
    name: &'static str,
) -> Result<(&'a ListArray, &'a T), RecordError> {
    let list = chunk
        .components()
        .get_array(ComponentIdentifier::from(name))
        .ok_or_else(|| {
            let entity = chunk.entity_path();
            content(
                path,
                format!("{entity} has no column `{name}`: not a sidewall recording?"),
            )
        })?;
    let values = list
        .values()
        .as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| content(path, format!("column `{name}` has an unexpected type")))?;
    Ok((list, values))
}

/// The `Points3D:positions` column of a chunk: its rows and their f32 values, three a point. A
/// recording another program wrote may hold 2D points or other types there: an error then,
/// never an index past the values.
fn positions<'a>(
    path: &str,
    chunk: &'a rerun::log::Chunk,
) -> Result<(&'a ListArray, &'a Float32Array), RecordError> {
    let (list, points) = column::<FixedSizeListArray>(path, chunk, "Points3D:positions")?;
    if points.value_length() != 3 {
        return Err(content(
            path,
            format!(
                "positions have {} components, not 3: not a sidewall recording?",
                points.value_length()
            ),
        ));
    }
    let values = points
        .values()
        .as_any()
        .downcast_ref::<Float32Array>()
        .ok_or_else(|| content(path, "positions are not f32"))?;
    if values.len() < 3 * points.len() {
        return Err(content(path, "a positions column shorter than its points"));
    }
    Ok((list, values))
}

/// The first value of row `row` of a list column, if the row has one.
fn first(list: &ListArray, row: usize) -> Option<usize> {
    if list.is_null(row) {
        return None;
    }
    let offsets = list.value_offsets();
    let (a, b) = (offsets[row], offsets[row + 1]);
    (b > a).then_some(a as usize)
}

impl Recording {
    /// Load a recording. A file that ends early (cut off mid-message) is loaded up to its last
    /// complete message and marked truncated; a file that is not a recording is an error.
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let shown = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|source| RecordError::Read {
            path: shown.clone(),
            source,
        })?;
        let decoder = rerun::external::re_log_encoding::DecoderApp::decode_eager(
            std::io::BufReader::new(file),
        )
        .map_err(|e| RecordError::Corrupt {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        let mut msgs = Vec::new();
        let mut truncated = None;
        for m in decoder {
            match m {
                Ok(m) => msgs.push(m),
                Err(e) => {
                    truncated = Some(e.to_string());
                    break;
                }
            }
        }
        let stores = ChunkStore::from_log_msgs(&ChunkStoreConfig::COMPACTION_DISABLED, msgs)
            .map_err(|e| RecordError::Corrupt {
                path: shown.clone(),
                message: format!("{e:#}"),
            })?;
        let store = stores
            .into_values()
            .find(|s| s.id().kind() == StoreKind::Recording)
            .ok_or_else(|| RecordError::Corrupt {
                path: shown.clone(),
                message: match &truncated {
                    Some(t) => format!("no recording data before the file ends: {t}"),
                    None => "the file holds no recording (a blueprint file?)".to_string(),
                },
            })?;
        Ok(Recording {
            path: shown,
            store,
            truncated,
        })
    }

    fn chunks_of<'a>(
        &'a self,
        entity: &'a EntityPath,
    ) -> impl Iterator<Item = &'a std::sync::Arc<rerun::log::Chunk>> + 'a {
        self.store
            .iter_physical_chunks()
            .filter(move |c| c.entity_path() == entity && !c.is_static())
    }

    /// Rows of an entity on `sim_time` (rows, not distinct times).
    pub fn rows(&self, entity: &str) -> u64 {
        self.store
            .entity_stats_on_timeline(&EntityPath::from(entity), &TIMELINE.into())
            .num_rows
    }

    /// The inspect report.
    pub fn report(&self) -> Result<InspectReport, RecordError> {
        let entities: Vec<String> = self
            .store
            .all_entities_sorted()
            .into_iter()
            .map(|e| e.to_string())
            .collect();
        let time_range_s = self
            .store
            .time_range(&TIMELINE.into())
            .map(|r| (r.min().as_f64() * 1e-9, r.max().as_f64() * 1e-9));
        let mut events: BTreeMap<String, u64> = CollisionKind::ALL
            .iter()
            .map(|k| (k.name().to_string(), 0))
            .collect();
        let entity = EntityPath::from(paths::EVENTS);
        let class = ComponentIdentifier::from("Points3D:class_ids");
        for chunk in self.chunks_of(&entity) {
            let Some(list) = chunk.components().get_array(class) else {
                continue;
            };
            let ids = list
                .values()
                .as_any()
                .downcast_ref::<UInt16Array>()
                .ok_or_else(|| content(&self.path, "event kinds are not u16 class ids"))?;
            for row in 0..chunk.num_rows() {
                let Some(at) = first(list, row) else { continue };
                let k = CollisionKind::ALL
                    .get(ids.value(at) as usize)
                    .ok_or_else(|| content(&self.path, "unknown collision kind id"))?;
                *events.entry(k.name().to_string()).or_default() += 1;
            }
        }
        Ok(InspectReport {
            path: self.path.clone(),
            entities,
            time_range_s,
            frames: self.rows(paths::BALLS),
            total_events: events.values().sum(),
            events,
            truncated: self.truncated.clone(),
        })
    }

    /// Every logged collision, ordered by time (ties in logging order).
    pub fn events(&self) -> Result<Vec<EventRow>, RecordError> {
        let p = &self.path;
        let entity = EntityPath::from(paths::EVENTS);
        let mut rows = Vec::new();
        for chunk in self.chunks_of(&entity) {
            let (pl, pos) = positions(p, chunk)?;
            let (cl, cls) = column::<UInt16Array>(p, chunk, "Points3D:class_ids")?;
            let (tl, t) = column::<Float64Array>(p, chunk, EV_T)?;
            let (il, i) = column::<UInt32Array>(p, chunk, EV_I)?;
            let (jl, j) = column::<UInt32Array>(p, chunk, EV_J)?;
            let (vl, vn) = column::<Float64Array>(p, chunk, EV_VN)?;
            let (el, e) = column::<Float64Array>(p, chunk, EV_E)?;
            let (bl, beta) = column::<Float64Array>(p, chunk, EV_BETA)?;
            let (ql, tc) = column::<BooleanArray>(p, chunk, EV_TC)?;
            for (r, &row_id) in chunk.row_ids_slice().iter().enumerate() {
                let missing = || content(p, "an event row with a missing field");
                let at = |l: &ListArray| first(l, r).ok_or_else(missing);
                let pa = at(pl)?;
                let kind = *CollisionKind::ALL
                    .get(cls.value(at(cl)?) as usize)
                    .ok_or_else(|| content(p, "unknown collision kind id"))?;
                rows.push((
                    t.value(at(tl)?),
                    row_id,
                    EventRow {
                        t: t.value(at(tl)?),
                        kind,
                        i: i.value(at(il)?),
                        j: first(jl, r).map(|a| j.value(a)),
                        point: [
                            pos.value(3 * pa),
                            pos.value(3 * pa + 1),
                            pos.value(3 * pa + 2),
                        ],
                        v_n: vn.value(at(vl)?),
                        e: e.value(at(el)?),
                        beta: beta.value(at(bl)?),
                        tc: tc.value(at(ql)?),
                    },
                ));
            }
        }
        rows.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        Ok(rows.into_iter().map(|r| r.2).collect())
    }

    /// Per entity (sorted): rows and bytes of its temporal chunks in memory (component arrays,
    /// row ids and times), a measure of what each entity costs in the file before compression.
    pub fn entity_sizes(&self) -> Vec<(String, u64, u64)> {
        let mut sizes: BTreeMap<String, (u64, u64)> = BTreeMap::new();
        for chunk in self.store.iter_physical_chunks() {
            if chunk.is_static() {
                continue;
            }
            let rows = chunk.num_rows() as u64;
            let mut bytes = 16 * rows + 8 * rows * chunk.timelines().len() as u64;
            for list in chunk.components().list_arrays() {
                bytes += list.get_array_memory_size() as u64;
            }
            let e = sizes.entry(chunk.entity_path().to_string()).or_default();
            e.0 += rows;
            e.1 += bytes;
        }
        sizes.into_iter().map(|(k, (r, b))| (k, r, b)).collect()
    }

    /// Times (s) of all frames, sorted.
    pub fn frame_times(&self) -> Vec<f64> {
        let entity = EntityPath::from(paths::BALLS);
        let timeline = rerun::TimelineName::from(TIMELINE);
        let mut t: Vec<f64> = self
            .chunks_of(&entity)
            .filter_map(|c| c.timelines().get(&timeline))
            .flat_map(|tc| tc.times_raw().iter().map(|&ns| ns as f64 * 1e-9))
            .collect();
        t.sort_by(f64::total_cmp);
        t
    }

    /// `sim_time` of every collision row, ns, sorted.
    pub fn event_times_ns(&self) -> Vec<i64> {
        let entity = EntityPath::from(paths::EVENTS);
        let timeline = rerun::TimelineName::from(TIMELINE);
        let mut t: Vec<i64> = self
            .chunks_of(&entity)
            .filter_map(|c| c.timelines().get(&timeline))
            .flat_map(|tc| tc.times_raw().to_vec())
            .collect();
        t.sort_unstable();
        t
    }

    /// Ball positions (m) of the frame logged nearest to `t_s`, with its time.
    pub fn frame_positions(&self, t_s: f64) -> Result<(f64, Vec<[f32; 3]>), RecordError> {
        let p = &self.path;
        let entity = EntityPath::from(paths::BALLS);
        let timeline = rerun::TimelineName::from(TIMELINE);
        let mut best: Option<(f64, Vec<[f32; 3]>)> = None;
        for chunk in self.chunks_of(&entity) {
            let Some(times) = chunk.timelines().get(&timeline) else {
                continue;
            };
            let (list, pos) = positions(p, chunk)?;
            for (r, &ns) in times.times_raw().iter().enumerate() {
                let t = ns as f64 * 1e-9;
                if best
                    .as_ref()
                    .is_some_and(|(bt, _)| (bt - t_s).abs() <= (t - t_s).abs())
                {
                    continue;
                }
                let offsets = list.value_offsets();
                let (a, b) = (offsets[r] as usize, offsets[r + 1] as usize);
                let pts = (a..b)
                    .map(|k| [pos.value(3 * k), pos.value(3 * k + 1), pos.value(3 * k + 2)])
                    .collect();
                best = Some((t, pts));
            }
        }
        best.ok_or_else(|| content(p, "no frames in the recording"))
    }
}

/// Open a recording and report its entities, time range, frames and events per kind.
pub fn inspect(path: &Path) -> Result<InspectReport, RecordError> {
    Recording::open(path)?.report()
}

/// Write every logged collision to `csv_out` (columns t,kind,i,j,x,y,z,v_n,e,beta,tc; SI units;
/// j empty for wall collisions). Returns the number of rows.
pub fn export_events_csv(path: &Path, csv_out: &Path) -> Result<u64, RecordError> {
    let rows = Recording::open(path)?.events()?;
    let shown = csv_out.display().to_string();
    let werr = |source| RecordError::Write {
        path: shown.clone(),
        source,
    };
    let file = std::fs::File::create(csv_out).map_err(werr)?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "t,kind,i,j,x,y,z,v_n,e,beta,tc").map_err(werr)?;
    for r in &rows {
        let j = r.j.map(|j| j.to_string()).unwrap_or_default();
        // `{}` prints the shortest representation that reads back to the same value.
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{}",
            r.t,
            r.kind.name(),
            r.i,
            j,
            r.point[0],
            r.point[1],
            r.point[2],
            r.v_n,
            r.e,
            r.beta,
            r.tc
        )
        .map_err(werr)?;
    }
    w.flush().map_err(werr)?;
    Ok(rows.len() as u64)
}
