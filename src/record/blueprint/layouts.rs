//! The layouts: the views of each scene and their arrangement.

#[allow(unused_imports)]
use super::*;

/// Single-ball scenes: a view that follows the ball (its origin is the transform at the ball's
/// centre, so the ball stays in the middle). Its eye is 8 d from the ball and its near clipping
/// plane half a diameter away (the viewer's own grows with the scene and would hide the ball).
pub(super) fn follow_view(length: f64) -> Node {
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

pub(super) fn legend(corner: Corner2D) -> PlotLegend {
    PlotLegend::new()
        .with_corner(corner)
        .with_visible(Bool(true))
}

pub(super) fn no_legend() -> PlotLegend {
    PlotLegend::new().with_visible(Bool(false))
}

pub(super) fn text_tabs() -> Node {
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

pub(super) fn ball_series(name: &str, entities: &[&str], corner: Corner2D) -> Node {
    ball_view(name, entities).with_property("PlotLegend", legend(corner))
}

fn ball_view(name: &str, entities: &[&str]) -> Node {
    let contents: Vec<String> = entities.iter().map(|e| format!("$origin/{e}")).collect();
    let refs: Vec<&str> = contents.iter().map(String::as_str).collect();
    view("TimeSeries", name, &format!("/{}", paths::BALL), &refs)
}

/// [`ball_series`] without a legend: the title names the curves and their colours.
fn keyed_series(name: &str, entities: &[&str]) -> Node {
    ball_view(name, entities).with_property("PlotLegend", no_legend())
}

pub(super) fn counts_view() -> Node {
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
pub(super) fn histogram_views(region: &str) -> Vec<Node> {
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
/// lengths in m per d): one arm per scene, each the tree of its views.
pub(super) fn layout(kind: SceneKind, world: &World, length: f64, ball: &FirstBall) -> Node {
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
                        // These curves fill their plots from edge to edge (v_z's sawtooth,
                        // the spins' steps): no legend over them, the colours in the title.
                        keyed_series("v_y (green), v_z (blue) [m/s]", &["vy", "vz"]),
                        keyed_series(
                            "spin ω_x (red), ω_y (green), ω_z (blue) [rad/s]",
                            &["spin_x", "spin_y", "spin_z"],
                        ),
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
                        keyed_series("v_z [m/s]", &["vz"]),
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
pub(super) fn layer_layout(world: &World, length: f64) -> Node {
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
                    // Contrast (a fraction of d) and wavelength (about 10-30 d) apart: on one
                    // axis the contrast would be a flat line at zero. Each view one series,
                    // named in its title.
                    horizontal(
                        vec![
                            pattern_series("Pattern contrast (d)", "contrast"),
                            pattern_series("Dominant wavelength (d)", "wavelength"),
                        ],
                        &[1.0, 1.0],
                    ),
                    view(
                        "TimeSeries",
                        "Pattern: angular orders Q2 (stripes), Q4 (squares), Q6 (hexagons)",
                        &format!("/{}", paths::PATTERN),
                        &["$origin/q2", "$origin/q4", "$origin/q6"],
                    )
                    // The orders lie in [0, 1]: the legend sits in the room above.
                    .with_property(
                        "ScalarAxis",
                        ScalarAxis::new().with_range(Range1D::new(0.0, 1.4)),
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

/// One pattern metric against time, its name in the title.
fn pattern_series(title: &str, series: &str) -> Node {
    view(
        "TimeSeries",
        title,
        &format!("/{}", paths::PATTERN),
        &[&format!("$origin/{series}")],
    )
    .with_property("PlotLegend", no_legend())
}

/// Every framed 3D view of a layout, with its name, what it frames and the size of its tile.
#[cfg(test)]
pub(super) fn framed_views(node: &Node, size: [f64; 2], out: &mut Vec<(String, Frame, [f64; 2])>) {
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
