//! The documented keys of a scene: name, unit and meaning, in the order `--print-config`
//! shows them (a contract: scripts and the README rely on the names).

/// One documented key: name, unit, meaning.
pub struct KeyDoc {
    pub key: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
}

/// The keys, in the order `--print-config` shows them.
pub const KEYS: &[KeyDoc] = &[
    KeyDoc {
        key: "n",
        unit: "",
        doc: "number of spheres",
    },
    KeyDoc {
        key: "diameter",
        unit: "m",
        doc: "sphere diameter d",
    },
    KeyDoc {
        key: "density",
        unit: "kg/m^3",
        doc: "sphere material density",
    },
    KeyDoc {
        key: "frequency",
        unit: "Hz",
        doc: "drive frequency f (0: static box)",
    },
    KeyDoc {
        key: "f_star",
        unit: "",
        doc: "dimensionless frequency f* = f sqrt(H/g), H = layer_depth d (Bizon et al. 1998); \
              when set it fixes frequency (unset: frequency is given)",
    },
    KeyDoc {
        key: "layer_depth",
        unit: "d",
        doc: "the layer depth H of f* (5.42: 60,000 spheres on 100 d x 100 d)",
    },
    KeyDoc {
        key: "case",
        unit: "",
        doc: "layer: a panel of the 1998 paper's Fig. 1, `a`, `b`, `cd`, `e`, `f`, `g`, `h`; \
              sets gamma, f_star and cycles (settled + exported)",
    },
    KeyDoc {
        key: "gamma",
        unit: "",
        doc: "drive strength Gamma = 4 pi^2 f^2 A / g (0: static box)",
    },
    KeyDoc {
        key: "restitution",
        unit: "",
        doc: "minimum normal restitution e of ball-ball contacts, in (0, 1]",
    },
    KeyDoc {
        key: "restitution_wall",
        unit: "",
        doc: "e of ball-container contacts (unset: same as restitution)",
    },
    KeyDoc {
        key: "restitution_law",
        unit: "",
        doc: "`velocity`: e(v) = max(e, 1-(1-e)(v/sqrt(g d))^(3/4)); `constant`: e",
    },
    KeyDoc {
        key: "mu_ball",
        unit: "",
        doc: "ball-ball Coulomb friction",
    },
    KeyDoc {
        key: "mu_wall",
        unit: "",
        doc: "ball-container friction (sidewalls, end walls, lid; bottom unless mu_bottom)",
    },
    KeyDoc {
        key: "mu_bottom",
        unit: "",
        doc: "ball-bottom friction (unset: same as mu_wall)",
    },
    KeyDoc {
        key: "beta0",
        unit: "",
        doc: "maximum tangential restitution, in [-1, 1]",
    },
    KeyDoc {
        key: "beta0_wall",
        unit: "",
        doc: "beta0 of ball-container contacts (unset: same as beta0)",
    },
    KeyDoc {
        key: "tc",
        unit: "s",
        doc: "TC model contact time (0: TC off)",
    },
    KeyDoc {
        key: "tc_scope",
        unit: "",
        doc: "`all` collisions or `pairs` only",
    },
    KeyDoc {
        key: "tc_tangential",
        unit: "",
        doc: "TC's tangential part: `smooth` (beta=-1), `rough` (beta=+1), `walton`",
    },
    KeyDoc {
        key: "compat",
        unit: "",
        doc: "`none` (or `stated`): the model the paper states; `bizon1998`: the 1998 code's model (sets the \
              defaults of tc_walls, tc_tangential_bottom, sidewall_slip, sidewall_spin, \
              bottom_spin, mass_law; a key given explicitly wins)",
    },
    KeyDoc {
        key: "tc_walls",
        unit: "",
        doc: "TC at side walls, end walls and lid: `window` (like any collision) or `always` \
              (every such collision elastic when TC is on; Walton's beta kept at side and end \
              walls, beta=-1 at the lid: 1998 code)",
    },
    KeyDoc {
        key: "tc_tangential_bottom",
        unit: "",
        doc: "TC's tangential part at the bottom: `smooth`, `rough`, `walton` (unset: as \
              tc_tangential; 1998 code: walton)",
    },
    KeyDoc {
        key: "sidewall_slip",
        unit: "",
        doc: "slip at side/end walls: `moving` (includes the box velocity) or `static` (1998 code)",
    },
    KeyDoc {
        key: "sidewall_spin",
        unit: "",
        doc: "spin coupling of friction at side walls, end walls and lid: `physical` or \
              `reversed` (the 1998 code's contact vector)",
    },
    KeyDoc {
        key: "bottom_spin",
        unit: "",
        doc: "spin coupling of friction at the bottom: `physical` or `reversed` (the 1998 code \
              as released)",
    },
    KeyDoc {
        key: "polydispersity",
        unit: "",
        doc: "diameters uniform in d [1 - p, 1 + p] (0: equal spheres; layer: 0.01, the 1998 \
              code's PDISP)",
    },
    KeyDoc {
        key: "mass_law",
        unit: "",
        doc: "mass of a sphere of diameter d_i: `volume` ((d_i/d)^3 m) or `equal` (m, the 1998 \
              code)",
    },
    KeyDoc {
        key: "gravity",
        unit: "m/s^2",
        doc: "magnitude of gravity g",
    },
    KeyDoc {
        key: "tilt_deg",
        unit: "deg",
        doc: "tilt of gravity from -z",
    },
    KeyDoc {
        key: "tilt_azimuth_deg",
        unit: "deg",
        doc: "direction of the tilt in the x-y plane (0: toward +x, 90: +y)",
    },
    KeyDoc {
        key: "box_width",
        unit: "d",
        doc: "box width along x (end wall to end wall)",
    },
    KeyDoc {
        key: "box_gap",
        unit: "d",
        doc: "sidewall separation along y, at least the largest diameter (unset: box_width, a \
              square box)",
    },
    KeyDoc {
        key: "box_height",
        unit: "d",
        doc: "box height along z (bottom to lid; layer: plate's lowest position to the lid, \
              which is at rest)",
    },
    KeyDoc {
        key: "packing_fraction",
        unit: "",
        doc: "cooling: volume fraction; sets a cubic box from n",
    },
    KeyDoc {
        key: "seed",
        unit: "",
        doc: "random seed (initial state)",
    },
    KeyDoc {
        key: "initial_position",
        unit: "m",
        doc: "single-particle scenes: initial centre [x, y, z]",
    },
    KeyDoc {
        key: "initial_velocity",
        unit: "m/s",
        doc: "single-particle scenes: initial velocity",
    },
    KeyDoc {
        key: "initial_spin",
        unit: "rad/s",
        doc: "single-particle scenes: initial angular velocity",
    },
    KeyDoc {
        key: "initial_speed",
        unit: "m/s",
        doc: "many-particle scenes: rms of each initial velocity component (layer: of v_z \
              only, uniform; v_x = v_y = 0, no spin)",
    },
    KeyDoc {
        key: "initial_spin_rms",
        unit: "rad/s",
        doc: "many-particle scenes: rms of each initial spin component",
    },
    KeyDoc {
        key: "cycles",
        unit: "cycles",
        doc: "run length in drive cycles (driven scenes)",
    },
    KeyDoc {
        key: "duration",
        unit: "s",
        doc: "run length in seconds (overrides cycles)",
    },
    KeyDoc {
        key: "min_recoil_speed",
        unit: "m/s",
        doc: "minimum recoil off a wall that pushes the ball back",
    },
    KeyDoc {
        key: "max_event_rate",
        unit: "1/s",
        doc: "run-away guard: events per particle per simulated second",
    },
    KeyDoc {
        key: "plate_root_tol",
        unit: "periods",
        doc: "time tolerance of the plate root polish",
    },
    KeyDoc {
        key: "position_correction",
        unit: "",
        doc: "put a ball exactly onto the wall after each wall collision",
    },
    KeyDoc {
        key: "plate_band_entry",
        unit: "",
        doc: "a ball far above the plate gets the time it enters the plate's band of motion, \
              and its plate root is searched only then (false: searched after every change)",
    },
    KeyDoc {
        key: "plate_prefilter",
        unit: "",
        doc: "search a plate root only once a cheap lower bound on its time says it could be \
              the ball's next event (identical results; false: search after every change)",
    },
    KeyDoc {
        key: "cell_factor",
        unit: "d",
        doc: "minimum cell size of the neighbour grid",
    },
    KeyDoc {
        key: "crossing_new_cells",
        unit: "",
        doc: "after a cell crossing, search only the cells it made adjacent and keep the \
              earliest contact found before with the rest (false: search the whole \
              neighbourhood again; the same collisions to round-off)",
    },
    KeyDoc {
        key: "event_queue",
        unit: "",
        doc: "`auto`: a calendar queue over a binary heap from 4096 particles on, the heap \
              below; or always `heap` or `calendar` (identical results, speed only)",
    },
    KeyDoc {
        key: "particle_order",
        unit: "",
        doc: "where the engine stores particles: `auto` (in Morton order of their cells, renewed \
              every period, from 4096 particles on), `morton`, or `fixed` (as given; identical \
              results, speed only)",
    },
    KeyDoc {
        key: "band_lo",
        unit: "d",
        doc: "measurement band: lower height",
    },
    KeyDoc {
        key: "band_hi",
        unit: "d",
        doc: "measurement band: upper height",
    },
    KeyDoc {
        key: "band_reference",
        unit: "",
        doc: "band heights above the plate's `mean` position or the instantaneous `plate`",
    },
    KeyDoc {
        key: "phases",
        unit: "",
        doc: "measurement samples per drive cycle",
    },
    KeyDoc {
        key: "velocity_estimator",
        unit: "",
        doc: "band measurement's v: `instantaneous` or `displacement` (between two frames \
              frame_interval apart, centred on the sample, as a camera)",
    },
    KeyDoc {
        key: "frame_interval",
        unit: "s",
        doc: "time between the two frames of the displacement estimator (the paper's camera: \
              1e-3)",
    },
    KeyDoc {
        key: "warmup_cycles",
        unit: "cycles",
        doc: "cycles before measurements start",
    },
    KeyDoc {
        key: "damping",
        unit: "",
        doc: "map scene: damping gamma per iteration (v -> v exp(-gamma))",
    },
    KeyDoc {
        key: "kick_probability",
        unit: "",
        doc: "map scene: probability p per iteration of a fresh N(0,1) velocity",
    },
    KeyDoc {
        key: "iterations",
        unit: "",
        doc: "map scene: number of iterations",
    },
];
