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
    TimePanelBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use rerun::external::re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, Corner2D, Eye3DKind, IncludedContent,
    PanelState, QueryExpression, RootContainer, RowShare, TimelineName, ViewClass,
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

/// The viewer's window (logical pixels) that the layouts are made for, and what of it the views
/// do not get: the top bar, the collapsed time panel, and each view's title tab.
const WINDOW: [f64; 2] = [1600.0, 1000.0];
const TOP_BAR: f64 = 28.0;
const TIME_PANEL: f64 = 30.0;
const VIEW_TAB: f64 = 24.0;
/// Space between two neighbouring tiles.
const GAP: f64 = 2.0;

/// The vertical field of view of the viewer's 3D eye (Rerun's `Eye::DEFAULT_FOV_Y`, 55 degrees;
/// a blueprint cannot change it). The horizontal one follows from the view's aspect ratio.
pub(crate) const FOV_Y_DEG: f64 = 55.0;
/// The fraction of each half-width and half-height of a 3D view left clear around the volume it
/// frames.
const MARGIN: f64 = 0.1;

/// The viewport: the window less the top bar and the collapsed time panel.
fn viewport_size() -> [f64; 2] {
    [WINDOW[0], WINDOW[1] - TOP_BAR - TIME_PANEL]
}

/// The sizes of a container's `n` children, the container being `size` (logical pixels).
fn child_sizes(kind: ContainerKind, shares: &[f32], n: usize, size: [f64; 2]) -> Vec<[f64; 2]> {
    let share = |k: usize| shares.get(k).map_or(1.0, |&s| f64::from(s));
    let total: f64 = (0..n).map(share).sum();
    let gaps = GAP * n.saturating_sub(1) as f64;
    (0..n)
        .map(|k| match kind {
            ContainerKind::Horizontal => [(size[0] - gaps) * share(k) / total, size[1]],
            ContainerKind::Vertical => [size[0], (size[1] - gaps) * share(k) / total],
            // Tabs: every child gets the whole area (the tab bar is the views' title tab).
            _ => size,
        })
        .collect()
}

/// A view's drawing area, width / height, for a tile of `size` (its title tab excluded).
fn aspect(size: [f64; 2]) -> f64 {
    size[0].max(1.0) / (size[1] - VIEW_TAB).max(1.0)
}

/// An axis-aligned volume, d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Region {
    pub lo: DVec3,
    pub hi: DVec3,
}

impl Region {
    pub fn corners(&self) -> [DVec3; 8] {
        let (lo, hi) = (self.lo, self.hi);
        [0, 1, 2, 3, 4, 5, 6, 7].map(|k| {
            DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        })
    }

    #[cfg(test)]
    fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }
}

/// What a 3D view frames: a volume seen from direction `from` (pointing from the volume toward
/// the eye), z up; `length` converts d to the recording's metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub region: Region,
    pub from: DVec3,
    pub length: f64,
}

/// A 3D view's camera, d: eye, the point it looks at, and the near clipping distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub near: f64,
}

/// Forward, right and up of an eye looking along `-from`, z up.
fn eye_basis(from: DVec3) -> (DVec3, DVec3, DVec3) {
    let f = -from.normalize();
    let side = f.cross(DVec3::Z);
    let r = if side.length() > 1e-9 {
        side.normalize()
    } else {
        // Looking straight down or up: x to the right.
        DVec3::X
    };
    (f, r, r.cross(f))
}

/// Tangents of a view's half-angles, horizontal and vertical, for its aspect ratio.
fn half_tangents(aspect: f64) -> (f64, f64) {
    let ty = (0.5 * FOV_Y_DEG.to_radians()).tan();
    (aspect * ty, ty)
}

