//! The viewer layouts, one per scene, attached to every recording (so opening the `.rrd` is
//! enough); [`write_blueprint_files`] also saves them as `.rbl` files for recordings made
//! without one.
//!
//! The layouts are logged here, archetype by archetype, into a blueprint store: Rerun's Rust
//! blueprint builder (0.36) cannot set a view's properties, and these views need them: the 3D
//! view's camera (framing the balls, seen along y as the experiment's camera saw them, or
//! following the single ball) and the legends' corners (clear of the curves). Containers and
//! views get identifiers derived from their place in the layout, so a scene's blueprint is the
//! same in every recording.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, PlotLegend, TimePanelBlueprint, ViewBlueprint, ViewContents,
    ViewportBlueprint,
};
use rerun::external::re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, Corner2D, Eye3DKind, IncludedContent,
    QueryExpression, RootContainer, RowShare, TimelineName, ViewClass,
};
use rerun::external::re_sdk_types::components::{Name, Position3D, Vector3D};
use rerun::external::re_sdk_types::datatypes::{Bool, Float32, Uuid};
use rerun::log::LogMsg;
use rerun::{AsComponents, RecordingStream, RecordingStreamBuilder};

use super::{paths, RecordError, TIMELINE};
use crate::engine::World;
use crate::scene::{self, SceneKind, SCENES};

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

