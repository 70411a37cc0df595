//! The viewer layouts, one per scene, attached to every recording (so opening the `.rrd` is
//! enough); [`write_blueprint_files`] also saves them as `.rbl` files for recordings made
//! without one.
//!
//! The layouts are logged here, archetype by archetype, into a blueprint store: Rerun's Rust
//! blueprint builder (0.36) cannot set a view's properties, and these views need them: the 3D
//! views' cameras (each framing a volume of the scene, see [`frame_camera`], or following the
//! single ball) and the legends' corners (clear of the curves). Containers and views get
//! identifiers derived from their place in the layout, so a scene's blueprint is the same in
//! every recording.
//!
//! The layouts are made for the viewer's default window (1600 x 1000) with its side panels
//! collapsed: the size of every view follows from the shares of its containers, and each 3D
//! view's camera is placed, from that view's aspect ratio and the viewer's field of view, so
//! that the volume it frames fits inside the image with a margin.

use std::path::{Path, PathBuf};
use std::time::Duration;

use glam::DVec3;
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, LineGrid3D, NearClipPlane, PanelBlueprint, PlotLegend,
    ScalarAxis, TimePanelBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use rerun::external::re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, Corner2D, Eye3DKind, IncludedContent,
    PanelState, QueryExpression, RootContainer, RowShare, TimelineName, ViewClass,
};
use rerun::external::re_sdk_types::components::{Name, Position3D, Range1D, Vector3D};
use rerun::external::re_sdk_types::datatypes::{Bool, Float32, Uuid};
use rerun::log::LogMsg;
use rerun::{AsComponents, RecordingStream, RecordingStreamBuilder};

use super::{paths, RecordError, TIMELINE};
use crate::engine::World;
use crate::scene::{self, SceneKind, SCENES};

mod camera;
mod layouts;

#[allow(unused_imports)]
use camera::*;
#[allow(unused_imports)]
use layouts::*;

/// The application id: one per scene, so that a saved blueprint (`blueprints/<scene>.rbl`)
/// applies to that scene's recordings only.
pub(crate) fn application_id(scene: &str) -> rerun::ApplicationId {
    rerun::ApplicationId::new_or_unknown(format!("sidewall_{scene}"))
}

