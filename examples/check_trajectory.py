#!/usr/bin/env python3
"""Check a layer run's trajectory export against the benchmark's rules, with numpy alone.

    python examples/check_trajectory.py RUN.npz RUN.json [--box-width W]

RUN.npz is what `sidewall run layer ... --npz RUN.npz --summary RUN.json` wrote. The script
loads it as the benchmark's evaluator does (numpy.load(..., allow_pickle=False)), checks every
rule of cbizon/granular_benchmark's `challenge/prompt.md` and `harness/balls_bench/trajectory.py`
(the nine arrays, their shapes, finite values, strictly increasing time spanning the cycles,
the 32-phase grid from phase 0, non-negative integer collision counts, mean diameter 1), then
recomputes the height-field metrics of `harness/METRICS.md` (top surface on a grid, empty cells
at the median, periodic Gaussian smoothing with sigma = 2 cells, contrast, dominant wavelength,
Q2/Q4/Q6) independently of sidewall and compares their means per phase with the run's summary
(`patterns.per_phase`). Exits 1 on the first disagreement, with the reason.
"""

import argparse
import json
import sys

import numpy as np

ARRAYS = (
    "time",
    "drive_phase",
    "positions",
    "velocities",
    "angular_velocities",
    "diameters",
    "plate_z",
    "plate_vz",
    "collision_counts",
)


def fail(message):
    print(f"check_trajectory: {message}", file=sys.stderr)
    sys.exit(1)


