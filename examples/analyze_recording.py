#!/usr/bin/env python3
"""Re-derive a sidewall run's results from its Rerun recording.

    python examples/analyze_recording.py RECORDING.rrd SUMMARY.json [--plot OUT.png] [--check]

What it does, step by step (each step is one function below, to copy or adapt):

1. `open_recording`   reads the .rrd with the Rerun SDK into an in-memory chunk store.
2. `load_events`      one row per collision on `/events/collisions`: time, kind, balls, v_n.
3. `load_frames`      the frames on `/box/balls`: positions and velocities of all N balls.
4. `sample_frames`    the frames at the measurement's sample instants
                      t = (k + j/phases)/f, k >= warmup_cycles.
5. `band_mask`        the balls whose centre is in band_lo <= z/d < band_hi.
6. `velocity_distribution`
                      P(c), c = v_x/sigma_x, on the summary's 0.1-wide bins centred on 0,
                      with sigma_x = sqrt(<v_x^2>), P(0) sigma_x and the kurtosis <c^4>.
7. `plot_distribution` the recomputed P(c) next to the run's own (`measurement.histogram`).

It prints the collisions by kind (recording vs summary) and the measurement recomputed vs the
summary's. With --check it exits 1 unless the collision counts agree exactly, the number of
samples within max(2, 1e-4 * samples) and sigma_x to 1e-4 relative.

Units are SI throughout (m, s, m/s). z is measured from the plate's mean position.
Works with rerun-sdk 0.36 (`rerun.experimental.RrdReader`) and 0.46 (`rerun.chunk.RrdReader`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr

INDEX = "sim_time"  # the recording's timeline (a duration, nanoseconds)
EVENTS = "/events/collisions"  # one row per collision
BALLS = "/box/balls"  # one row per frame, one instance per ball

# `Points3D:class_ids` of a collision row -> the kind's name (and the summary's `events` key).
KINDS = ["ball_ball", "ball_sidewall", "ball_endwall", "ball_bottom", "ball_lid"]

BIN_WIDTH = 0.1  # width of the histogram bins of c = v_x / sigma_x
C_MAX = 8.05  # bins cover [-C_MAX, C_MAX], one centred on 0 (as the summary's)


# --------------------------------------------------------------------------------------------
# Reading the recording
# --------------------------------------------------------------------------------------------


def rrd_reader_class():
    """The SDK's .rrd reader class and its name, whichever SDK version is installed.

    rerun-sdk 0.46 moved the chunk API out of `rerun.experimental` into `rerun.chunk`;
    the call chain `RrdReader(path).stream().collect().reader(index=...)` is the same in both.
    """
    chunk = getattr(rr, "chunk", None)
    if chunk is not None and hasattr(chunk, "RrdReader"):
        return chunk.RrdReader, "rerun.chunk.RrdReader"
    experimental = getattr(rr, "experimental", None)
    if experimental is not None and hasattr(experimental, "RrdReader"):
        return experimental.RrdReader, "rerun.experimental.RrdReader"
    sys.exit(
        f"rerun-sdk {rr.__version__} has neither rerun.chunk.RrdReader nor "
        "rerun.experimental.RrdReader; install the version in examples/requirements.txt"
    )


def open_recording(path: Path):
    """Read the whole recording into memory (a ChunkStore); `.reader()` then queries it."""
    reader_class, _ = rrd_reader_class()
    return reader_class(str(path)).stream().collect()


def query(store, entity: str, columns: list[str]) -> pa.Table:
    """The rows of one entity on the `sim_time` timeline, as an Arrow table.

    `columns` are component names of the entity (e.g. "Points3D:positions", "velocity");
    the table's columns are `sim_time` and then those of these that the recording holds,
    renamed to the short names (a component that is never logged with any value, such as
    `j` when there are only wall collisions, is not a column at all). Rows where the first
    component is missing are dropped; an entity without it gives None.
    """
    try:
        df = store.reader(index=INDEX, contents=entity)
    except ModuleNotFoundError as e:  # the DataFrame API needs the `datafusion` package
        sys.exit(
            f"{e}: the Rerun DataFrame API needs datafusion; install "
            "'rerun-sdk[datafusion]' (0.36) or 'rerun-sdk[catalog]' (0.46 and later)"
        )
    available = set(df.schema().names)
    present = [c for c in columns if f"{entity}:{c}" in available]
    if columns[0] not in present:
        return None
    table = df.select(INDEX, *[f"{entity}:{c}" for c in present]).to_arrow_table()
    table = table.rename_columns([INDEX, *present])
    return table.filter(pc.is_valid(table.column(columns[0])))


def times_ns(table: pa.Table) -> np.ndarray:
    """The `sim_time` column as int64 nanoseconds."""
    return pc.cast(table.column(INDEX), pa.int64()).to_numpy()


def list_values(column: pa.ChunkedArray) -> tuple[np.ndarray, np.ndarray]:
    """Per-row list lengths and the flattened values of a list column (3-vectors -> (n, 3))."""
    column = column.combine_chunks()
    lengths = pc.list_value_length(column).to_numpy(zero_copy_only=False)
    values = pc.list_flatten(column)
    if pa.types.is_fixed_size_list(values.type):  # a list of 3-vectors
        width = values.type.list_size
        values = pc.list_flatten(values).to_numpy().reshape(-1, width)
    else:
        values = values.to_numpy(zero_copy_only=False)
    return lengths, values


def scalar_per_row(table: pa.Table, name: str, missing=-1) -> np.ndarray:
    """A component holding one value per row; rows with an empty list (or no column) get
    `missing`."""
    if name not in table.column_names:
        return np.full(table.num_rows, missing)
    lengths, values = list_values(table.column(name))
    if lengths.max(initial=0) > 1:
        raise ValueError(f"{name}: expected at most one value per row")
    out = np.full(len(lengths), missing, dtype=np.result_type(values.dtype, type(missing)))
    out[lengths == 1] = values
    return out


def load_events(store) -> dict[str, np.ndarray]:
    """Every collision: exact time t (s), kind (0..4, see KINDS), balls i and j (-1 for a
    wall), normal approach speed v_n (m/s), restitution e and contact point (m)."""
    table = query(store, EVENTS, ["Points3D:class_ids", "t", "i", "j", "v_n", "e", "Points3D:positions"])
    if table is None:  # no collision logged (e.g. a run with --log-events none)
        print(f"note: the recording has no {EVENTS}")
        return {"kind": np.zeros(0, dtype=np.int64)}
    lengths, kind = list_values(table.column("Points3D:class_ids"))
    if not (lengths == 1).all():
        raise ValueError(f"{EVENTS}: expected one class id per collision row")
    return {
        "t": scalar_per_row(table, "t", np.nan),
        "kind": kind.astype(np.int64),
        "i": scalar_per_row(table, "i"),
        "j": scalar_per_row(table, "j"),  # an empty list for wall collisions
        "v_n": scalar_per_row(table, "v_n", np.nan),
        "e": scalar_per_row(table, "e", np.nan),
        "point": list_values(table.column("Points3D:positions"))[1],
    }


def count_by_kind(events: dict[str, np.ndarray]) -> dict[str, int]:
    counts = np.bincount(events["kind"], minlength=len(KINDS))
    named = {name: int(counts[k]) for k, name in enumerate(KINDS)}
    for k in range(len(KINDS), len(counts)):  # a class id this script does not know
        if counts[k]:
            named[f"class_{k}"] = int(counts[k])
    return named


def load_frames(store) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The recorded frames: times (int64 ns) and positions and velocities, each an array
    (frames, N, 3) of float32 in m and m/s, the balls in the same order in both."""
    table = query(store, BALLS, ["Points3D:positions", "velocity"])
    if table is None or "velocity" not in table.column_names:
        print(f"note: the recording has no frames with positions and velocities on {BALLS}")
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0, 3), np.float32), np.zeros((0, 0, 3), np.float32)
    t_ns = times_ns(table)
    n_pos, pos = list_values(table.column("Points3D:positions"))
    n_vel, vel = list_values(table.column("velocity"))
    n = int(n_pos[0]) if len(n_pos) else 0
    if not ((n_pos == n).all() and (n_vel == n).all()):
        raise ValueError(f"{BALLS}: every frame should hold the same N positions and velocities")
    order = np.argsort(t_ns, kind="stable")
    shape = (len(t_ns), n, 3)
    return t_ns[order], pos.reshape(shape)[order], vel.reshape(shape)[order]


