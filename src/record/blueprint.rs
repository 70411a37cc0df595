//! The viewer layouts, one per scene kind, built with Rerun's blueprint API and attached to every
//! recording (so opening the `.rrd` is enough); [`write_blueprint_files`] also saves them as
//! `.rbl` files for recordings made without one.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs,
    TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::RecordingStreamBuilder;

use super::{paths, RecordError, TIMELINE};
use crate::scene::{SceneKind, SCENES};

fn scene_view() -> ContainerLike {
    // Events are left out: a latest-at view would show one contact point at a time.
    Spatial3DView::new("Box")
        .with_origin("/box")
        .with_contents(["$origin/**"])
        .into()
}

fn text_tabs() -> ContainerLike {
    Tabs::new([
        TextDocumentView::new("Description")
            .with_origin(format!("/{}", paths::DESCRIPTION))
            .into(),
        TextDocumentView::new("Summary")
            .with_origin(format!("/{}", paths::SUMMARY))
            .into(),
    ])
    .into()
}

fn ball_series(name: &str, entities: &[&str]) -> ContainerLike {
    TimeSeriesView::new(name)
        .with_origin(format!("/{}", paths::BALL))
        .with_contents(entities.iter().map(|e| format!("$origin/{e}")))
        .into()
}

/// The layout for a kind of scene.
pub fn blueprint_for(kind: SceneKind) -> Blueprint {
    let root = match kind {
        SceneKind::Single | SceneKind::Plate => Horizontal::new([
            scene_view(),
            Vertical::new([
                ball_series("v_x (staircase) and collisions", &["vx", "collisions/**"]),
                ball_series("v_y, v_z", &["vy", "vz"]),
                ball_series("spin", &["spin_x", "spin_y", "spin_z"]),
                text_tabs(),
            ])
            .with_row_shares([3.0, 2.0, 2.0, 1.5])
            .into(),
        ])
        .with_column_shares([1.0, 1.6]),
        SceneKind::Monolayer | SceneKind::Cooling | SceneKind::Map => Horizontal::new([
            scene_view(),
            Vertical::new([
                Horizontal::new([
                    rerun::blueprint::BarChartView::new("v_x / σ_x (band)")
                        .with_origin(format!("/{}", paths::HIST_VX))
                        .into(),
                    rerun::blueprint::BarChartView::new("v_z / σ_z (band)")
                        .with_origin(format!("/{}", paths::HIST_VZ))
                        .into(),
                ])
                .into(),
                TimeSeriesView::new("Collisions (cumulative)")
                    .with_origin(format!("/{}", paths::COUNTS))
                    .into(),
                text_tabs(),
            ])
            .with_row_shares([2.0, 2.0, 1.2])
            .into(),
        ])
        .with_column_shares([1.4, 1.0]),
    };
    Blueprint::new(root)
        .with_auto_layout(false)
        .with_auto_views(false)
        .with_time_panel(TimePanel::new().with_timeline(TIMELINE))
}

/// Write `<scene>.rbl` for every scene into `dir`; returns the files written.
///
/// The blueprint API only sends blueprints through a recording stream, so this captures them
/// with an in-memory stream and writes the blueprint store's messages to a file sink.
pub fn write_blueprint_files(dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let mut written = Vec::new();
    // The map model is not an engine scene and is never recorded.
    for info in SCENES.iter().filter(|s| s.kind != SceneKind::Map) {
        let path = dir.join(format!("{}.rbl", info.name));
        let (rec, storage) = RecordingStreamBuilder::new(super::logger::application_id(info.name))
            .send_properties(false)
            .memory()
            .map_err(|e| RecordError::Start(e.to_string()))?;
        blueprint_for(info.kind)
            .send(&rec, BlueprintActivation::default())
            .map_err(|e| RecordError::Start(e.to_string()))?;
        rec.flush_blocking()
            .map_err(|e| RecordError::Start(e.to_string()))?;
        let msgs: Vec<_> = storage
            .take()
            .into_iter()
            .filter(|m| m.store_id().kind() == rerun::StoreKind::Blueprint)
            .collect();
        drop(rec);
        let sink = rerun::sink::FileSink::new(&path).map_err(|e| RecordError::Create {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        for m in msgs {
            sink.send(m);
        }
        sink.flush_blocking(Duration::from_secs(30))
            .map_err(|e| RecordError::Create {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        // Dropping the sink writes the footer.
        drop(sink);
        written.push(path);
    }
    Ok(written)
}