/// A node of a layout: a container of nodes, or a view.
enum Node {
    Container {
        kind: ContainerKind,
        children: Vec<Node>,
        /// Column shares (horizontal) or row shares (vertical).
        shares: Vec<f32>,
    },
    View {
        class: &'static str,
        name: String,
        origin: String,
        contents: Vec<String>,
        /// (property name, archetype): e.g. `EyeControls3D`, `PlotLegend`.
        properties: Vec<(&'static str, Box<dyn AsComponents>)>,
        /// A 3D view's framed volume: its camera is placed when the view's size is known.
        frame: Option<Frame>,
    },
}

fn horizontal(children: Vec<Node>, shares: &[f32]) -> Node {
    Node::Container {
        kind: ContainerKind::Horizontal,
        children,
        shares: shares.to_vec(),
    }
}

fn vertical(children: Vec<Node>, shares: &[f32]) -> Node {
    Node::Container {
        kind: ContainerKind::Vertical,
        children,
        shares: shares.to_vec(),
    }
}

fn tabs(children: Vec<Node>) -> Node {
    Node::Container {
        kind: ContainerKind::Tabs,
        children,
        shares: Vec::new(),
    }
}

fn view(class: &'static str, name: &str, origin: &str, contents: &[&str]) -> Node {
    Node::View {
        class,
        name: name.to_string(),
        origin: origin.to_string(),
        contents: contents.iter().map(|c| c.to_string()).collect(),
        properties: Vec::new(),
        frame: None,
    }
}

impl Node {
    fn with_property(mut self, name: &'static str, archetype: impl AsComponents + 'static) -> Node {
        if let Node::View { properties, .. } = &mut self {
            properties.push((name, Box::new(archetype)));
        }
        self
    }
}

/// A stable identifier for the node at `path` (a UUID-shaped 128-bit hash of the scene and the
/// node's place in the layout).
fn node_id(path: &str) -> Uuid {
    // FNV-1a, twice with different offsets, for 128 bits.
    let hash = |offset: u64| {
        path.bytes().fold(offset, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    let (a, b) = (hash(0xcbf2_9ce4_8422_2325), hash(0x6c62_272e_07bb_0142));
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&a.to_be_bytes());
    bytes[8..].copy_from_slice(&b.to_be_bytes());
    // Version 4 and variant bits, so that it reads as an ordinary random UUID.
    bytes[6] = (bytes[6] & 0x0f) | 0x40;
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    Uuid { bytes }
}

fn uuid_text(u: &Uuid) -> String {
    let h: String = u.bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

/// Log `node` (its place in the layout is `path`, its size `size` in logical pixels) and return
/// its blueprint entity path.
fn log_node(
    node: &Node,
    path: &str,
    size: [f64; 2],
    bp: &RecordingStream,
) -> Result<String, String> {
    let id = uuid_text(&node_id(path));
    match node {
        Node::Container {
            kind,
            children,
            shares,
        } => {
            let mut child_paths = Vec::new();
            let sizes = child_sizes(*kind, shares, children.len(), size);
            for (k, (child, s)) in children.iter().zip(sizes).enumerate() {
                child_paths.push(log_node(child, &format!("{path}/{k}"), s, bp)?);
            }
            let mut arch = ContainerBlueprint::new(*kind).with_contents(
                child_paths
                    .iter()
                    .map(|p| IncludedContent(p.as_str().into())),
            );
            if !shares.is_empty() {
                arch = match kind {
                    ContainerKind::Horizontal => {
                        arch.with_col_shares(shares.iter().map(|&s| ColumnShare(Float32(s))))
                    }
                    _ => arch.with_row_shares(shares.iter().map(|&s| RowShare(Float32(s)))),
                };
            }
            let entity = format!("container/{id}");
            bp.log(entity.as_str(), &arch).map_err(|e| e.to_string())?;
            Ok(entity)
        }
        Node::View {
            class,
            name,
            origin,
            contents,
            properties,
            frame,
        } => {
            let entity = format!("view/{id}");
            bp.log(
                format!("{entity}/ViewContents"),
                &ViewContents::new(contents.iter().map(|q| QueryExpression(q.as_str().into()))),
            )
            .map_err(|e| e.to_string())?;
            bp.log(
                entity.as_str(),
                &ViewBlueprint::new(ViewClass(class.to_string().into()))
                    .with_display_name(Name(name.as_str().into()))
                    .with_space_origin(origin.as_str()),
            )
            .map_err(|e| e.to_string())?;
            for (prop, arch) in properties {
                bp.log(format!("{entity}/{prop}"), arch.as_ref())
                    .map_err(|e| e.to_string())?;
            }
            if let Some(frame) = frame {
                let cam = frame_camera(frame, aspect(size));
                let (eye, clip) = camera_archetypes(&cam, frame.length);
                bp.log(format!("{entity}/EyeControls3D"), &eye)
                    .map_err(|e| e.to_string())?;
                bp.log(format!("{entity}/NearClipPlane"), &clip)
                    .map_err(|e| e.to_string())?;
            }
            Ok(entity)
        }
    }
}

/// The blueprint messages of scene `scene` (of `kind`, framed for `world`), with the
/// application id `app`, and the command that activates them.
pub(crate) fn blueprint_messages(
    scene: &str,
    kind: SceneKind,
    world: &World,
    length: f64,
    ball: &FirstBall,
    app: rerun::ApplicationId,
) -> Result<
    (
        Vec<LogMsg>,
        rerun::external::re_log_types::BlueprintActivationCommand,
    ),
    String,
> {
    let (bp, storage) = RecordingStreamBuilder::new(app)
        .blueprint()
        .memory()
        .map_err(|e| e.to_string())?;
    // The viewer identifies blueprint rows by this timeline.
    bp.set_time_sequence("blueprint", 0);
    let root = layout(kind, world, length, ball);
    let root_path = log_node(&root, scene, viewport_size(), &bp)?;
    let root_id = node_id(scene);
    debug_assert_eq!(root_path, format!("container/{}", uuid_text(&root_id)));
    bp.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(root_id))
            .with_auto_layout(AutoLayout(Bool(false)))
            .with_auto_views(AutoViews(Bool(false))),
    )
    .map_err(|e| e.to_string())?;
    // The side panels collapsed and the time panel reduced to its controls: the layouts are
    // made for the whole window (a click on the viewer's panel buttons brings them back).
    for panel in ["blueprint_panel", "selection_panel"] {
        bp.log(
            panel,
            &PanelBlueprint::new().with_state(PanelState::Collapsed),
        )
        .map_err(|e| e.to_string())?;
    }
    bp.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(TimelineName(TIMELINE.into())),
    )
    .map_err(|e| e.to_string())?;
    bp.flush_blocking().map_err(|e| e.to_string())?;
    let msgs = storage.take();
    let blueprint_id = msgs
        .iter()
        .find_map(|m| match m {
            LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
            _ => None,
        })
        .ok_or_else(|| "the blueprint store has no store info".to_string())?;
    Ok((
        msgs,
        rerun::external::re_log_types::BlueprintActivationCommand {
            blueprint_id,
            make_active: true,
            make_default: true,
        },
    ))
}

/// Where the first ball starts and how fast, d and sqrt(g d) (at rest at the origin if there is
/// none).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct FirstBall {
    pub r: DVec3,
    pub v: DVec3,
}

pub(crate) fn first_ball(setup: &scene::Setup) -> FirstBall {
    setup
        .initial
        .first()
        .map_or(FirstBall::default(), |s| FirstBall { r: s.r, v: s.v })
}