# --------------------------------------------------------------------------------------------
# The band measurement
# --------------------------------------------------------------------------------------------


def sample_frames(t_ns, params, sim_time_s):
    """Indices of the frames at the measurement's sample instants, and the instants' numbers.

    The instants are t = (k + j/phases)/f for cycles k >= warmup_cycles and j = 0..phases-1,
    i.e. t = m / (f * phases) with m = k * phases + j. A frame is at an instant when
    t * f * phases is within 1e-6 of an integer m (frame times are stored in ns). The run
    samples the instants before its end, t < sim_time_s: the instant at the end itself is
    the first of whatever continues the run (a resumed run), so it is left out here too.
    """
    f, phases = params["frequency"], params["phases"]
    x = t_ns * 1e-9 * f * phases
    m = np.rint(x)
    on_grid = np.abs(x - m) < 1e-6
    before_end = m < sim_time_s * f * phases - 1e-6
    keep = on_grid & before_end & (m >= params["warmup_cycles"] * phases)
    idx = np.flatnonzero(keep)
    return idx, m[idx].astype(np.int64)


def band_mask(z, m, params):
    """Which balls are in the band: band_lo <= h/d < band_hi, with h the height of the centre
    above the plate's mean position ("mean") or above the plate itself ("plate").

    z: (instants, N) heights from the plate's mean position (m); m: the instants' numbers.
    """
    d = params["diameter"]
    h = np.asarray(z, dtype=np.float64)
    if params.get("band_reference", "mean") == "plate":
        f, phases = params["frequency"], params["phases"]
        omega = 2 * math.pi * f
        amplitude = params["gamma"] * params["gravity"] / omega**2
        # z_box(t) = A sin(2 pi f t) at t = m/(f phases): the phase is 2 pi j/phases
        phase = 2 * math.pi * (m % phases) / phases
        h = h - amplitude * np.sin(phase)[:, None]
    hd = h / d
    return (hd >= params["band_lo"]) & (hd < params["band_hi"])