/// The camera that frames `frame` in a view of aspect ratio `aspect`: it looks at the centre of
/// the volume from direction `frame.from`, as close as it can while every corner of the volume
/// projects inside the image with [`MARGIN`] to spare; it is then beyond every corner along its
/// line of sight, outside the volume.
///
/// A corner at p from the target, seen from distance D, is at depth p·f + D and at p·r, p·u
/// across: it is inside when |p·r| ≤ t_x (p·f + D) and |p·u| ≤ t_y (p·f + D), so D is the
/// largest of |p·r|/t_x − p·f and |p·u|/t_y − p·f over the corners.
pub(crate) fn frame_camera(frame: &Frame, aspect: f64) -> Camera {
    let region = frame.region;
    let target = 0.5 * (region.lo + region.hi);
    let (f, r, u) = eye_basis(frame.from);
    let (tx, ty) = half_tangents(aspect);
    let (tx, ty) = (tx * (1.0 - MARGIN), ty * (1.0 - MARGIN));
    let size = (region.hi - region.lo).length().max(1e-9);
    let mut distance: f64 = 0.0;
    for c in region.corners() {
        let p = c - target;
        let fit = (p.dot(r).abs() / tx).max(p.dot(u).abs() / ty) - p.dot(f);
        // At least a tenth of the volume's size in front of its nearest corner.
        distance = distance.max(fit).max(0.1 * size - p.dot(f));
    }
    let eye = target - distance * f;
    let nearest = region
        .corners()
        .iter()
        .map(|&c| (c - eye).dot(f))
        .fold(f64::INFINITY, f64::min);
    Camera {
        eye,
        target,
        near: 0.5 * nearest,
    }
}

/// Whether `point` projects inside a view of aspect ratio `aspect` through `camera`, with
/// `margin` of each half-extent to spare, in front of the near plane.
#[cfg(test)]
pub(crate) fn in_view(camera: &Camera, aspect: f64, point: DVec3, margin: f64) -> bool {
    let (f, r, u) = eye_basis(camera.eye - camera.target);
    let (tx, ty) = half_tangents(aspect);
    let p = point - camera.eye;
    let depth = p.dot(f);
    depth > camera.near
        && p.dot(r).abs() <= (1.0 - margin) * tx * depth
        && p.dot(u).abs() <= (1.0 - margin) * ty * depth
}

/// The blueprint properties of `camera` (d), in metres: the eye and the near clipping plane.
fn camera_archetypes(camera: &Camera, length: f64) -> (EyeControls3D, NearClipPlane) {
    let m = |p: DVec3| {
        Position3D::new(
            (p.x * length) as f32,
            (p.y * length) as f32,
            (p.z * length) as f32,
        )
    };
    let eye = EyeControls3D::new()
        .with_kind(Eye3DKind::Orbital)
        .with_position(m(camera.eye))
        .with_look_target(m(camera.target))
        .with_eye_up(Vector3D::from([0.0, 0.0, 1.0]));
    let clip = NearClipPlane::new((camera.near * length) as f32);
    (eye, clip)
}

/// A 3D view of `/box` framing `frame`. Without the viewer's floor grid: seen from the front it
/// is a few lines across the box, and the box's own edges give the scale.
fn framed_view(name: &str, frame: Frame) -> Node {
    let mut node = view("3D", name, "/box", &["/box/**"])
        .with_property("LineGrid3D", LineGrid3D::new().with_visible(false));
    if let Node::View { frame: f, .. } = &mut node {
        *f = Some(frame);
    }
    node
}

/// The volume the container ever covers, d: its whole width and gap, from the bottom's lowest
/// position to the lid's highest.
pub(crate) fn box_region(world: &World) -> Region {
    let c = &world.container;
    let (lo, hi) = c.z_range();
    Region {
        lo: DVec3::new(0.0, 0.0, lo),
        hi: DVec3::new(c.width, c.gap, hi),
    }
}

/// Seen from in front, as the experiment's camera saw the box: from negative y.
const FRONT: DVec3 = DVec3::new(0.0, -1.0, 0.0);

/// The whole box from in front.
fn whole_box(name: &str, world: &World, length: f64) -> Node {
    framed_view(
        name,
        Frame {
            region: box_region(world),
            from: FRONT,
            length,
        },
    )
}

/// The monolayer's balls fill the bottom of its box: about 20 d above the plate.
pub(crate) const LOWER_PART: f64 = 24.0;

/// The lower part of the box, where the balls are (and the measurement band).
pub(crate) fn lower_region(world: &World) -> Region {
    let mut r = box_region(world);
    r.hi.z = r.hi.z.min(LOWER_PART);
    r
}

/// The cooling cube: from in front, to the left and above, so that it reads as a cube.
pub(crate) const COOLING_FROM: DVec3 = DVec3::new(-0.5, -1.0, 0.55);