/// Write `<scene>.rbl` for every scene (with its default parameters) into `dir`; returns the
/// files written.
pub fn write_blueprint_files(dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let mut written = Vec::new();
    // The map model is not an engine scene and is never recorded.
    for info in SCENES.iter().filter(|s| s.kind != SceneKind::Map) {
        let path = dir.join(format!("{}.rbl", info.name));
        let setup = scene::build(info, &(info.defaults)())
            .map_err(|e| RecordError::Start(e.to_string()))?;
        let (msgs, activation) = blueprint_messages(
            info.name,
            info.kind,
            &setup.world,
            setup.units.length,
            &first_ball(&setup),
            application_id(info.name),
        )
        .map_err(RecordError::Start)?;
        let sink = rerun::sink::FileSink::new(&path).map_err(|e| RecordError::Create {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        for m in msgs {
            sink.send(m);
        }
        sink.send(activation.into());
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The volume of each scene's physics, built here from the world as the scene describes it
    /// (not from the blueprint's own regions): the box, the plate and the ball's flight, or the
    /// floor and the layer.
    fn physics_of(kind: SceneKind, setup: &scene::Setup) -> Vec<Region> {
        let c = &setup.world.container;
        let whole = Region {
            lo: DVec3::new(0.0, 0.0, -c.amp),
            hi: DVec3::new(c.width, c.gap, c.lid_level(c.amp)),
        };
        match kind {
            SceneKind::Monolayer => vec![
                whole,
                Region {
                    hi: DVec3::new(c.width, c.gap, 20.0),
                    ..whole
                },
            ],
            SceneKind::Single | SceneKind::Cooling => vec![whole],
            SceneKind::Layer => vec![Region {
                hi: DVec3::new(c.width, c.gap, 10.0),
                ..whole
            }],
            SceneKind::Plate => {
                let r = setup.initial[0].r;
                vec![Region {
                    lo: DVec3::new(r.x - 10.0, r.y - 10.0, -c.amp),
                    hi: DVec3::new(r.x + 10.0, r.y + 10.0, 100.0),
                }]
            }
            SceneKind::Map => Vec::new(),
        }
    }

    #[test]
    fn every_scene_s_views_frame_its_physics_from_outside() {
        for info in SCENES.iter().filter(|s| s.kind != SceneKind::Map) {
            let setup = scene::build(info, &(info.defaults)()).unwrap();
            let root = layout(
                info.kind,
                &setup.world,
                setup.units.length,
                &first_ball(&setup),
            );
            let mut views = Vec::new();
            framed_views(&root, viewport_size(), &mut views);
            assert!(!views.is_empty(), "{}: no framed 3D view", info.name);
            for physics in physics_of(info.kind, &setup) {
                // Some view holds all eight corners of the volume with a margin, its eye
                // outside the volume.
                let held = views.iter().any(|(_, frame, size)| {
                    let a = aspect(*size);
                    let cam = frame_camera(frame, a);
                    !physics.contains(cam.eye)
                        && physics
                            .corners()
                            .iter()
                            .all(|&p| in_view(&cam, a, p, 0.5 * MARGIN))
                });
                assert!(held, "{}: no view frames {physics:?}", info.name);
            }
            for (name, frame, size) in &views {
                let a = aspect(*size);
                let cam = frame_camera(frame, a);
                assert!(!frame.region.contains(cam.eye), "{name}: eye inside");
                assert!(
                    a > 0.15 && a < 8.0,
                    "{}: {name} is {size:?} px, aspect {a}",
                    info.name
                );
                // The camera is no farther than it needs to be: a tighter margin would clip.
                let tight = frame
                    .region
                    .corners()
                    .iter()
                    .all(|&p| in_view(&cam, a, p, 1.5 * MARGIN));
                assert!(!tight, "{}: {name} frames its volume loosely", info.name);
            }
        }
    }

    #[test]
    fn a_volume_too_wide_for_the_view_is_framed_by_its_width() {
        let frame = Frame {
            region: Region {
                lo: DVec3::ZERO,
                hi: DVec3::new(48.0, 1.1, 20.0),
            },
            from: FRONT,
            length: 1.0,
        };
        for aspect in [0.3, 1.0, 2.5] {
            let cam = frame_camera(&frame, aspect);
            assert!(cam.eye.y < 0.0 && cam.near > 0.0);
            for p in frame.region.corners() {
                assert!(in_view(&cam, aspect, p, 0.5 * MARGIN), "{aspect}: {p}");
            }
            // A corner moved out by a fifth of the box is outside.
            let out = DVec3::new(48.0 + 0.2 * 48.0, 0.0, 20.0 * 1.2);
            assert!(!in_view(&cam, aspect, out, 0.0), "{aspect}");
        }
    }

    #[test]
    fn the_layout_sizes_fill_the_viewport() {
        let sizes = child_sizes(ContainerKind::Horizontal, &[1.0, 3.0], 2, [802.0, 500.0]);
        assert_eq!(sizes, vec![[200.0, 500.0], [600.0, 500.0]]);
        let sizes = child_sizes(ContainerKind::Tabs, &[], 2, [800.0, 500.0]);
        assert_eq!(sizes, vec![[800.0, 500.0]; 2]);
    }
}