def velocity_distribution(vx):
    """P(c), c = v_x / sigma_x with sigma_x = sqrt(<v_x^2>), on bins of width 0.1 centred on 0
    covering [-8.05, 8.05]; the density is normalised by all the samples (as the summary's).
    """
    vx = np.asarray(vx, dtype=np.float64)
    n = vx.size
    sigma = math.sqrt(np.mean(vx**2))
    c = vx / sigma
    n_bins = int(round(2 * C_MAX / BIN_WIDTH))
    edges = (np.arange(n_bins + 1) - n_bins / 2) * BIN_WIDTH
    counts, _ = np.histogram(c, edges)
    norm = n * BIN_WIDTH
    return {
        "samples": n,
        "sigma_x_si": sigma,
        "edges": edges,
        "counts": counts,
        "density": counts / norm,
        "density_err": np.sqrt(counts) / norm,  # Poisson, samples taken as independent
        "p0_sigma": np.count_nonzero(np.abs(c) < BIN_WIDTH / 2) / norm,
        "kurtosis": float(np.mean(c**4)),
        "mean_c": float(np.mean(c)),
    }


def summary_histogram(measurement):
    """The run's own histogram (`measurement.histogram`) as arrays."""
    bins = measurement.get("histogram") or []
    lo = np.array([b["lo"] for b in bins])
    hi = np.array([b["hi"] for b in bins])
    return {
        "edges": np.append(lo, hi[-1:]),
        "centres": 0.5 * (lo + hi),
        "density": np.array([b["density"] for b in bins]),
        "density_err": np.array([b.get("density_err", 0.0) for b in bins]),
    }