/// How deep the 1998 layer is when shaken, d (about ten layers of spheres at most).
pub(crate) const LAYER_DEPTH: f64 = 12.0;

/// The 1998 layer: its floor and the layer above it, not the lid far above.
pub(crate) fn layer_region(world: &World) -> Region {
    let mut r = box_region(world);
    r.hi.z = r.hi.z.min(LAYER_DEPTH);
    r
}

/// The layer from in front and above.
pub(crate) const LAYER_FROM: DVec3 = DVec3::new(0.0, -1.0, 0.9);

/// Half the side of the drawn plate of the plate scene, d (the logger draws it 20 d across).
pub(crate) const PLATE_HALF: f64 = 10.0;

/// The highest the plate scene's ball flies, d above the plate's mean position: its start (and
/// what its initial upward speed adds), or the flight of a take-off at three times the plate's
/// peak speed A ω, which covers the highest flights of the default plate (116 d in its first
/// 100 cycles).
pub(crate) fn flight_height(world: &World, ball: &FirstBall) -> f64 {
    let g = world.gravity.length();
    let c = &world.container;
    if g <= 0.0 {
        return ball.r.z + 20.0;
    }
    let start = ball.r.z + 0.5 * ball.v.z.max(0.0).powi(2) / g;
    let bounce = 0.5 * (3.0 * c.amp * c.omega).powi(2) / g;
    start.max(bounce) + world.max_radius
}

/// The plate scene: the plate under the ball and the ball's highest flight.
pub(crate) fn plate_region(world: &World, ball: &FirstBall) -> Region {
    let c = &world.container;
    Region {
        lo: DVec3::new(
            ball.r.x - PLATE_HALF,
            ball.r.y - PLATE_HALF,
            -c.amp - world.max_radius,
        ),
        hi: DVec3::new(
            ball.r.x + PLATE_HALF,
            ball.r.y + PLATE_HALF,
            flight_height(world, ball),
        ),
    }
}

/// The plate from in front and a little above, so that it is not seen edge-on.
pub(crate) const PLATE_FROM: DVec3 = DVec3::new(0.0, -1.0, 0.3);

/// Single-ball scenes: a view that follows the ball (its origin is the transform at the ball's
/// centre, so the ball stays in the middle). Its eye is 8 d from the ball and its near clipping
/// plane half a diameter away (the viewer's own grows with the scene and would hide the ball).
fn follow_view(length: f64) -> Node {
    let m = |x: f64| (x * length) as f32;
    let eye = EyeControls3D::new()
        .with_kind(Eye3DKind::Orbital)
        .with_position(Position3D::new(0.0, m(-7.8), m(1.7)))
        .with_look_target(Position3D::new(0.0, 0.0, 0.0))
        .with_eye_up(Vector3D::from([0.0, 0.0, 1.0]));
    view(
        "3D",
        "The ball (the camera follows it)",
        &format!("/{}", paths::TRACK),
        &["/box/**"],
    )
    .with_property("EyeControls3D", eye)
    .with_property("NearClipPlane", NearClipPlane::new(m(0.5)))
}

fn legend(corner: Corner2D) -> PlotLegend {
    PlotLegend::new()
        .with_corner(corner)
        .with_visible(Bool(true))
}