def gaussian_wrap(field, sigma):
    """scipy.ndimage.gaussian_filter(field, sigma, mode="wrap"): a kernel cut at
    int(4 sigma + 0.5), normalised, along each axis."""
    half = int(4.0 * sigma + 0.5)
    offsets = np.arange(-half, half + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    weights /= weights.sum()
    out = field
    for axis in (1, 0):
        out = sum(w * np.roll(out, -k, axis=axis) for k, w in zip(offsets, weights))
    return out


def top_height_field(positions, diameters, plate_z, box_width, grid):
    xy = np.clip(np.floor(positions[:, :2] * grid / box_width).astype(np.int64), 0, grid - 1)
    top = positions[:, 2] + diameters / 2.0 - plate_z
    field = np.full((grid, grid), -np.inf)
    np.maximum.at(field, (xy[:, 1], xy[:, 0]), top)
    occupied = np.isfinite(field)
    field[~occupied] = float(np.median(field[occupied]))
    return field


def height_metrics(field, box_width):
    smoothed = gaussian_wrap(field, 2.0)
    contrast = float(np.std(smoothed))
    if contrast == 0:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    standardized = (smoothed - np.mean(smoothed)) / contrast
    window = np.hanning(field.shape[0])
    power = np.abs(np.fft.fft2(standardized * np.outer(window, window))) ** 2
    k = np.fft.fftfreq(field.shape[0], d=1.0 / field.shape[0])
    kx, ky = np.meshgrid(k, k)
    radial = np.hypot(kx, ky)
    shell_power = np.bincount(np.rint(radial).astype(np.int64).ravel(), weights=power.ravel())
    shell_power[:2] = 0.0
    peak = int(np.argmax(shell_power))
    if peak == 0 or shell_power[peak] <= 0:
        return (contrast, 0.0, 0.0, 0.0, 0.0)
    annulus = np.abs(radial - peak) <= 0.75
    p = power[annulus]
    theta = np.arctan2(ky[annulus], kx[annulus])
    order = lambda m: float(np.abs(np.sum(p * np.exp(1j * m * theta))) / np.sum(p))
    return (contrast, box_width / peak, order(2), order(4), order(6))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz")
    ap.add_argument("summary")
    args = ap.parse_args()
    summary = json.load(open(args.summary))
    # A `sidewall patterns` case file wraps the run's summary with the case's bookkeeping.
    if "parameters" not in summary and isinstance(summary.get("summary"), dict):
        summary = summary["summary"]
    if "parameters" not in summary:
        sys.exit(f"{args.summary}: not a sidewall summary (no `parameters`)")
    params = summary["parameters"]
    box_width = float(params["box_width"])
    phases = int(params["phases"])
    with np.load(args.npz, allow_pickle=False) as archive:
        missing = set(ARRAYS) - set(archive.files)
        if missing:
            fail(f"missing arrays {sorted(missing)}")
        a = {name: np.asarray(archive[name]) for name in ARRAYS}
    for name, value in a.items():
        if value.dtype.kind not in "fiu" or not np.all(np.isfinite(value)):
            fail(f"{name} is not a finite real array")
    frames = a["time"].shape[0]
    n = a["diameters"].shape[0]
    if frames <= phases or (frames - 1) % phases:
        fail(f"{frames} frames is not a whole number of {phases}-phase cycles plus one")
    cycles = (frames - 1) // phases
    shapes = {
        "time": (frames,),
        "drive_phase": (frames,),
        "positions": (frames, n, 3),
        "velocities": (frames, n, 3),
        "angular_velocities": (frames, n, 3),
        "diameters": (n,),
        "plate_z": (frames,),
        "plate_vz": (frames,),
        "collision_counts": (frames - 1, 3),
    }
    for name, shape in shapes.items():
        if a[name].shape != shape:
            fail(f"{name} has shape {a[name].shape}, expected {shape}")
    if n != int(params["n"]):
        fail(f"{n} particles, the run had {params['n']}")
    if np.any(np.diff(a["time"]) <= 0):
        fail("time is not strictly increasing")
    # Reduced units: the drive frequency in cycles per sqrt(d/g).
    f_red = float(params["frequency"]) * np.sqrt(float(params["diameter"]) / float(params["gravity"]))
    span = float(a["time"][-1] - a["time"][0])
    if not np.isclose(span, cycles / f_red, rtol=1e-6, atol=1e-9):
        fail(f"time spans {span}, expected {cycles / f_red}")
    expected_phase = (np.arange(frames) % phases) / phases
    if np.max(np.abs(((a["drive_phase"] - expected_phase + 0.5) % 1.0) - 0.5)) > 1e-6:
        fail("drive_phase is not a phase-zero grid")
    counts = a["collision_counts"]
    if counts.dtype.kind not in "iu" or np.any(counts < 0):
        fail("collision counts are not non-negative integers")
    if abs(float(np.mean(a["diameters"])) - 1.0) > 1e-3:
        fail(f"mean diameter {np.mean(a['diameters'])}, expected 1")
    # The plate: z = A sin(2 pi f t), moving up at phase 0.
    if np.any(a["plate_vz"][::phases] <= 0):
        fail("the plate is not moving up at phase 0")
    print(f"{args.npz}: {frames} frames ({cycles} cycles x {phases} phases + 1), {n} particles, "
          f"{int(counts[:, 0].sum())} ball-ball, {int(counts[:, 1].sum())} wall, "
          f"{int(counts[:, 2].sum())} plate collisions")

    grid = int(summary["patterns"]["grid"])
    per_frame = np.array([
        height_metrics(
            top_height_field(a["positions"][k], a["diameters"], a["plate_z"][k], box_width, grid),
            box_width)
        for k in range(frames)
    ])
    worst = 0.0
    # Per phase over the whole cycles, the endpoint frame left out (the benchmark's
    # metrics.phase_conditioned).
    whole = per_frame[:-1]
    for row in summary["patterns"]["per_phase"]:
        j = int(row["phase"])
        if int(row["frames"]) != len(whole[j::phases]):
            fail(f"phase {j}: {row['frames']} frames in the summary, {len(whole[j::phases])} in the file")
        mean = whole[j::phases].mean(axis=0)
        for col, key in ((0, "contrast"), (1, "wavelength_mean"), (2, "q2"), (3, "q4"), (4, "q6")):
            diff = abs(mean[col] - float(row[key]))
            worst = max(worst, diff)
            if diff > 1e-9:
                fail(f"phase {j}: {key} {row[key]} in the summary, {mean[col]} from the file")
    print(f"patterns: the summary's per-phase contrast, mean wavelength and Q2/Q4/Q6 agree with numpy's to {worst:.1e}")


if __name__ == "__main__":
    main()
