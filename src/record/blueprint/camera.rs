//! Framing: the size of every view at the viewer's default window, the volumes of each scene
//! that its 3D views show, and the camera that fits a volume into a view with a margin, seen
//! from outside it.

#[allow(unused_imports)]
use super::*;

/// The viewer's window (logical pixels) that the layouts are made for, and what of it the views
/// do not get: the top bar, the collapsed time panel, and each view's title tab.
pub(super) const WINDOW: [f64; 2] = [1600.0, 1000.0];
pub(super) const TOP_BAR: f64 = 28.0;
pub(super) const TIME_PANEL: f64 = 30.0;
pub(super) const VIEW_TAB: f64 = 24.0;
/// Space between two neighbouring tiles.
pub(super) const GAP: f64 = 2.0;

/// The vertical field of view of the viewer's 3D eye (Rerun's `Eye::DEFAULT_FOV_Y`, 55 degrees;
/// a blueprint cannot change it). The horizontal one follows from the view's aspect ratio.
pub(crate) const FOV_Y_DEG: f64 = 55.0;
/// The fraction of each half-width and half-height of a 3D view left clear around the volume it
/// frames.
pub(super) const MARGIN: f64 = 0.1;

/// The viewport: the window less the top bar and the collapsed time panel.
pub(super) fn viewport_size() -> [f64; 2] {
    [WINDOW[0], WINDOW[1] - TOP_BAR - TIME_PANEL]
}

/// The sizes of a container's `n` children, the container being `size` (logical pixels).
pub(super) fn child_sizes(
    kind: ContainerKind,
    shares: &[f32],
    n: usize,
    size: [f64; 2],
) -> Vec<[f64; 2]> {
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
pub(super) fn aspect(size: [f64; 2]) -> f64 {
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
    pub(super) fn contains(&self, p: DVec3) -> bool {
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
pub(super) fn eye_basis(from: DVec3) -> (DVec3, DVec3, DVec3) {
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
pub(super) fn half_tangents(aspect: f64) -> (f64, f64) {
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
pub(super) fn camera_archetypes(camera: &Camera, length: f64) -> (EyeControls3D, NearClipPlane) {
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
pub(super) fn framed_view(name: &str, frame: Frame) -> Node {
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
pub(super) const FRONT: DVec3 = DVec3::new(0.0, -1.0, 0.0);

/// The whole box from in front.
pub(super) fn whole_box(name: &str, world: &World, length: f64) -> Node {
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