fn no_legend() -> PlotLegend {
    PlotLegend::new().with_visible(Bool(false))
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

fn counts_view() -> Node {
    // Cumulative counts rise to the right: the top left is free.
    view(
        "TimeSeries",
        "Collisions (cumulative)",
        &format!("/{}", paths::COUNTS),
        &["$origin/**"],
    )
    .with_property("PlotLegend", legend(Corner2D::LeftTop))
}

/// The live histograms, each with its Gaussian, and the text that says what they count.
fn histogram_views(region: &str) -> Vec<Node> {
    let hist = |path: &str, c: &str| {
        view(
            "BarChart",
            &format!(
                "P(v_{c}/σ_{c}) {region}: blue bars measured, orange stems the Gaussian of the same σ; abscissa v_{c}/σ_{c}"
            ),
            &format!("/{path}"),
            &["$origin/**"],
        )
        // The legend would name entity paths; the title and the text below say what is drawn.
        .with_property("PlotLegend", no_legend())
    };
    vec![
        hist(paths::HIST_VX, "x"),
        hist(paths::HIST_VZ, "z"),
        view(
            "TextDocument",
            "What the histograms count",
            &format!("/{}", paths::HIST_STATS),
            &["$origin/**"],
        ),
    ]
}

/// The layout of a scene of `kind` (its 3D views framed for `world` and the first ball,
/// lengths in m per d).
fn layout(kind: SceneKind, world: &World, length: f64, ball: &FirstBall) -> Node {
    match kind {
        SceneKind::Single => horizontal(
            vec![
                follow_view(length),
                whole_box("Whole box", world, length),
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
                    &[3.0, 2.0, 2.0, 1.8],
                ),
            ],
            &[1.0, 0.42, 1.3],
        ),
        // The plate scene's ball moves only up and down: v_x, v_y and the spin stay zero
        // unless it is started otherwise; its height over the plate's is the physics.
        SceneKind::Plate => horizontal(
            vec![
                follow_view(length),
                framed_view(
                    "Plate and highest flights",
                    Frame {
                        region: plate_region(world, ball),
                        from: PLATE_FROM,
                        length,
                    },
                ),
                vertical(
                    vec![
                        ball_series(
                            "Heights: the ball's lowest point and the plate",
                            &[
                                paths::BALL_BOTTOM.trim_start_matches("ball/"),
                                paths::PLATE_Z.trim_start_matches("ball/"),
                            ],
                            // The ball starts on the plate: the top left stays clear longest.
                            Corner2D::LeftTop,
                        ),
                        ball_series("v_z", &["vz"], Corner2D::RightTop),
                        text_tabs(),
                    ],
                    &[3.0, 2.0, 1.8],
                ),
            ],
            &[1.0, 0.55, 1.3],
        ),
        SceneKind::Layer => layer_layout(world, length),
        // The histograms get a column over 900 px wide: narrower, the bar chart labels only
        // the 0 of its abscissa.
        SceneKind::Cooling => {
            let mut right = histogram_views("in the whole box");
            right.push(text_tabs());
            horizontal(
                vec![
                    vertical(
                        vec![
                            framed_view(
                                "The box (from the front, left and above)",
                                Frame {
                                    region: box_region(world),
                                    from: COOLING_FROM,
                                    length,
                                },
                            ),
                            counts_view(),
                        ],
                        &[1.7, 0.8],
                    ),
                    vertical(right, &[1.0, 1.0, 0.3, 1.0]),
                ],
                &[0.72, 1.0],
            )
        }
        SceneKind::Monolayer | SceneKind::Map => {
            let mut middle = vec![framed_view(
                "The balls and the measurement band (the bottom of the box, from in front)",
                Frame {
                    region: lower_region(world),
                    from: FRONT,
                    length,
                },
            )];
            // The histograms get the middle column, over 900 px wide (see the cooling box).
            middle.extend(histogram_views("in the band"));
            horizontal(
                vec![
                    whole_box("Whole box", world, length),
                    vertical(middle, &[1.25, 0.8, 0.8, 0.3]),
                    vertical(vec![counts_view(), text_tabs()], &[1.0, 1.2]),
                ],
                &[0.5, 2.5, 1.3],
            )
        }
    }
}

/// The 1998 layer: the surface seen from above (the pattern) beside the layer in 3-D, the
/// pattern metrics and the collision counts below them.
fn layer_layout(world: &World, length: f64) -> Node {
    let layer3d = framed_view(
        "The layer (colour: height above the plate)",
        Frame {
            region: layer_region(world),
            from: LAYER_FROM,
            length,
        },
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
            vertical(vec![layer3d, counts_view(), text_tabs()], &[1.6, 0.8, 0.8]),
        ],
        &[1.0, 1.1],
    )
}

/// Every framed 3D view of a layout, with its name, what it frames and the size of its tile.
#[cfg(test)]
fn framed_views(node: &Node, size: [f64; 2], out: &mut Vec<(String, Frame, [f64; 2])>) {
    match node {
        Node::Container {
            kind,
            children,
            shares,
        } => {
            for (child, s) in children
                .iter()
                .zip(child_sizes(*kind, shares, children.len(), size))
            {
                framed_views(child, s, out);
            }
        }
        Node::View { name, frame, .. } => {
            if let Some(f) = frame {
                out.push((name.clone(), *f, size));
            }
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