# --------------------------------------------------------------------------------------------
# Plot
# --------------------------------------------------------------------------------------------


def plot_distribution(dist, run_hist, title, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres = 0.5 * (dist["edges"][1:] + dist["edges"][:-1])
    gauss_c = np.linspace(-C_MAX, C_MAX, 801)
    gauss = np.exp(-0.5 * gauss_c**2) / math.sqrt(2 * math.pi)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    for ax, log in zip(axes, (False, True)):
        ax.plot(gauss_c, gauss, ls="--", color="0.55", lw=1, label="Gaussian")
        if len(run_hist["centres"]):
            run_density = run_hist["density"]
            if log:  # leave empty bins out instead of drawing them down to zero
                run_density = np.where(run_density > 0, run_density, np.nan)
            ax.stairs(run_density, run_hist["edges"], baseline=None, color="tab:blue",
                      lw=1.4, label="run (summary)")
        shown = dist["counts"] > 0
        ax.errorbar(centres[shown], dist["density"][shown], yerr=dist["density_err"][shown],
                    fmt="o", ms=2.5, color="tab:red", elinewidth=0.7,
                    label="recomputed from recording")
        ax.set_xlabel(r"$c = v_x/\sigma_x$")
        ax.set_ylabel(r"$P(v_x/\sigma_x)$")
        ax.grid(alpha=0.3)
        if log:
            ax.set_yscale("log")
            positive = dist["density"][shown]
            low = positive.min() if positive.size else 1e-4
            ax.set_ylim(low / 3, 1.5)
            reach = np.abs(centres[shown]).max() if shown.any() else 4.0
            ax.set_xlim(-min(C_MAX, reach + 0.75), min(C_MAX, reach + 0.75))
            ax.set_title("log scale")
        else:
            ax.set_xlim(-4.5, 4.5)
            ax.set_ylim(bottom=0)
            ax.set_title("linear scale")
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.savefig(out, dpi=120)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recording", type=Path, help="the run's .rrd recording")
    ap.add_argument("summary", type=Path, help="the run's JSON summary (--summary)")
    ap.add_argument("--plot", type=Path, help="output PNG (default: beside the recording)")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 unless the recording reproduces the summary")
    args = ap.parse_args(argv)

    summary = json.loads(args.summary.read_text())
    params = summary.get("parameters") or {}
    failures: list[str] = []

    _, api = rrd_reader_class()
    print(f"recording {args.recording} (rerun-sdk {rr.__version__}, {api})")
    store = open_recording(args.recording)

    # Collisions by kind.
    events = load_events(store)
    counts = count_by_kind(events)
    expected = summary.get("events", {})
    print(f"\ncollisions by kind   {'recording':>10} {'summary':>10}")
    for name in dict.fromkeys([*KINDS, *counts]):
        got, want = counts.get(name, 0), expected.get(name)
        flag = "" if got == want else "  <-- differs"
        print(f"  {name:<18} {got:>10} {want if want is not None else '-':>10}{flag}")
        if got != want:
            failures.append(f"{name} collisions: {got} in the recording, {want} in the summary")
    print(f"  {'total':<18} {len(events['kind']):>10} {summary.get('collisions', '-'):>10}")

    # Frames.
    t_ns, pos, vel = load_frames(store)
    if len(t_ns):
        print(f"\nframes: {len(t_ns)} of {pos.shape[1]} balls, "
              f"t = {t_ns[0] * 1e-9:g} .. {t_ns[-1] * 1e-9:g} s")
    else:
        print("\nframes: none")

    measurement = summary.get("measurement")
    if not measurement:
        print(f"\nno band measurement in the summary (scene {summary.get('scene', '?')}): "
              "band part skipped")
    elif not params:
        print("\nthe summary has no `parameters`: band part skipped")
    elif "samples" not in measurement or "sigma_x_si" not in measurement:
        # A run too short for its warm-up, or one whose measurement failed: the summary says
        # why in `unavailable`; the counts above are still checked.
        why = measurement.get("unavailable", "the summary's measurement has no samples")
        print(f"\nband measurement unavailable: {why} (the run has "
              f"{summary.get('cycles', '?')} cycles, warmup_cycles = "
              f"{params.get('warmup_cycles', '?')}): band part skipped")
    else:
        observations = None
        if measurement.get("phases"):
            observations = sum(p["observations"] for p in measurement["phases"])
        f, phases = params["frequency"], params["phases"]
        idx, m = sample_frames(t_ns, params, summary.get("sim_time_s", math.inf))
        ref = {"mean": "the plate's mean position", "plate": "the plate"}[params["band_reference"]]
        print(f"\nband {params['band_lo']:g} <= z/d < {params['band_hi']:g} above {ref}, "
              f"{phases} instants per cycle, cycles >= {params['warmup_cycles']}")
        if params.get("velocity_estimator", "instantaneous") != "instantaneous":
            print(f"  note: the run used the {params['velocity_estimator']} velocity estimator; "
                  "the recording holds instantaneous velocities")
        # Instants the run sampled for which the recording has no frame (e.g. a frame rate
        # that is not a multiple of f * phases).
        if len(idx) and observations is not None and len(idx) < observations:
            print(f"  note: only {len(idx)} of the {observations} sample instants are frames: "
                  f"record with a frame rate that is a multiple of f * phases = "
                  f"{f * phases:g} per second (--frame-rate)")

        z = pos[idx, :, 2]
        in_band = band_mask(z, m, params)
        vx = vel[idx, :, 0][in_band]
        want_n = measurement["samples"]
        print(f"  {'':<18} {'recording':>12} {'summary':>12}")
        print(f"  {'sample instants':<18} {len(idx):>12} {observations if observations is not None else '-':>12}")
        print(f"  {'samples':<18} {vx.size:>12} {want_n:>12}")
        if abs(vx.size - want_n) > max(2, 1e-4 * want_n):
            failures.append(f"samples: {vx.size} recomputed, {want_n} in the summary")
        if vx.size == 0:
            print("  no samples in the band: nothing to histogram")
            if want_n:
                failures.append("no samples recomputed")
        else:
            dist = velocity_distribution(vx)
            rel = dist["sigma_x_si"] / measurement["sigma_x_si"] - 1
            print(f"  {'sigma_x (m/s)':<18} {dist['sigma_x_si']:>12.7f} "
                  f"{measurement['sigma_x_si']:>12.7f}   relative difference {rel:+.1e}")
            print(f"  {'P(0) sigma_x':<18} {dist['p0_sigma']:>12.5f} {measurement.get('p0_sigma', math.nan):>12.5f}")
            print(f"  {'kurtosis':<18} {dist['kurtosis']:>12.4f} {measurement.get('kurtosis', math.nan):>12.4f}")
            if not abs(rel) <= 1e-4:
                failures.append(f"sigma_x: {dist['sigma_x_si']:.7g} m/s recomputed, "
                                f"{measurement['sigma_x_si']:.7g} m/s in the summary "
                                f"(relative difference {rel:+.1e} > 1e-4)")
            out = args.plot or args.recording.with_suffix(".png")
            title = (rf"{args.recording.name}: $P(v_x/\sigma_x)$ for "
                     rf"{params['band_lo']:g} $\leq z/d <$ {params['band_hi']:g}, "
                     rf"{vx.size} samples, $\sigma_x$ = {dist['sigma_x_si']:.4f} m/s, "
                     rf"$P(0)\sigma_x$ = {dist['p0_sigma']:.3f}, kurtosis {dist['kurtosis']:.2f}")
            plot_distribution(dist, summary_histogram(measurement), title, out)
            print(f"\nplot: {out}")

    if args.check:
        if failures:
            print("\ncheck FAILED: the recording does not reproduce the summary:", file=sys.stderr)
            for msg in failures:
                print(f"  - {msg}", file=sys.stderr)
            return 1
        print("\ncheck passed: the recording reproduces the summary")
    return 0


if __name__ == "__main__":
    sys.exit(main())
