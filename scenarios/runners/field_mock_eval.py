"""Chapter 6's evaluation on the mock field's recording (part of the ``field_mock`` runner).

:func:`evaluate_reconstruction` trains the fruit segmenter on a separate rows field (or uses the
rendered labels), runs :func:`scenarios.commands.reconstruct.reconstruct` on the recording with
those
masks, and compares the result with the truth: ATE/RPE of the trajectory, and Table 6.1 (each
true fruit matched to the nearest reconstructed fruit; semi-axes sorted major, minor 1,
minor 2; axis ratio = major / mean of the minors, as the chapter's table computes it; errors
are (estimate - truth) / truth).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from scenarios.runner import RunContext, save_figure
from sim.field import FIELD_LABELS

__all__ = ["evaluate_reconstruction", "table_6_1"]

METHODS = ("direct", "msac", "sift")
METHOD_NAMES = {"direct": "Direct", "msac": "MSAC", "sift": "SIFT differences"}
CLOUDS = ("model", "raw")


def _train_segmenter(cfg, ctx: RunContext):
    from algorithms.segmentation.dense import DenseSegmenter, image_features
    from sim.field import FieldCameraParams, build_field, row_pass

    world = build_field(cfg.training_world, np.random.SeedSequence(ctx.seed, spawn_key=(61,)))
    try:
        train = []
        for r in cfg.training_rows:
            train += list(row_pass(world, r, FieldCameraParams.robot(),
                                   cfg.training_frames_per_row, stride=cfg.training_stride))
            ctx.progress(len(train), len(cfg.training_rows) * cfg.training_frames_per_row,
                         "segmenter training frames")
    finally:
        world.close()
    fruit = FIELD_LABELS.index("fruit")
    feats = [image_features(f.rgb, cfg.segmentation) for f in train]
    return DenseSegmenter(cfg.segmentation).fit([f.rgb for f in train],
                                                [f.labels == fruit for f in train],
                                                seed=ctx.seed, features=feats)


def _axes_cm(fit: dict) -> np.ndarray:
    return 100 * np.sort(np.asarray(fit["semi_axes_m"]))[::-1]


def _ratio(axes: np.ndarray) -> float:
    return float(axes[0] / np.mean(axes[1:]))


def _match(centres: np.ndarray, truth_rows: list[dict]) -> list[tuple[int | None, float]]:
    """Each true fruit's reconstructed fruit: a one-to-one assignment by centre distance.

    A truth is matched only when the fit's centre lies within the true fruit's extent (its
    largest semi-axis); otherwise it has no fit, and the nearest distance is kept for the report.
    Returns ``(index into centres or None, distance to the nearest centre)`` per truth.
    """
    from scipy.optimize import linear_sum_assignment

    truth_c = np.array([t["centre_m"] for t in truth_rows], float).reshape(-1, 3)
    if not len(centres):
        return [(None, float("inf"))] * len(truth_rows)
    d = np.linalg.norm(truth_c[:, None, :] - centres[None, :, :], axis=2)
    extent = np.array([max(t["semi_axes_m"]) for t in truth_rows], float)[:, None]
    inside = d <= extent
    out: list[tuple[int | None, float]] = [(None, float(d[i].min())) for i in range(len(d))]
    # pairs outside a fruit's extent cost more than any assignment of pairs inside
    cost = np.where(inside, d, 1e6)
    for i, j in zip(*linear_sum_assignment(cost)):
        if inside[i, j]:
            out[i] = (int(j), float(d[i, j]))
    return out


def table_6_1(fruit_result: dict, truth_rows: list[dict]) -> dict:
    """Per true fruit (A, B, ...) and cloud kind and method: axes, volume, ratio and errors.

    True fruits are matched one to one to the reconstructed fruits (:func:`_match`); a truth
    without a fit within its extent gets ``matched_fruit: null`` and failed entries naming the
    nearest fit's distance, never another fruit's fit.
    """
    found = [f for f in fruit_result.get("fruits", []) if "keyframes" in f]
    centres = np.array([fruit_result["fruit_centres_m"][f["index"]] for f in found],
                       float).reshape(-1, 3)
    table: dict = {}
    for ti, (t, (j, dist)) in enumerate(zip(truth_rows, _match(centres, truth_rows))):
        name = chr(ord("A") + ti)
        axes_t = 100 * np.sort(np.asarray(t["semi_axes_m"]))[::-1]
        row: dict = {"truth": {"semi_axes_cm": axes_t.tolist(),
                               "volume_cm3": 1e6 * t["volume_m3"], "axis_ratio": _ratio(axes_t)}}
        if found:
            row["matched_fruit"] = None if j is None else found[j]["index"]
            row["centre_distance_m"] = dist
        for kind in CLOUDS:
            for m in METHODS:
                if j is None:
                    why = (f"no fitted fruit within this fruit's extent (nearest {dist:.2f} m)"
                           if found else "no fruit fitted")
                    row[f"{kind}.{m}"] = {"ok": False, "reason": why}
                    continue
                fit = found[j].get(kind, {}).get(m)
                if not fit or not fit.get("ok"):
                    row[f"{kind}.{m}"] = {"ok": False,
                                          "reason": (fit or {}).get("reason", "not run")}
                    continue
                ax = _axes_cm(fit)
                vol = 1e6 * fit["volume_m3"]
                row[f"{kind}.{m}"] = {
                    "ok": True, "semi_axes_cm": ax.tolist(), "volume_cm3": vol,
                    "axis_ratio": _ratio(ax),
                    "axis_errors": ((ax - axes_t) / axes_t).tolist(),
                    "volume_error": (vol - row["truth"]["volume_cm3"])
                    / row["truth"]["volume_cm3"],
                    "ratio_error": (_ratio(ax) - _ratio(axes_t)) / _ratio(axes_t),
                    "centre_error_m": float(np.linalg.norm(np.asarray(fit["centre_m"])
                                                           - t["centre_m"]))}
        table[name] = row
    return table


def _fmt_table(table: dict) -> str:
    names = list(table)
    head = "| cloud | quantity | truth " + " ".join(
        f"| {METHOD_NAMES[m]} {n} " for m in METHODS for n in names) + "|"
    sep = "|---" * (3 + len(METHODS) * len(names)) + "|"
    truth_cells = " / ".join(f"{n}: " + ", ".join(f"{a:.1f}" for a in
                                                  table[n]["truth"]["semi_axes_cm"])
                             for n in names)
    lines = [f"Truth semi-axes [cm]: {truth_cells}; volumes "
             + ", ".join(f"{n}: {table[n]['truth']['volume_cm3']:.1f} cm3" for n in names), "",
             head, sep]
    quantities = [("Major [cm]", lambda c: f"{c['semi_axes_cm'][0]:.1f}"),
                  ("Minor 1 [cm]", lambda c: f"{c['semi_axes_cm'][1]:.1f}"),
                  ("Minor 2 [cm]", lambda c: f"{c['semi_axes_cm'][2]:.1f}"),
                  ("Volume [cm3]", lambda c: f"{c['volume_cm3']:.1f}"),
                  ("Major/Minor", lambda c: f"{c['axis_ratio']:.2f}"),
                  ("Major error", lambda c: f"{100 * c['axis_errors'][0]:.1f} %"),
                  ("Minor 1 error", lambda c: f"{100 * c['axis_errors'][1]:.1f} %"),
                  ("Minor 2 error", lambda c: f"{100 * c['axis_errors'][2]:.1f} %"),
                  ("Volume error", lambda c: f"{100 * c['volume_error']:.1f} %"),
                  ("Major/Minor error", lambda c: f"{100 * c['ratio_error']:.1f} %")]
    truth_q = {"Major [cm]": lambda t: f"{t['semi_axes_cm'][0]:.1f}",
               "Minor 1 [cm]": lambda t: f"{t['semi_axes_cm'][1]:.1f}",
               "Minor 2 [cm]": lambda t: f"{t['semi_axes_cm'][2]:.1f}",
               "Volume [cm3]": lambda t: f"{t['volume_cm3']:.1f}",
               "Major/Minor": lambda t: f"{t['axis_ratio']:.2f}"}
    for kind in CLOUDS:
        for q, fn in quantities:
            tq = " / ".join(truth_q[q](table[n]["truth"]) for n in names) if q in truth_q else "-"
            cells = []
            for m in METHODS:
                for n in names:
                    c = table[n].get(f"{kind}.{m}")
                    cells.append(fn(c) if c and c.get("ok") else "failed")
            lines.append(f"| {'Model' if kind == 'model' else 'Raw'} | {q} | {tq} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate_reconstruction(cfg, ctx: RunContext, folder: Path, frames: list,
                            truth_rows: list[dict]) -> tuple[dict, str, list[str], bool]:
    """Run and score the reconstruction (module docstring)."""
    from recordings.tum import TumRgbdSequence
    from scenarios.commands.reconstruct import reconstruct

    fruit = FIELD_LABELS.index("fruit")
    t0 = time.perf_counter()
    if cfg.masks == "segmentation":
        seg = _train_segmenter(cfg, ctx)
        ctx.timings["segmenter_training_s"] = time.perf_counter() - t0

        def masks(i: int):
            return seg.predict(frames[i].rgb).mask
    else:
        def masks(i: int):
            return frames[i].labels == fruit
    seq = TumRgbdSequence(folder)
    out = ctx.out_dir / "reconstruction"
    t1 = time.perf_counter()
    result = reconstruct(seq, out, cfg.pipeline, masks=masks, progress=ctx.progress,
                         rng=ctx.seed)
    ctx.timings["reconstruction_s"] = time.perf_counter() - t1
    for k, v in result.pop("timings").items():
        ctx.timings[f"reconstruction_{k}"] = v
    # the mask accuracy on the frames the fits used
    table = table_6_1(result.get("fruit", {}), truth_rows)
    traj = result.get("trajectory", {})
    ate = traj.get("ate_rmse_m")
    msac_errors = {n: row.get("model.msac", {}).get("volume_error") for n, row in table.items()}
    ok_ate = ate is not None and ate <= cfg.ate_bar_m
    ok_msac = all(e is not None and abs(e) <= cfg.volume_error_bar for e in msac_errors.values())
    metrics = {"trajectory": traj, "keyframes": result.get("keyframes"),
               "mesh": result.get("mesh"), "masks": cfg.masks,
               "fruits_found": result.get("fruit", {}).get("fruits_found"),
               "table_6_1": table,
               "bars": {"ate_rmse_m": ate, "ate_bar_m": cfg.ate_bar_m, "ate_ok": ok_ate,
                        "msac_model_volume_errors": msac_errors,
                        "volume_error_bar": cfg.volume_error_bar, "msac_ok": ok_msac}}
    ate_txt = "n/a" if ate is None else f"{1000 * ate:.1f} mm"
    report = (f"## Reconstruction (chapter 6)\n\nMasks: {cfg.masks}. Outputs in "
              "`reconstruction/` (`trajectory.txt`, `mesh.ply`, `model_frames/`, `fits.json`).\n\n"
              f"Trajectory ({result.get('keyframes')} keyframes): ATE RMSE {ate_txt} (bar "
              f"{1000 * cfg.ate_bar_m:.0f} mm), RPE "
              f"{1000 * traj.get('rpe_trans_rmse_m', float('nan')):.2f} mm / "
              f"{traj.get('rpe_rot_rmse_deg', float('nan')):.3f} deg per frame.\n\n"
              "### Table 6.1 (simulated)\n\n" + _fmt_table(table) + "\n\n"
              "MSAC volume error on model-based clouds: "
              + ", ".join(f"{n} {100 * e:.1f} %" if e is not None else f"{n} failed"
                          for n, e in msac_errors.items())
              + f" (bar {100 * cfg.volume_error_bar:.0f} %).")
    plots = [_plot_fits(ctx, frames, result.get("fruit", {}), seq)]
    return metrics, report, [p for p in plots if p], ok_ate and ok_msac


def _plot_fits(ctx: RunContext, frames: list, fruit: dict, seq) -> str | None:
    """Each fruit's first keyframe with the fitted ellipsoids' outlines (like Fig. 6.4)."""
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from algorithms.types import Ellipsoid

    found = [f for f in fruit.get("fruits", []) if "keyframes" in f]
    if not found:
        return None
    traj = {i: p for i, p in enumerate(_read_traj(ctx.out_dir / "reconstruction"))}
    k = seq.intrinsics
    fig, axes = plt.subplots(1, len(found), figsize=(5 * len(found), 4), squeeze=False)
    colours = {"direct": (255, 60, 60), "msac": (60, 160, 255), "sift": (255, 220, 40)}
    for ax, f in zip(axes[0], found):
        i = f["keyframes"][0]
        img = frames[i].rgb.copy()
        pose = traj[i]
        for m, col in colours.items():
            fit = f.get("model", {}).get(m)
            if not fit or not fit.get("ok"):
                continue
            e = Ellipsoid(np.array(fit["centre_m"]), np.array(fit["semi_axes_m"]),
                          np.array(fit["rotation"]))
            pts = e.surface_points(24, 48)
            cam = (pts - pose[:3, 3]) @ pose[:3, :3]
            cam = cam[cam[:, 2] > 0.05]
            uv = k.project(cam)
            for u, v in np.round(uv).astype(int):
                if 0 <= u < k.width and 0 <= v < k.height:
                    cv2.circle(img, (int(u), int(v)), 1, col, -1)
        ax.imshow(img)
        ax.set_title(f"fruit {f['index']}, frame {i}: direct (red), MSAC (blue), SIFT (yellow)",
                     fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "fits.png")


def _read_traj(folder: Path) -> list[np.ndarray]:
    from recordings.tum import read_tum_trajectory

    t = read_tum_trajectory(folder / "trajectory.txt")
    return [t.pose(i).matrix for i in range(len(t))]