/// Log `node` (its place in the layout is `path`) and return its blueprint entity path.
fn log_node(node: &Node, path: &str, bp: &RecordingStream) -> Result<String, String> {
    let id = uuid_text(&node_id(path));
    match node {
        Node::Container {
            kind,
            children,
            shares,
        } => {
            let mut child_paths = Vec::new();
            for (k, child) in children.iter().enumerate() {
                child_paths.push(log_node(child, &format!("{path}/{k}"), bp)?);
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
            Ok(entity)
        }
    }
}

/// A 3D view of the box seen from in front as the experiment's camera saw it (from negative y,
/// looking along +y, z up), the eye at `offset` from `target` (both in d).
fn box_view(name: &str, origin: &str, target: [f64; 3], offset: [f64; 3], length: f64) -> Node {
    let m = |x: f64| (x * length) as f32;
    let eye = EyeControls3D::new()
        .with_kind(Eye3DKind::Orbital)
        .with_position(Position3D::new(
            m(target[0] + offset[0]),
            m(target[1] + offset[1]),
            m(target[2] + offset[2]),
        ))
        .with_look_target(Position3D::new(m(target[0]), m(target[1]), m(target[2])))
        .with_eye_up(Vector3D::from([0.0, 0.0, 1.0]));
    view("3D", name, origin, &["/box/**"]).with_property("EyeControls3D", eye)
}

/// The lower part of the box where the balls are, across the box's whole width.
fn whole_box(world: &World, length: f64) -> Node {
    let c = &world.container;
    // The balls fill the bottom ~20 d.
    let z = 9.0f64.min(0.25 * c.height);
    box_view(
        "Box",
        "/box",
        [0.5 * c.width, 0.5 * c.gap, z],
        [0.0, -0.8 * c.width.max(20.0), 0.0],
        length,
    )
}

/// Single-ball scenes: a view that follows the ball (its origin is the transform at the ball's
/// centre, so the ball stays in the middle; it flies up to ~100 d above the plate, which a view
/// of the whole box shows as a dot), and the box around it (the plate scene: the plate, from a
/// little above, so that it is not seen edge-on). The eye is 19 d from the ball: the viewer's
/// near clipping plane, which grows with the scene (a box 200 d tall), hides a ball much closer.
fn ball_views(kind: SceneKind, world: &World, length: f64, ball: [f64; 3]) -> Node {
    let follow = box_view(
        "Ball (the camera follows it)",
        &format!("/{}", paths::TRACK),
        [0.0; 3],
        [0.0, -18.5, 4.0],
        length,
    );
    let context = match kind {
        SceneKind::Plate => box_view(
            "Plate",
            "/box",
            [ball[0], ball[1], 2.0],
            [0.0, -18.0, 9.0],
            length,
        ),
        _ => whole_box(world, length),
    };
    vertical(vec![follow, context], &[1.4, 1.0])
}

fn legend(corner: Corner2D) -> PlotLegend {
    PlotLegend::new()
        .with_corner(corner)
        .with_visible(Bool(true))
}

fn text_tabs() -> Node {
    tabs(vec![
        view(
            "TextDocument",
            "Description",
            &format!("/{}", paths::DESCRIPTION),
            &["$origin/**"],
        ),
        view(
            "TextDocument",
            "Summary",
            &format!("/{}", paths::SUMMARY),
            &["$origin/**"],
        ),
    ])
}

fn ball_series(name: &str, entities: &[&str], corner: Corner2D) -> Node {
    let contents: Vec<String> = entities.iter().map(|e| format!("$origin/{e}")).collect();
    let refs: Vec<&str> = contents.iter().map(String::as_str).collect();
    view("TimeSeries", name, &format!("/{}", paths::BALL), &refs)
        .with_property("PlotLegend", legend(corner))
}

/// The layout of a scene of `kind` (the 3D view framed for `world` and the first ball's start
/// `ball`, lengths in m per d).
fn layout(kind: SceneKind, world: &World, length: f64, ball: [f64; 3]) -> Node {
    match kind {
        SceneKind::Single | SceneKind::Plate => horizontal(
            vec![
                ball_views(kind, world, length, ball),
                vertical(
                    vec![
                        // v_x decays from its start: the top right is where the curve is not.
                        ball_series(
                            "v_x (staircase) and collisions",
                            &["vx", "collisions/**"],
                            Corner2D::RightTop,
                        ),
                        ball_series("v_y, v_z", &["vy", "vz"], Corner2D::RightTop),
                        ball_series("spin", &["spin_x", "spin_y", "spin_z"], Corner2D::RightTop),
                        text_tabs(),
                    ],
                    &[3.0, 2.0, 2.0, 1.5],
                ),
            ],
            &[1.0, 1.3],
        ),
        SceneKind::Layer => layer_layout(world, length),
        SceneKind::Monolayer | SceneKind::Cooling | SceneKind::Map => vertical(
            vec![
                horizontal(
                    vec![
                        whole_box(world, length),
                        vertical(
                            vec![
                                // Cumulative counts rise to the right: the top left is free.
                                view(
                                    "TimeSeries",
                                    "Collisions (cumulative)",
                                    &format!("/{}", paths::COUNTS),
                                    &["$origin/**"],
                                )
                                .with_property("PlotLegend", legend(Corner2D::LeftTop)),
                                text_tabs(),
                            ],
                            &[1.6, 1.0],
                        ),
                    ],
                    &[1.7, 1.0],
                ),
                // Each histogram gets the window's width (in tabs): narrower, the bar chart
                // labels only the 0 of its abscissa (in units of sigma).
                tabs(vec![
                    view(
                        "BarChart",
                        "P(v_x/σ_x) in the band; abscissa v_x/σ_x",
                        &format!("/{}", paths::HIST_VX),
                        &["$origin/**"],
                    ),
                    view(
                        "BarChart",
                        "P(v_z/σ_z) in the band; abscissa v_z/σ_z",
                        &format!("/{}", paths::HIST_VZ),
                        &["$origin/**"],
                    ),
                ]),
            ],
            &[1.35, 1.0],
        ),
    }
}

/// The 1998 layer: the surface seen from above (the pattern) beside the layer in 3-D, the
/// pattern metrics and the collision counts below them.
fn layer_layout(world: &World, length: f64) -> Node {
    let c = &world.container;
    let side = c.width.max(c.gap);
    // From the front and above, the whole box bottom in view with a margin.
    let layer3d = box_view(
        "The layer (colour: height above the plate)",
        "/box",
        [0.5 * c.width, 0.5 * c.gap, 2.0],
        [0.0, -1.05 * side, 0.85 * side],
        length,
    );
    horizontal(
        vec![
            vertical(
                vec![
                    view(
                        "2D",
                        "Top view: the smoothed surface above the plate (x right, y up)",
                        &format!("/{}", paths::HEIGHT),
                        &["$origin/**"],
                    ),
                    view(
                        "TimeSeries",
                        "Pattern: contrast and dominant wavelength (d)",
                        &format!("/{}", paths::PATTERN),
                        &["$origin/contrast", "$origin/wavelength"],
                    )
                    .with_property("PlotLegend", legend(Corner2D::LeftTop)),
                    view(
                        "TimeSeries",
                        "Pattern: angular orders Q2 (stripes), Q4 (squares), Q6 (hexagons)",
                        &format!("/{}", paths::PATTERN),
                        &["$origin/q2", "$origin/q4", "$origin/q6"],
                    )
                    .with_property("PlotLegend", legend(Corner2D::LeftTop)),
                ],
                &[1.6, 0.8, 0.8],
            ),
            vertical(
                vec![
                    layer3d,
                    view(
                        "TimeSeries",
                        "Collisions (cumulative)",
                        &format!("/{}", paths::COUNTS),
                        &["$origin/**"],
                    )
                    .with_property("PlotLegend", legend(Corner2D::LeftTop)),
                    text_tabs(),
                ],
                &[1.6, 0.8, 0.8],
            ),
        ],
        &[1.0, 1.1],
    )
}

/// The blueprint messages of scene `scene` (of `kind`, framed for `world`), with the
/// application id `app`, and the command that activates them.
pub(crate) fn blueprint_messages(
    scene: &str,
    kind: SceneKind,
    world: &World,
    length: f64,
    ball: [f64; 3],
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
    let root_path = log_node(&root, scene, &bp)?;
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
    bp.log(
        "time_panel",
        &TimePanelBlueprint::new().with_timeline(TimelineName(TIMELINE.into())),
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

/// Where the first ball starts, d (the origin if there is none).
pub(crate) fn first_ball(setup: &scene::Setup) -> [f64; 3] {
    setup.initial.first().map_or([0.0; 3], |s| s.r.to_array())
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
            first_ball(&setup),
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
