"""``fire-calibrate-real``: QuickBlaze calibrated on labelled real clips and synthetic sets.

The chapter tuned its parameters by hand on three videos (2.3); the synthetic ``fire-calibrate``
does the same on synthetic ones, and its choice did not hold on real footage (issue 22: 26 % of
distractor frames flagged on real CCTV clips). This runner searches one grid on both:

- **Data.** The labelled real clips (``labels``: a CSV read by
  :func:`recordings.fire_labels.read_fire_labels`; default: the shared clips, with
  ``scenarios/labels/fire_shared.csv``), each cut to its usable frames and at most
  ``max_frames``, plus the synthetic ``synthetic_sets`` generated at the run's seed.
- **Grid.** Each stream's own grid (flame: ``red_threshold`` x ``intensity_threshold`` x
  ``flow_growth_threshold``; smoke: ``smoke_threshold`` x ``omega_threshold`` x
  ``smoke_dynamics``), each setting run once per clip; then every flame x smoke x
  ``global_change`` x ``persistence`` combination is replayed from the streams' marks
  (:func:`scenarios.evaluation.fire.replay_alarms`, exact).
- **Rule** (:func:`choose`). Over the clips of a fold: every synthetic fire video must be found
  (the chapter's own rule on its calibration videos, 2.3); among the settings that do, the
  smallest cost ``missed real fire clips + mean distractor FER [%] / fer_points_per_fire_clip``
  wins (the mean over the real and synthetic distractors and the pre-fire frames of fire
  clips; one fire clip found is worth ``fer_points_per_fire_clip`` points of false frames),
  then the smallest median delay, then the chapter's values (Table 2.1) and the suppression
  off. Issue 22's bounds (mean FER <= 1 %, none above 3 %) are reported against, not imposed:
  on the shared clips no setting of the grid meets them and still finds fires.
- **Leave one clip out.** For every real clip, the rule chooses on all other clips (real and
  synthetic) and the clip is scored with that choice: its figure never saw the clip. The
  parameters written to ``quickblaze.yaml`` are the rule's choice on all clips.
- **Simulation against reality.** For every combination, the mean distractor frame error rate on
  the synthetic distractors and on the real ones, and their Spearman rank correlation over the
  grid: how well the synthetic set ranks parameter sets as the real clips do.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np
import yaml

from algorithms.checks import BYTE, NON_NEGATIVE, POSITIVE, POSITIVE_INT, UNIT, validated
from algorithms.fire.quickblaze import FireKind, QuickBlazeParams
from algorithms.fire.suppression import (
    GlobalChangeParams,
    PersistenceParams,
    SmokeDynamicsParams,
    SuppressionParams,
)
from recordings.errors import RecordingFormatError
from recordings.fire_labels import ClipClass, read_fire_labels
from scenarios import repo_path
from scenarios.config import to_dict
from scenarios.evaluation.fire import (
    ClipScore,
    LoadedClip,
    guard_flags,
    load_clip,
    read_labelled_clips,
    replay_alarm_cells,
    score_flags,
    stream_marks,
    summarise,
)
from scenarios.runner import RunContext, RunOutcome, save_figure
from scenarios.runners.fire_benchmark import FireSet, generate_set, load_quickblaze_params

__all__ = ["FireJointCalibrationConfig", "Setting", "choose", "run"]



@dataclass(frozen=True, kw_only=True)
@validated(max_frames=POSITIVE_INT, duration_s=POSITIVE, fps=POSITIVE, max_mean_fer=UNIT,
           max_fer=UNIT, red_threshold=BYTE, intensity_threshold=BYTE,
           flow_growth_threshold=NON_NEGATIVE, smoke_threshold=BYTE, omega_threshold=NON_NEGATIVE,
           flame_min_threshold=BYTE, workers=POSITIVE_INT, fer_points_per_fire_clip=POSITIVE)
class FireJointCalibrationConfig:
    """Configuration of the joint calibration (see the module docstring).

    Attributes
    ----------
    labels, clips : str
        The label CSV and the folder of the clips it names (relative to the repository root
        unless absolute); ``clips`` empty: the CSV's folder; ``labels`` empty: no real clips
        (the synthetic sets alone, as the chapter's calibration).
    max_frames : int
        Usable frames kept per real clip (from its first usable frame).
    synthetic_sets : list of FireSet
        Synthetic sets generated at the run's seed and used with the real clips.
    ranking_sets : list of FireSet
        Sets whose distractor videos are scored for the rank correlation only (they choose
        nothing): the chapter's benchmark distractors, to compare with the hard set.
    duration_s, fps : float
        Of the synthetic videos.
    color_balance : bool
        One value for the whole search (gray-world balance, 2.2.1).
    red_threshold ... omega_threshold : lists
        The streams' grids (Table 2.1's parameters).
    smoke_dynamics, global_change : list of bool
        Whether the smoke-dynamics test and the global-change guard are tried off and/or on.
    persistence : list of [k, n]
        Alarm persistence settings; ``[1, 1]`` is off (the chapter's rule).
    max_mean_fer, max_fer : float
        Issue 22's goals on the distractors' frame error rates (1 %, 3 %), reported.
    fer_points_per_fire_clip : float
        The rule's exchange rate: points of mean distractor FER one real fire clip is worth.
    workers : int
        Processes running the streams' settings (results do not depend on it).
    """

    labels: str = "scenarios/labels/fire_shared.csv"
    clips: str = "../shared/data/fire"
    max_frames: int = 300
    synthetic_sets: list[FireSet] = field(default_factory=lambda: [FireSet.CALIBRATION,
                                                                   FireSet.HARD])
    ranking_sets: list[FireSet] = field(default_factory=lambda: [FireSet.BENCHMARK])
    duration_s: float = 10.0
    fps: float = 15.0
    color_balance: bool = False
    red_threshold: list[int] = field(default_factory=lambda: [200, 230])
    intensity_threshold: list[int] = field(default_factory=lambda: [120, 150])
    flow_growth_threshold: list[float] = field(default_factory=lambda: [0.0, 0.5, 2.0])
    flame_min_threshold: list[float] = field(default_factory=lambda: [0.0, 4.0])
    smoke_threshold: list[float] = field(default_factory=lambda: [6.0, 12.0, 20.0, 40.0])
    omega_threshold: list[float] = field(default_factory=lambda: [0.25, 1.0])
    smoke_dynamics: list[bool] = field(default_factory=lambda: [False, True])
    global_change: list[bool] = field(default_factory=lambda: [False, True])
    persistence: list[list[int]] = field(default_factory=lambda: [[1, 1], [3, 5], [5, 8]])
    max_mean_fer: float = 0.01
    max_fer: float = 0.03
    fer_points_per_fire_clip: float = 5.0
    workers: int = 2


@dataclass(frozen=True)
class Setting:
    """One combination of the grid (indices into the streams' grids plus the two switches)."""

    flame: int
    smoke: int
    guard: bool
    persistence: tuple[int, int]


def _real_clips(config: FireJointCalibrationConfig, size: tuple[int, int],
                ctx: RunContext) -> list[LoadedClip]:
    if not config.labels:
        return []
    labels_path = repo_path(config.labels)
    labels = (read_labelled_clips(config.labels, config.clips) if config.clips
              else read_fire_labels(labels_path))
    out = []
    for i, lab in enumerate(labels):
        try:
            out.append(load_clip(lab, size, config.max_frames))
        except RecordingFormatError as exc:
            raise RecordingFormatError(f"{labels_path}: clip {lab.name}: {exc}") from None
        ctx.progress(i + 1, len(labels), "real clips decoded")
    return out


def _synthetic_clips(config: FireJointCalibrationConfig, ctx: RunContext,
                     which: list[FireSet], distractors_only: bool = False
                     ) -> tuple[list[LoadedClip], list[str]]:
    """The synthetic videos of the sets ``which`` and the set each belongs to."""
    out, sets = [], []
    for s in which:
        for spec, kind, frames, truth in generate_set(s, ctx, config.duration_s, config.fps):
            cls = {"both": ClipClass.FIRE_SMOKE, "flame": ClipClass.FIRE,
                   "smoke": ClipClass.SMOKE}.get(kind, ClipClass.DISTRACTOR)
            if distractors_only and cls.has_fire:
                continue
            out.append(LoadedClip(spec.name, cls, [f.rgb for f in frames],
                                  truth.first_fire_frame if cls.has_fire else None,
                                  source="synthetic"))
            sets.append(str(s))
    return out, sets


def _flame_grid(config: FireJointCalibrationConfig, base: QuickBlazeParams
                ) -> list[QuickBlazeParams]:
    return [replace(base, flame_color=replace(base.flame_color, red_threshold=rt,
                                              intensity_threshold=it),
                    flow=replace(base.flow, growth_threshold=ft),
                    motion=replace(base.motion, flame_min_threshold=floor))
            for rt, it, ft, floor in itertools.product(config.red_threshold,
                                                       config.intensity_threshold,
                                                       config.flow_growth_threshold,
                                                       config.flame_min_threshold)]


def _smoke_grid(config: FireJointCalibrationConfig, base: QuickBlazeParams
                ) -> list[QuickBlazeParams]:
    out = []
    for tau, om, dyn in itertools.product(config.smoke_threshold, config.omega_threshold,
                                          config.smoke_dynamics):
        sup = replace(base.suppression, smoke_dynamics=replace(
            base.suppression.smoke_dynamics, enabled=dyn))
        out.append(replace(base, motion=replace(base.motion, smoke_threshold=tau),
                           turbulence=replace(base.turbulence, omega_threshold=om),
                           suppression=sup))
    return out


def _marks_task(task: tuple[FireKind, QuickBlazeParams, int]) -> list:
    stream, params, cell = task
    from scenarios.parallel import shared

    return [stream_marks(params, stream, c, cell) for c in shared()]


def _map_marks(tasks: list[tuple[FireKind, QuickBlazeParams]], clips: list[LoadedClip],
               cell: int, workers: int) -> Iterator[list]:
    """Each stream setting's marks on every clip, in task order.

    Forked workers share the decoded clips; one worker, or a platform without fork, runs them
    here.
    """
    from scenarios.parallel import fork_imap

    yield from fork_imap(_marks_task, [(stream, p, cell) for stream, p in tasks], workers,
                         shared=clips)


def combined(setting: Setting, flames: list[QuickBlazeParams], smokes: list[QuickBlazeParams],
             guard: GlobalChangeParams, persistence: PersistenceParams) -> QuickBlazeParams:
    """The full parameter set of a grid combination."""
    f, s = flames[setting.flame], smokes[setting.smoke]
    k, n = setting.persistence
    return replace(f, motion=replace(f.motion, smoke_threshold=s.motion.smoke_threshold),
                   smoke_color=s.smoke_color, turbulence=s.turbulence,
                   suppression=SuppressionParams(
                       persistence=persistence if (k, n) == (1, 1) else replace(
                           persistence, enabled=True, frames=k, window=n),
                       smoke_dynamics=s.suppression.smoke_dynamics,
                       global_change=replace(guard, enabled=setting.guard)))


def _false_rates(scores: list[ClipScore]) -> list[float]:
    """Frame error rates that count against a setting (distractors and pre-fire frames)."""
    return [s.frame_error_rate for s in scores if s.frame_error_rate is not None]


def choose(table: dict[Setting, list[ClipScore]], keep: list[int],
           config: FireJointCalibrationConfig, closeness: dict[Setting, float]) -> Setting:
    """The rule of the module docstring over the clips ``keep`` (indices into each list)."""
    def key(item: tuple[Setting, list[ClipScore]]) -> tuple:
        setting, scores = item
        sub = [scores[i] for i in keep]
        rates = _false_rates(sub)
        mean = float(np.mean(rates)) if rates else 0.0
        fire = [s for s in sub if s.kind.has_fire]
        missed_real = sum(not s.detected for s in fire if s.source == "real")
        missed_synthetic = sum(not s.detected for s in fire if s.source != "real")
        delays = [s.delay_frames for s in fire if s.delay_frames is not None]
        delay = float(np.median(delays)) if delays else math.inf
        cost = missed_real + 100.0 * mean / config.fer_points_per_fire_clip
        return (missed_synthetic > 0, round(cost, 9), delay, closeness[setting])

    return min(table.items(), key=key)[0]


def _spearman(a: list[float], b: list[float]) -> float | None:
    from scipy.stats import spearmanr

    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(spearmanr(a, b).statistic)


def run(config: FireJointCalibrationConfig, ctx: RunContext) -> RunOutcome:
    """Decode, run the streams' grids, replay the combinations, choose, cross-validate."""
    t0 = time.perf_counter()
    base = replace(load_quickblaze_params("default"), color_balance=config.color_balance,
                   suppression=SuppressionParams(smoke_dynamics=SmokeDynamicsParams()))
    size = base.analysis_size
    real = _real_clips(config, size, ctx)
    synth, synth_sets = _synthetic_clips(config, ctx, config.synthetic_sets)
    ranking, ranking_sets = _synthetic_clips(config, ctx, config.ranking_sets, True)
    clips = real + synth + ranking
    nr, ns = len(real), len(synth)
    ctx.timings["decode_s"] = time.perf_counter() - t0
    flames, smokes = _flame_grid(config, base), _smoke_grid(config, base)
    cell = base.suppression.persistence.cell_px
    total = (len(flames) + len(smokes)) * len(clips)
    done = 0
    t1 = time.perf_counter()
    tasks = [(FireKind.FLAME, p) for p in flames] + [(FireKind.SMOKE, p) for p in smokes]
    marks = []
    for got in _map_marks(tasks, clips, cell, config.workers):
        marks.append(got)
        done += len(clips)
        ctx.progress(done, total, "stream settings x clips")
    flame_marks, smoke_marks = marks[:len(flames)], marks[len(flames):]
    ctx.timings["streams_s"] = time.perf_counter() - t1
    guard = GlobalChangeParams()
    held = {c.name: guard_flags(base, c, replace(guard, enabled=True)) for c in clips}
    table: dict[Setting, list[ClipScore]] = {}
    for fi, si, g, pers in itertools.product(range(len(flames)), range(len(smokes)),
                                             config.global_change, config.persistence):
        k, n = int(pers[0]), int(pers[1])
        pp = PersistenceParams(enabled=(k, n) != (1, 1), frames=k, window=n, cell_px=cell)
        row = []
        for j, c in enumerate(clips):
            cells = replay_alarm_cells([flame_marks[fi][j], smoke_marks[si][j]],
                                       held[c.name] if g else None, pp)
            row.append(score_flags(c, cells.any(axis=(1, 2)), cells, cell))
        table[Setting(fi, si, g, (k, n))] = row
    table2 = QuickBlazeParams()

    def closeness(s: Setting) -> float:
        p = combined(s, flames, smokes, guard, PersistenceParams(cell_px=cell))
        return (abs(p.flame_color.red_threshold - table2.flame_color.red_threshold) / 30
                + abs(p.flame_color.intensity_threshold
                      - table2.flame_color.intensity_threshold) / 30
                + abs(p.flow.growth_threshold - table2.flow.growth_threshold) / 10
                + abs(p.motion.smoke_threshold - table2.motion.smoke_threshold) / 20
                + abs(p.turbulence.omega_threshold - table2.turbulence.omega_threshold) / 2
                + 0.01 * (p.suppression.smoke_dynamics.enabled + s.guard
                          + (s.persistence != (1, 1)) + (p.motion.flame_min_threshold > 0)))

    close = {s: closeness(s) for s in table}
    all_idx = list(range(nr + ns))  # the ranking-only videos choose nothing
    final = choose(table, all_idx, config, close)
    loo: list[dict] = []
    loo_scores: list[ClipScore] = []
    for j in range(len(real)):
        pick = choose(table, [i for i in all_idx if i != j], config, close)
        loo_scores.append(table[pick][j])
        loo.append({**table[pick][j].as_dict(), "chosen": _describe(pick, flames, smokes)})
        ctx.progress(j + 1, len(real), "leave-one-clip-out folds")
    def mean_fer(scores: list[ClipScore], idx: list[int]) -> float | None:
        v = [scores[i].frame_error_rate for i in idx if not scores[i].kind.has_fire]
        return float(np.mean([x for x in v if x is not None])) if v else None

    groups = {"all synthetic": list(range(nr, nr + ns))}
    for name in dict.fromkeys(synth_sets):
        groups[f"{name} set"] = [nr + i for i, s in enumerate(synth_sets) if s == name]
    for name in dict.fromkeys(ranking_sets):
        groups[f"{name} set (ranking only)"] = [nr + ns + i for i, s in enumerate(ranking_sets)
                                                if s == name]
    real_idx = list(range(nr))
    real_fer = [mean_fer(sc, real_idx) for sc in table.values()]
    ranks: dict[str, float | None] = {}
    constant: dict[str, float] = {}  # sets whose FER is the same for every combination
    sim_fer: list[float] = []
    for name, idx in groups.items():
        sim = [mean_fer(sc, idx) for sc in table.values()]
        pairs = [(a, b) for a, b in zip(sim, real_fer) if a is not None and b is not None]
        ranks[name] = _spearman([a for a, _ in pairs], [b for _, b in pairs])
        if ranks[name] is None and pairs and np.ptp([a for a, _ in pairs]) == 0:
            constant[name] = pairs[0][0]
        if name == "all synthetic":
            sim_fer = [a for a, _ in pairs]
            plotted_real = [b for _, b in pairs]
    rank = ranks.get("all synthetic")
    _save_table(ctx, table, clips, flames, smokes)
    chosen = combined(final, flames, smokes, guard, PersistenceParams(cell_px=cell))
    d = to_dict(chosen)
    d.pop("analysis_size", None)
    from recordings.atomic import write_text_atomic

    write_text_atomic(ctx.out_dir / "quickblaze.yaml",
                      "# QuickBlaze parameters chosen by fire-calibrate-real on the real clips "
                      f"of {config.labels} and the synthetic sets "
                      f"{', '.join(str(x) for x in config.synthetic_sets)} "
                      f"at seed {ctx.seed}\n" + yaml.safe_dump(d, sort_keys=False))
    chapter = Setting(*_chapter_setting(flames, smokes, config))
    final_scores = table[final]
    metrics = {
        "data": {"real_clips": [c.name for c in real],
                 "synthetic_videos": [c.name for c in synth],
                 "ranking_only_videos": [c.name for c in ranking],
                 "synthetic_seed": ctx.seed, "max_frames_per_real_clip": config.max_frames,
                 "labels": config.labels},
        "grid": {"flame_settings": len(flames), "smoke_settings": len(smokes),
                 "combinations": len(table)},
        "chosen": d, "chosen_setting": _describe(final, flames, smokes),
        "in_sample": {"real": summarise(final_scores[:nr]),
                      "synthetic": summarise(final_scores[nr:nr + ns])},
        "leave_one_clip_out": {"real": summarise(loo_scores), "per_clip": loo,
                               "goals": _goals(summarise(loo_scores), config)},
        "frozen_before": {"real": summarise(table[chapter][:nr]) if chapter in table else None,
                          "setting": _describe(chapter, flames, smokes)},
        "sim_vs_real": {"spearman_mean_distractor_fer": rank, "combinations": len(sim_fer),
                        "spearman_by_set": ranks, "constant_fer_sets": constant},
        "trade_off": _trade_off(table, real_idx, flames, smokes),
        "ablation": _ablation(table, final, flames, smokes, nr, ns),
    }
    ctx.timings["search_s"] = time.perf_counter() - t0
    plots = [_plot_ranking(ctx, sim_fer, plotted_real, rank)] if sim_fer else []
    return RunOutcome(metrics, _report(metrics, loo, config), plots)


#: frame error rate ceilings of the trade-off table
CEILINGS = (0.01, 0.03, 0.05, 0.10, 0.20, 1.0)


def _goals(s: dict, config: FireJointCalibrationConfig) -> dict:
    """Issue 22's goals on a summary.

    The bounds on the distractors' frame error rates, and every fire clip found but the 40 m
    distant F01.
    """
    mean, worst = s["mean_distractor_frame_error_rate"], s["max_distractor_frame_error_rate"]
    return {"mean_fer_at_most": config.max_mean_fer,
            "mean_fer_met": mean is not None and mean <= config.max_mean_fer,
            "worst_fer_at_most": config.max_fer,
            "worst_fer_met": worst is not None and worst <= config.max_fer,
            "all_fire_but_f01_found": not [c for c in s["missed"] if not c.startswith("F01")]}


def _trade_off(table: dict[Setting, list[ClipScore]], idx: list[int],
               flames: list[QuickBlazeParams], smokes: list[QuickBlazeParams]) -> list[dict]:
    """The most fire clips any combination finds under each ceiling of the mean FER.

    On the real clips ``idx``, in-sample: what the grid can do at all.
    """
    rows = []
    for ceiling in CEILINGS:
        best: tuple | None = None
        for s, scores in table.items():
            sub = [scores[i] for i in idx]
            rates = _false_rates(sub)
            mean = float(np.mean(rates)) if rates else 0.0
            if mean > ceiling:
                continue
            key = (sum(x.detected for x in sub), -mean)
            if best is None or key > best[0]:
                best = (key, s, mean)
        if best is not None:
            rows.append({"max_mean_fer": ceiling, "fire_clips_detected": best[0][0],
                         "mean_fer": best[2], "setting": _describe(best[1], flames, smokes)})
    return rows


def _ablation(table: dict[Setting, list[ClipScore]], chosen: Setting,
              flames: list[QuickBlazeParams], smokes: list[QuickBlazeParams], nr: int,
              ns: int) -> list[dict]:
    """Each addition switched alone from the chosen setting, and all of them off.

    In-sample figures on the real clips (the first ``nr``) and on the ``ns`` synthetic ones.
    """
    def flame_key(p: QuickBlazeParams) -> tuple:
        return (p.flame_color.red_threshold, p.flame_color.intensity_threshold,
                p.flow.growth_threshold)

    def smoke_key(p: QuickBlazeParams) -> tuple:
        return (p.motion.smoke_threshold, p.turbulence.omega_threshold)

    def other_flame(i: int, floor: float) -> int | None:
        return next((j for j, p in enumerate(flames) if flame_key(p) == flame_key(flames[i])
                     and p.motion.flame_min_threshold == floor), None)

    def other_smoke(i: int, dyn: bool) -> int | None:
        return next((j for j, p in enumerate(smokes) if smoke_key(p) == smoke_key(smokes[i])
                     and p.suppression.smoke_dynamics.enabled == dyn), None)

    f, sm = flames[chosen.flame], smokes[chosen.smoke]
    dyn = sm.suppression.smoke_dynamics.enabled
    floor = f.motion.flame_min_threshold
    variants: list[tuple[str, Setting | None]] = [("chosen", chosen)]
    variants.append((f"global-change guard {'off' if chosen.guard else 'on'}",
                     replace(chosen, guard=not chosen.guard)))
    for k, n in sorted({s.persistence for s in table} - {chosen.persistence}):
        label = "persistence off" if (k, n) == (1, 1) else f"persistence {k} of {n}"
        variants.append((label, replace(chosen, persistence=(k, n))))
    j = other_smoke(chosen.smoke, not dyn)
    variants.append((f"smoke dynamics {'off' if dyn else 'on'}",
                     None if j is None else replace(chosen, smoke=j)))
    for other in sorted({p.motion.flame_min_threshold for p in flames} - {floor}):
        i = other_flame(chosen.flame, other)
        variants.append((f"threshold floor {other:g}",
                         None if i is None else replace(chosen, flame=i)))
    i0, j0 = other_flame(chosen.flame, 0.0), other_smoke(chosen.smoke, False)
    variants.append(("all additions off (chapter rule)", None if i0 is None or j0 is None else
                     Setting(i0, j0, False, (1, 1))))
    out = []
    for label, s in variants:
        if s is None or s not in table:
            out.append({"variant": label, "real": None, "synthetic": None})
            continue
        out.append({"variant": label, "real": summarise(table[s][:nr]),
                    "synthetic": summarise(table[s][nr:nr + ns])})
    return out


def _save_table(ctx: RunContext, table: dict[Setting, list[ClipScore]],
                clips: list[LoadedClip], flames: list[QuickBlazeParams],
                smokes: list[QuickBlazeParams]) -> None:
    """Every combination's score on every clip, as ``grid_scores.npz``."""
    from recordings.atomic import atomic_path

    settings = list(table)
    desc = [_describe(s, flames, smokes) for s in settings]
    keys = list(desc[0])

    def grid(attr: str, missing: float) -> np.ndarray:
        return np.array([[missing if getattr(x, attr) is None else getattr(x, attr)
                          for x in table[s]] for s in settings], float)

    with atomic_path(ctx.out_dir / "grid_scores.npz") as tmp:
        np.savez_compressed(
            tmp, clips=np.array([c.name for c in clips]),
            sources=np.array([c.source for c in clips]),
            kinds=np.array([c.kind.value for c in clips]),
            setting_keys=np.array(keys),
            settings=np.array([[float(np.ravel([d[k]])[0]) if k != "persistence" else
                                d[k][0] * 100 + d[k][1] for k in keys] for d in desc]),
            delay_frames=grid("delay_frames", -1), false_frames=grid("false_frames", -1),
            frame_error_rate=grid("frame_error_rate", np.nan))


def _chapter_setting(flames: list[QuickBlazeParams], smokes: list[QuickBlazeParams],
                     config: FireJointCalibrationConfig) -> tuple:
    """The grid point nearest the frozen parameters, suppression off.

    That is what ``testbed fire`` used before this calibration
    (``scenarios/params/quickblaze.yaml``).
    """
    frozen = load_quickblaze_params("default")

    def near(grid: list[QuickBlazeParams], key) -> int:  # noqa: ANN001
        return min(range(len(grid)), key=lambda i: key(grid[i]))

    fi = near(flames, lambda p: (abs(p.flame_color.red_threshold
                                     - frozen.flame_color.red_threshold)
                                 + abs(p.flame_color.intensity_threshold
                                       - frozen.flame_color.intensity_threshold)
                                 + abs(p.flow.growth_threshold - frozen.flow.growth_threshold)
                                 + 100 * abs(p.motion.flame_min_threshold
                                             - frozen.motion.flame_min_threshold)))
    si = near(smokes, lambda p: (abs(p.motion.smoke_threshold - frozen.motion.smoke_threshold)
                                 + abs(p.turbulence.omega_threshold
                                       - frozen.turbulence.omega_threshold)
                                 + 100 * p.suppression.smoke_dynamics.enabled))
    return fi, si, False, (1, 1)


def _describe(s: Setting, flames: list[QuickBlazeParams], smokes: list[QuickBlazeParams]
              ) -> dict:
    f, m = flames[s.flame], smokes[s.smoke]
    return {"red_threshold": f.flame_color.red_threshold,
            "flame_min_threshold": f.motion.flame_min_threshold,
            "intensity_threshold": f.flame_color.intensity_threshold,
            "flow_growth_threshold": f.flow.growth_threshold,
            "smoke_threshold": m.motion.smoke_threshold,
            "omega_threshold": m.turbulence.omega_threshold,
            "smoke_dynamics": m.suppression.smoke_dynamics.enabled, "global_change": s.guard,
            "persistence": list(s.persistence)}


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def _report(m: dict, loo: list[dict], config: FireJointCalibrationConfig) -> str:
    def line(name: str, s: dict | None) -> str:
        if s is None:
            return f"| {name} | - | - | - | - | - |"
        return (f"| {name} | {s['fire_clips_detected']}/{s['fire_clips']} | "
                f"{s['median_delay_frames']} | {_pct(s['mean_distractor_frame_error_rate'])} | "
                f"{_pct(s['max_distractor_frame_error_rate'])} ({s['worst_distractor']}) | "
                f"{', '.join(s['missed']) or '-'} |")

    out = ["## Data: what calibrated and what scored", "",
           f"- Real clips ({len(m['data']['real_clips'])}, labels `{config.labels}`, at most "
           f"{config.max_frames} usable frames each): every one is scored by leave-one-clip-out "
           "with a choice made without it.",
           f"- Synthetic videos ({len(m['data']['synthetic_videos'])}, sets "
           f"{', '.join(str(s) for s in config.synthetic_sets)} at seed "
           f"{m['data']['synthetic_seed']}): calibration only (a tuning seed); the benchmark's "
           "figures come from `fire-benchmark` at seeds never used here.",
           f"- Grid: {m['grid']['flame_settings']} flame x {m['grid']['smoke_settings']} smoke "
           f"settings x guard x persistence = {m['grid']['combinations']} combinations.", "",
           "## Sim and real side by side", "",
           "| parameters, data | fire clips found | median delay [frames] | mean distractor "
           "FER [%] | worst FER [%] | missed |", "|---|---|---|---|---|---|",
           line("frozen parameters (scenarios/params), real, in-sample",
                m["frozen_before"]["real"]),
           line("chosen, real, leave-one-clip-out", m["leave_one_clip_out"]["real"]),
           line("chosen, real, in-sample", m["in_sample"]["real"]),
           line("chosen, synthetic, in-sample", m["in_sample"]["synthetic"]), "",
           f"Goals, leave-one-clip-out: mean distractor FER <= "
           f"{100 * config.max_mean_fer:g} %: {m['leave_one_clip_out']['goals']['mean_fer_met']}; "
           f"none above {100 * config.max_fer:g} %: "
           f"{m['leave_one_clip_out']['goals']['worst_fer_met']}; every fire clip but F01 "
           f"found: {m['leave_one_clip_out']['goals']['all_fire_but_f01_found']}.", "",
           f"Spearman rank correlation of the mean distractor frame error rate, synthetic vs "
           f"real, over the {m['sim_vs_real']['combinations']} combinations: "
           + ", ".join(f"{k} {'-' if v is None else round(v, 3)}"
                       for k, v in m["sim_vs_real"]["spearman_by_set"].items())
           + " (1: the synthetic distractors rank the settings as the real ones do; -: "
           "undefined)." + "".join(
               f" The {k}'s mean FER is {100 * v:.1f} % for every combination: it cannot rank "
               "them." for k, v in m["sim_vs_real"]["constant_fer_sets"].items()), "",
           "## Each addition's effect (in-sample, from the chosen setting)", "",
           "| variant | real: found | real: median delay | real: mean FER [%] | real: worst "
           "FER [%] | synthetic: found | synthetic: median delay | synthetic: mean FER [%] |",
           "|---|---|---|---|---|---|---|---|"]
    for a in m["ablation"]:
        r, y = a["real"], a["synthetic"]
        if r is None or y is None:
            out.append(f"| {a['variant']} | not in the grid | | | | | | |")
            continue
        out.append(f"| {a['variant']} | {r['fire_clips_detected']}/{r['fire_clips']} | "
                   f"{r['median_delay_frames']} | {_pct(r['mean_distractor_frame_error_rate'])} | "
                   f"{_pct(r['max_distractor_frame_error_rate'])} | "
                   f"{y['fire_clips_detected']}/{y['fire_clips']} | {y['median_delay_frames']} | "
                   f"{_pct(y['mean_distractor_frame_error_rate'])} |")
    out += ["", "## What the grid can do on the real clips (in-sample)", "",
           "| mean distractor FER at most [%] | fire clips found | its mean FER [%] | setting |",
           "|---|---|---|---|"]
    out += [f"| {100 * r['max_mean_fer']:.0f} | {r['fire_clips_detected']} | "
            f"{_pct(r['mean_fer'])} | `{r['setting']}` |" for r in m["trade_off"]]
    out += ["",
           f"Chosen on all clips: `{m['chosen_setting']}`", "",
           "## Leave one clip out, per real clip", "",
           "| clip | kind | frames | first alarm | delay | false frames | FER [%] | "
           "frame recall [%] | chosen without it |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in loo:
        c = r["chosen"]
        brief = (f"R_T {c['red_threshold']}, I_T {c['intensity_threshold']}, T_min "
                 f"{c['flame_min_threshold']}, F_T "
                 f"{c['flow_growth_threshold']}, tau {c['smoke_threshold']}, Omega "
                 f"{c['omega_threshold']}, dyn {int(c['smoke_dynamics'])}, guard "
                 f"{int(c['global_change'])}, k/n {c['persistence'][0]}/{c['persistence'][1]}")
        out.append(f"| {r['clip']} | {r['kind']} | {r['frames']} | {r['first_alarm']} | "
                   f"{r['delay_frames']} | {r['false_frames']} | {_pct(r['frame_error_rate'])} | "
                   f"{_pct(r['frame_recall'])} | {brief} |")
    out += ["", "FER: frame error rate, alarm frames / frames that can only be false (a "
            "distractor's frames, a fire clip's frames before its first fire frame). Frame "
            "recall (annotated clips): of the frames whose truth shows fire, those whose alarm "
            "lies on it."]
    return "\n".join(out)


def _plot_ranking(ctx: RunContext, sim: list[float], real: list[float], rank: float | None
                  ) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4))
    ax.scatter(np.array(sim) * 100, np.array(real) * 100, s=6, alpha=0.5)
    ax.set_xlabel("synthetic distractors: mean FER [%]")
    ax.set_ylabel("real distractors: mean FER [%]")
    ax.set_title(f"each grid combination (Spearman {rank if rank is None else round(rank, 2)})",
                 fontsize=9)
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "sim_vs_real.png")
