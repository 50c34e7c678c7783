"""The ``testbed`` command line.

``testbed list`` shows the scenarios; ``testbed show NAME`` their resolved configuration;
``testbed run NAME_OR_FILE [--seed N] [--set key.path=value ...] [--out DIR]`` runs one;
``testbed demo`` runs the default scenario; ``testbed sweep NAME_OR_FILE`` runs a sweep of
seeds x overrides x scenarios and ``testbed report SWEEP_DIR`` plots its metrics; ``testbed
results DIR...`` writes each family's results page from finished runs. ``fire``, ``pursue``,
``reconstruct``, ``segment`` and ``count`` run the algorithms on a user's own files; ``rl
train`` trains the PPO baseline of the pursuit environment.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import logging
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from algorithms.errors import TestbedError

__all__ = ["DEMO_SCENARIO", "main"]

#: The scenario ``testbed demo`` runs.
DEMO_SCENARIO = "pursuit-demo"


@contextlib.contextmanager
def _progress() -> Iterator[Callable[[int, int, str], None]]:
    """A progress callback (a tqdm bar per message) whose bars close when the block ends."""
    from tqdm import tqdm

    bar: dict[str, tqdm] = {}

    def progress(done: int, total: int, message: str) -> None:
        b = bar.get(message)
        if b is None:
            for old in bar.values():
                old.close()
            bar.clear()
            b = bar[message] = tqdm(total=total, desc=message, unit="step", file=sys.stderr,
                                    leave=False, dynamic_ncols=True)
        b.n = done
        b.refresh()

    try:
        yield progress
    finally:
        for b in bar.values():
            b.close()


@dataclass(frozen=True)
class _Option:
    """A command-line flag that sets one key of a command's configuration dataclass.

    The flag's value is parsed as YAML, exactly as ``--set KEY=VALUE``, and its default is never
    restated here: the help text reads it from the dataclass when it is shown.
    """

    flag: str
    key: str
    help: str
    const: Any = None  # a switch (no value) that sets ``key`` to ``const``

    @property
    def dest(self) -> str:
        return "opt_" + self.flag.lstrip("-").replace("-", "_")


def _yaml_text(value: Any) -> str:
    """A configuration value as it would be typed after ``--set KEY=``."""
    return yaml.safe_dump(value, default_flow_style=True, width=1000).strip().removesuffix(
        "\n...").removesuffix(" ...")


def _config_class(entry: str) -> type:
    """The configuration class named ``"module:Class"`` (imported on first use)."""
    module, _, name = entry.partition(":")
    return getattr(importlib.import_module(module), name)


class _LazyHelp(str):
    """Help text whose default is read from a configuration class only when help is printed."""

    def __new__(cls, option: _Option, config: str) -> _LazyHelp:
        obj = super().__new__(cls, option.help)
        obj._option, obj._config = option, config  # type: ignore[attr-defined]
        return obj

    def __mod__(self, params: Any) -> str:  # argparse formats help with ``help % params``
        from scenarios.config import describe

        o: _Option = self._option  # type: ignore[attr-defined]
        config = _config_class(self._config)  # type: ignore[attr-defined]
        defaults = {k: d for k, _, d in describe(config)}
        sets = o.key if o.const is None else f"{o.key}={_yaml_text(o.const)}"
        return f"{str(self) % params} (sets {sets}; default: {_yaml_text(defaults[o.key])})"


def _add_config_options(parser: argparse.ArgumentParser, config: str,
                        options: Sequence[_Option] = ()) -> None:
    """Add ``options`` and ``--set KEY.PATH=VALUE`` for the configuration class ``config``.

    ``config`` names the class as ``"module:Class"``, so that building the parser imports
    nothing heavy; the class is imported when the command runs or its help is shown.
    """
    for o in options:
        help_text = _LazyHelp(o, config)
        if o.const is not None:
            parser.add_argument(o.flag, dest=o.dest, action="store_const", const=o.const,
                                help=help_text)
        else:
            parser.add_argument(o.flag, dest=o.dest, metavar=o.key.rsplit(".", 1)[-1].upper(),
                                help=help_text)
    parser.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                        help="set any value of the command's configuration (repeatable; "
                        "--show-config prints them all)")
    parser.add_argument("--show-config", action="store_true",
                        help="print the resolved configuration and exit")
    parser.set_defaults(config_options=tuple(options), config_class=config)


def _command_config(args: argparse.Namespace, base: Any = None) -> Any:
    """The command's configuration: ``base`` (or the defaults), then its flags, then ``--set``."""
    from scenarios.config import ConfigError, apply_overrides, build

    cls = _config_class(args.config_class)
    overrides = []
    for o in args.config_options:
        value = getattr(args, o.dest)
        if value is not None:
            text = json.dumps(o.const) if o.const is not None else value
            overrides.append((o.flag, f"{o.key}={text}"))
    overrides += [("--set", s) for s in args.set or []]
    data: dict[str, Any] = {}
    for flag, item in overrides:
        try:
            data = apply_overrides(data, [item])
        except ConfigError as exc:
            raise ConfigError(f"{flag}: {exc}") from None
    try:
        return build(cls, data, "", base)
    except ConfigError as exc:
        flags = {o.key: o.flag for o in args.config_options}
        text = str(exc).removeprefix(f"{cls.__name__}: ")
        key = text.split(":", 1)[0]
        raise ConfigError(f"{flags[key]}: {text}" if key in flags else text) from None


def _show_config(config: Any) -> int:
    from scenarios.config import to_dict

    print(yaml.safe_dump(to_dict(config), sort_keys=False), end="")
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from scenarios.registry import library
    from scenarios.sweeps import sweep_library

    lib = library()
    sweeps = sweep_library()
    width = max((len(n) for n in [*lib, *sweeps]), default=4)
    print("scenarios (testbed run NAME):")
    for name, spec in lib.items():
        desc = " ".join(spec.description.split())
        print(f"  {name:<{width}}  [{', '.join(spec.tags)}]  {desc[:90]}")
    print("sweeps (testbed sweep NAME):")
    for name, sw in sweeps.items():
        desc = " ".join(sw.description.split())
        print(f"  {name:<{width}}  {desc[:100]}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from scenarios.config import to_dict
    from scenarios.registry import resolve
    from scenarios.runner import resolve_config

    spec = resolve(args.scenario)
    config, seed = resolve_config(spec, args.set or [])
    print(yaml.safe_dump({"scenario": spec.name, "id": spec.id, "seed": seed,
                          "config": to_dict(config)}, sort_keys=False), end="")
    return 0


def _run(name: str, seed: int | None, overrides: Sequence[str], out: str | None,
         force: bool) -> int:
    from scenarios.registry import resolve
    from scenarios.runner import run_scenario

    spec = resolve(name)
    with _progress() as progress:
        folder, outcome = run_scenario(spec, seed=seed, overrides=overrides, out_dir=out,
                                       progress=progress, force=force)
    status = {None: "done", True: "checks passed", False: "CHECKS FAILED"}[outcome.passed]
    print(f"{spec.name}: {status}; report: {folder / 'report.md'}")
    return 0 if outcome.passed is not False else 1


def _cmd_run(args: argparse.Namespace) -> int:
    return _run(args.scenario, args.seed, args.set or [], args.out, args.force)


def _cmd_demo(args: argparse.Namespace) -> int:
    return _run(DEMO_SCENARIO, args.seed, [], args.out, args.force)


def _cmd_pursue(args: argparse.Namespace) -> int:
    from algorithms.types import CameraIntrinsics
    from scenarios.commands.pursue import parse_box, pursue

    config = _command_config(args)
    if args.show_config:
        return _show_config(config)
    intr = None
    if args.intrinsics:
        try:
            v = [float(x) for x in args.intrinsics.split(",")]
        except ValueError:
            v = []
        if len(v) != 4:
            raise TestbedError(f"--intrinsics: expected fx,fy,cx,cy (four numbers), got "
                               f"{args.intrinsics!r}")
        from recordings.video import VideoReader

        try:
            r = VideoReader(args.source)
            w, h = r.width, r.height
            r.close()
        except TestbedError:
            w, h = round(2 * v[2] + 1), round(2 * v[3] + 1)
        intr = CameraIntrinsics(w, h, *v)
    out = args.out or "runs/pursue"
    m = pursue(args.source, config, init=parse_box(args.init) if args.init else None,
               navdata=args.navdata, mavlink=args.mavlink, intrinsics=intr, out_dir=out)
    otb = m.otb
    summary = (f"success AUC {otb['success_auc']:.3f}, precision@20px {otb['precision_20px']:.3f}"
               if otb else f"tracked {100 * m.tracked_fraction:.1f} % of frames")
    print(f"pursue: {m.frames} frames, {summary}; results in {out}")
    return 0


def _cmd_fire(args: argparse.Namespace) -> int:
    from scenarios.commands.fire import FireCommandConfig, run_fire

    base = None
    if args.params:
        from scenarios.runners.fire_benchmark import load_quickblaze_params

        base = FireCommandConfig(params=load_quickblaze_params(args.params))
    config = _command_config(args, base)
    if args.show_config:
        return _show_config(config)
    out = args.out or "runs/fire"
    with _progress() as progress:
        r = run_fire(args.source, config, out_dir=out, progress=progress)
    first = ("no fire detected" if r.first_alarm_frame is None else
             f"first alarm at frame {r.first_alarm_frame} ({r.first_alarm_time_s:.2f} s)")
    fps = "" if r.fps is None else f", {r.fps:.0f} fps"
    print(f"fire: {r.frames} frames, {first}, {r.alarm_frames} alarm frames{fps}; results in "
          f"{out}")
    if r.truncated:
        print(f"testbed: warning: {args.source} is truncated: it ends after frame "
              f"{r.frames - 1} although its header promises more (events.json says "
              "\"truncated\": true)", file=sys.stderr)
    return 0


def _cmd_segment(args: argparse.Namespace) -> int:
    from scenarios.commands.segment import predict_files, train_files

    if args.segment_command == "train":
        config = _command_config(args)
        if args.show_config:
            return _show_config(config)
    train = args.segment_command == "train"
    with _progress() as progress:
        if train:
            r = train_files(args.images, args.masks, args.out, config, force=args.force,
                            skip_bad=args.skip_bad, progress=progress, labels=args.labels)
        else:
            p = predict_files(args.model, args.images, args.out, masks=args.masks,
                              max_side=args.max_side, skip_bad=args.skip_bad,
                              progress=progress)
    if train:
        _warn_skipped(r.skipped, "this line")
        t = r.training
        weak = " (weak labels: fruit drawn from boxes/points)" if r.weak_labels else ""
        print(f"segment train: {r.images} images{_skipped_words(r.skipped)}{weak}, "
              f"{r.histograms} training histograms, C "
              f"{t['svm_c']:g}, CRF weight {t['crf_weight']:g}, {r.train_s:.0f} s; model: "
              f"{r.model}")
    else:
        _warn_skipped(p.skipped, f"{args.out}/summary.json")
        score = p.scores
        extra = (f"; pixel accuracy {100 * score['pixel_accuracy']:.2f} %, hits "
                 f"{100 * score['hit_rate']:.1f} %, false alarms "
                 f"{100 * score['false_alarm_rate']:.3f} %" if score else "")
        print(f"segment predict: {len(p.images)} images{_skipped_words(p.skipped)}, "
              f"{p.median_seconds_per_image:.2f} s each{extra}; results in {args.out}")
    return 0


def _cmd_reconstruct(args: argparse.Namespace) -> int:
    from scenarios.commands.reconstruct import reconstruct_folder

    config = _command_config(args)
    if args.show_config:
        return _show_config(config)
    out = args.out or "runs/reconstruct"
    extra = {} if args.seed is None else {"seed": args.seed}
    with _progress() as progress:
        r = reconstruct_folder(args.folder, out, config, intrinsics=args.intrinsics,
                               depth_scale=args.depth_scale, masks=args.masks,
                               skip_missing=args.skip_missing, progress=progress,
                               groundtruth=args.groundtruth, **extra)
    t = r.trajectory
    err = (f"; ATE {1000 * t['ate_rmse_m']:.1f} mm, RPE {1000 * t['rpe_trans_rmse_m']:.1f} mm "
           "per frame" if t else "")
    fr = "" if r.fruits_found is None else f"; {r.fruits_found} fruit fitted"
    print(f"reconstruct: {r.frames} frames, {r.keyframes} keyframes, mesh {r.triangles} "
          f"triangles{err}{fr}; results in {out}")
    return 0


def _warn_skipped(skipped: Sequence[Any], listed_in: str) -> None:
    """One warning line per image that ``--skip-bad`` left out."""
    for s in skipped:
        print(f"testbed: warning: skipped {s.reason} (listed in {listed_in})", file=sys.stderr)


def _skipped_words(skipped: Sequence[Any]) -> str:
    return f" ({len(skipped)} skipped as unreadable)" if skipped else ""


def _cmd_count(args: argparse.Namespace) -> int:
    from scenarios.commands.count import count_files

    config = _command_config(args)
    if args.show_config:
        return _show_config(config)
    out = args.out or "runs/count"
    with _progress() as progress:
        r = count_files(args.images, out, config, model=args.model, skip_bad=args.skip_bad,
                        progress=progress)
    _warn_skipped(r.skipped, f"{out}/counts.json")
    print(f"count: method {r.method}, {len(r.images)} images{_skipped_words(r.skipped)}, "
          f"{r.total} fruit; counts.csv in {out}")
    return 0


def _cmd_count_train(args: argparse.Namespace) -> int:
    from scenarios.commands.count_train import train_from_labels

    config = _command_config(args)
    if args.show_config:
        return _show_config(config)
    with _progress() as progress:
        r = train_from_labels(args.images, args.labels, args.out, config, force=args.force,
                              skip_bad=args.skip_bad, progress=progress)
    _warn_skipped(r.skipped, f"{args.out}/model.json")
    m = r.meta
    weak = "; pixel labels drawn from boxes/points (weak)" if m["weak_pixel_labels"] else ""
    print(f"count train: methods {', '.join(m['methods'])} on {len(m['images'])} images "
          f"({sum(i['fruit'] for i in m['images'])} fruit, {m['label_format']} labels{weak}) "
          f"in {m['train_s']:.0f} s; model in {args.out}")
    return 0


def _cmd_rl_train(args: argparse.Namespace) -> int:
    from scenarios.commands.rl import train_ppo

    config = _command_config(args)
    if args.show_config:
        return _show_config(config)
    with _progress() as progress:
        r = train_ppo(config, args.out, force=args.force, progress=progress)
    m = r.meta
    last = next((c["episode_reward_mean"] for c in reversed(m["learning_curve"])
                 if c["episode_reward_mean"] is not None), None)
    print(f"rl train: PPO, {m['timesteps']} steps in {m['train_wall_s']:.0f} s"
          + (f", last mean episode reward {last:.1f}" if last is not None else "")
          + f"; policy in {args.out}/policy.npz (fly it: testbed run pursuit-closed-loop-park "
          f"--set flight.pursuer=learned --set flight.policy={args.out}/policy.npz)")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import time

    from tqdm import tqdm

    from scenarios.sweeps import resolve_sweep, run_sweep
    from scenarios.sweeps.report import write_report

    sweep = resolve_sweep(args.sweep)
    bars: list[tqdm] = []  # opened on the first report, after run_sweep's checks
    start = time.perf_counter()

    def progress(done: int, failed: int, skipped: int, total: int, elapsed_s: float) -> None:
        if not bars:
            bars.append(tqdm(desc=f"sweep {sweep.name}", unit="run", file=sys.stderr,
                             dynamic_ncols=True))
        bar = bars[0]
        bar.total = total - skipped
        bar.n = done + failed
        bar.set_postfix_str(f"done {done}, failed {failed}, remaining "
                            f"{total - skipped - done - failed}, skipped {skipped}, elapsed "
                            f"{time.perf_counter() - start:.0f} s", refresh=True)

    try:
        backend = {} if args.backend is None else {"backend": args.backend}
        summary = run_sweep(sweep, args.out, workers=args.workers, address=args.address,
                            progress=progress, force=args.force, **backend)
    finally:
        for bar in bars:
            bar.close()
    line = (f"sweep {sweep.name}: {summary.total} runs ({summary.done} run, {summary.skipped} "
            f"already complete, {summary.failed} failed) in {summary.elapsed_s:.1f} s; results: "
            f"{summary.out_dir / 'results.csv'}")
    if not args.no_report and summary.done + summary.skipped > 0:
        line += f"; report: {write_report(summary.out_dir)}"
    print(line)
    if summary.failed:
        print(f"testbed: {summary.failed} run(s) failed; errors in "
              f"{summary.out_dir / 'errors'}", file=sys.stderr)
    return 0 if summary.ok else 1


def _cmd_report(args: argparse.Namespace) -> int:
    from scenarios.sweeps.report import plot_from_args, read_results, totals_from_args, write_report

    sweep, _ = read_results(args.sweep_dir)
    path = write_report(args.sweep_dir, plot_from_args(args.x, args.metric or [], sweep),
                        totals_from_args(args.total or []))
    print(f"report: {path}")
    return 0


def _cmd_results(args: argparse.Namespace) -> int:
    from scenarios.commands.results import write_results

    summary = write_results(args.runs, args.out)
    for page, runs in summary.pages.items():
        print(f"results: {page} ({len(runs)} run{'s' if len(runs) != 1 else ''})")
    return 0


_FORCE_HELP = ("replace an earlier output of this command made with another configuration "
               "(never a folder holding other files)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and documentation)."""
    p = argparse.ArgumentParser(prog="testbed", description="Simulation-first testbed for "
                                "vision-based monitoring.")
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("list", help="list the scenarios")
    s.set_defaults(func=_cmd_list)
    s = sub.add_parser("show", help="print a scenario's resolved configuration")
    s.add_argument("scenario", help="scenario name or YAML file")
    s.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    s.set_defaults(func=_cmd_show)
    s = sub.add_parser("run", help="run a scenario into a folder")
    s.add_argument("scenario", help="scenario name or YAML file")
    s.add_argument("--seed", type=int, help="seed (default: the scenario's)")
    s.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a configuration value (repeatable)")
    s.add_argument("--out", help="run folder (default runs/NAME/seed-N): absent, empty or an "
                   "earlier run of the same configuration")
    s.add_argument("--force", action="store_true", help=_FORCE_HELP)
    s.set_defaults(func=_cmd_run)
    s = sub.add_parser("pursue", help="track a person in a video or OTB sequence (and localise "
                       "it with odometry)")
    s.add_argument("source", help="video file, OTB folder (img/ + groundtruth_rect.txt) or "
                   "image folder")
    s.add_argument("--init", help="initial box x,y,w,h (default: the first ground-truth box)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--navdata", help="navdata CSV (testbed format)")
    g.add_argument("--mavlink", help="MAVLink .tlog")
    s.add_argument("--intrinsics", help="fx,fy,cx,cy (default: camera.txt beside the video)")
    _add_config_options(s, "scenarios.commands.pursue:PursueConfig", [
        _Option("--navdata-offset", "navdata_offset_s", "seconds added to navdata time stamps"),
        _Option("--fps", "folder_fps", "frame rate of image folders"),
        _Option("--tracker", "tracker_name", "camshift (the chapter's, default), mil, csrt, "
                "kcf, medianflow, mosse, tld or boosting (OpenCV's; most need the trackers "
                "extra)"),
        _Option("--no-opencv", "compare_opencv", "skip the other trackers", const=False),
        _Option("--ekf-params", "ekf_params", "parameter file of the filters")])
    s.add_argument("--out", help="output folder (default runs/pursue)")
    s.set_defaults(func=_cmd_pursue)
    s = sub.add_parser("fire", help="QuickBlaze fire detection on a video file or camera URL")
    s.add_argument("source", help="video file or camera URL")
    s.add_argument("--params", help="QuickBlaze parameter YAML (default: the calibrated "
                   "scenarios/params/quickblaze.yaml)")
    _add_config_options(s, "scenarios.commands.fire:FireCommandConfig", [
        _Option("--detector", "detector", "quickblaze, flame or smoke"),
        _Option("--no-video", "write_video", "skip the annotated video", const=False)])
    s.add_argument("--out", help="output folder (default runs/fire)")
    s.set_defaults(func=_cmd_fire)
    s = sub.add_parser("reconstruct", help="RGB-D odometry, TSDF fusion and fruit ellipsoid "
                       "fits on a TUM RGB-D or Redwood folder (chapter 6)")
    s.add_argument("folder", help="TUM RGB-D folder (rgb.txt, depth.txt, rgb/, depth/) or "
                   "Redwood / Open3D folder (image/ or color/, depth/)")
    s.add_argument("--groundtruth", help="Redwood folders: a .log trajectory to score against")
    s.add_argument("--intrinsics", help="fx,fy,cx,cy (default: the folder's intrinsics.txt)")
    s.add_argument("--depth-scale", type=float, help="depth PNG units per metre (default: "
                   "5000 for TUM, 1000 for Redwood)")
    s.add_argument("--masks", help="folder of fruit masks named after the colour images")
    s.add_argument("--skip-missing", action="store_true",
                   help="drop frames whose listed image files are absent (default: error)")
    s.add_argument("--seed", type=int, help="seed of the clustering and MSAC")
    _add_config_options(s, "scenarios.commands.reconstruct:ReconstructConfig", [
        _Option("--fruits", "fruits", "number of fruits (null: chosen by BIC)"),
        _Option("--engine", "tracking.engine", "odometry: dvo or open3d (Open3D's RGB-D "
                "odometry, the baseline)"),
        _Option("--residuals", "tracking.dvo.residuals", "DVO's terms: intensity_depth "
                "(default), intensity_depth_plane, intensity_plane, depth_plane, intensity"),
        _Option("--loop-closure", "tracking.keyframes.loop_closure_candidates",
                "older keyframes tried per new keyframe for a loop (0: off)"),
        _Option("--voxel", "fusion.voxel_size_m", "TSDF voxel size in metres"),
        _Option("--multi-resolution", "multi_resolution", "grids of 1, 2, 4 x the voxel by "
                "depth band from 1 m, fruit masks at the finest", const={}),
        _Option("--depth-max", "fusion.depth_max_m", "ignore depth beyond this many metres"),
        _Option("--weighting", "fusion.weighting", "TSDF update: constant (Open3D's) or "
                "dissertation (Eqs. 6.12-6.16)")])
    s.add_argument("--out", help="output folder (default runs/reconstruct)")
    s.set_defaults(func=_cmd_reconstruct)
    s = sub.add_parser("count", help="count mango fruit in images, methods A-D (chapter 5)")
    s.add_argument("images", nargs="+", help="image files or folders")
    s.add_argument("--model", help="model folder (default: trained on the synthetic "
                   "calibration set on first use, then cached)")
    _add_config_options(s, "scenarios.commands.count:CountCommandConfig", [
        _Option("--method", "method", "A, B, C or D (required)"),
        _Option("--scale", "scale", "image width / 4752 (null: from each image's width)")])
    s.add_argument("--out", help="output folder (default runs/count)")
    s.add_argument("--skip-bad", action="store_true", help="leave out (and list) images that "
                   "cannot be read, instead of stopping")
    s.set_defaults(func=_cmd_count)
    s = sub.add_parser("count-train", help="train counting models A-D on labelled images "
                       "(also spelt: testbed count train)")
    s.add_argument("--images", required=True, help="folder of images")
    s.add_argument("--labels", required=True, help="label file (COCO/VIA JSON, VIA CSV, points "
                   "CSV) or folder of per-image files matched by stem (YOLO .txt, VOC .xml, "
                   "ACFR circle/box CSV, points CSV, polygon JSON, masks)")
    s.add_argument("--out", required=True, help="model folder to write: absent, or an earlier "
                   "count-train folder replaced with --force")
    s.add_argument("--force", action="store_true", help="replace an earlier model at --out")
    s.add_argument("--skip-bad", action="store_true", help="leave out (and list) images or "
                   "label files that cannot be read, instead of stopping")
    _add_config_options(s, "scenarios.commands.count_train:CountTrainConfig", [
        _Option("--method", "method", "all, A, B, C or D (D trains C too)"),
        _Option("--format", "label_format", "label format (auto: told apart by the files)"),
        _Option("--scale", "scale", "image width / 4752 (null: from the labelled fruit sizes)"),
        _Option("--fruit-size", "fruit_size_px", "median fruit length in pixels, for point "
                "labels"),
        _Option("--allow-unlabelled", "allow_unlabelled", "an image without a label file has "
                "no fruit", const=True),
        _Option("--no-calibrate", "calibrate", "keep the chapter's thresholds", const=False),
        _Option("--seed", "seed", "seed of the pixel sampling, dictionary and SVM")])
    s.set_defaults(func=_cmd_count_train)
    s = sub.add_parser("segment", help="dense fruit segmentation on image files (chapter 4)")
    seg = s.add_subparsers(dest="segment_command", required=True)
    t = seg.add_parser("train", help="train a model on an image + mask folder")
    t.add_argument("--images", required=True, help="folder of images")
    g = t.add_mutually_exclusive_group(required=True)
    g.add_argument("--masks", help="folder of masks (matched by file stem) or a VIA annotation "
                   "JSON/CSV")
    g.add_argument("--labels", help="fruit labels instead of masks (YOLO, VIA, COCO, VOC, ACFR, "
                   "points, polygons; see testbed count train): boxes and points are weak "
                   "labels")
    t.add_argument("--out", required=True, help="model file to write (.npz): absent, or an "
                   "earlier model replaced with --force")
    t.add_argument("--force", action="store_true", help="replace an earlier model at --out")
    t.add_argument("--skip-bad", action="store_true", help="leave out (and list) images that "
                   "cannot be read, instead of stopping")
    _add_config_options(t, "scenarios.commands.segment:SegmentTrainConfig", [
        _Option("--seed", "seed", "seed of the dictionary and the SVM's sampling"),
        _Option("--neighbours", "segmentation.neighbours", "N: superpixels within N hops join "
                "each histogram (4.3's best: 2)"),
        _Option("--superpixels", "segmentation.superpixels.method", "quickshift or slic"),
        _Option("--no-crf", "segmentation.use_crf", "no CRF post-processing", const=False),
        _Option("--max-side", "max_side", "downscale images whose longer side exceeds this"),
        _Option("--format", "label_format", "format of --labels (auto: told apart by the "
                "files)"),
        _Option("--fruit-size", "fruit_size_px", "fruit length in pixels, for point labels")])
    t.set_defaults(func=_cmd_segment)
    t = seg.add_parser("predict", help="segment images with a trained model")
    t.add_argument("model", help="model file written by segment train")
    t.add_argument("images", nargs="+", help="image files or folders")
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--masks", help="truth masks (folder or VIA JSON) to score against")
    t.add_argument("--max-side", type=int, help="downscale images whose longer side exceeds "
                   "this (default: as the model's training images were)")
    t.add_argument("--skip-bad", action="store_true", help="leave out (and list) images that "
                   "cannot be read, instead of stopping")
    t.set_defaults(func=_cmd_segment)
    s = sub.add_parser("rl", help="learning baselines for testbed/Pursuit-v0 (the rl extra)")
    rl = s.add_subparsers(dest="rl_command", required=True)
    t = rl.add_parser("train", help="train PPO on the box-sensor observation in the "
                      "closed-loop scenarios' worlds; writes a policy for flight.pursuer=learned")
    t.add_argument("--out", required=True, help="model folder to write: absent, empty, or an "
                   "earlier rl-train folder (one of another configuration only with --force)")
    t.add_argument("--force", action="store_true", help="replace an earlier model of another "
                   "configuration at --out")
    _add_config_options(t, "scenarios.commands.rl:PpoConfig", [
        _Option("--timesteps", "timesteps", "environment steps in all"),
        _Option("--seed", "seed", "PPO's and the training environments' seed"),
        _Option("--n-envs", "n_envs", "environments stepped together"),
        _Option("--subprocess", "subprocess", "one process per environment", const=True)])
    t.set_defaults(func=_cmd_rl_train)
    s = sub.add_parser("sweep", help="run a sweep: scenarios x overrides x seeds")
    s.add_argument("sweep", help="sweep name (testbed list) or sweep YAML file")
    s.add_argument("--backend", help="local (a process pool, the default) or ray")
    s.add_argument("--workers", type=int, help="worker processes / local Ray CPUs (default: "
                   "every core)")
    s.add_argument("--address", help="Ray cluster address with --backend ray: HOST:6379 (the "
                   "GCS address `ray start --head` prints) or ray://HOST:10001 (needs "
                   "ray[client]); default: a local instance, or RAY_ADDRESS")
    s.add_argument("--out", help="sweep folder (default runs/sweeps/NAME); an existing one of "
                   "the same sweep is resumed")
    s.add_argument("--force", action="store_true", help="replace the folder of another sweep "
                   "(never a folder holding other files)")
    s.add_argument("--no-report", action="store_true", help="skip writing report/")
    s.set_defaults(func=_cmd_sweep)
    s = sub.add_parser("report", help="plot a sweep's metrics against a swept parameter")
    s.add_argument("sweep_dir", help="folder written by testbed sweep")
    s.add_argument("--x", help="swept parameter for the x axis (default: the first swept)")
    s.add_argument("--metric", action="append", help="metric column (repeatable; default: "
                   "the sweep file's report section)")
    s.add_argument("--total", action="append", metavar="NUMERATOR/DENOMINATOR",
                   help="pooled ratio of two metric columns summed over the seeds, e.g. "
                   "hits/fruits (repeatable; default: the sweep file's totals)")
    s.set_defaults(func=_cmd_report)
    s = sub.add_parser("results", help="write each family's results page from finished runs "
                       "and sweeps")
    s.add_argument("runs", nargs="+", help="run or sweep folders, or folders holding them")
    s.add_argument("--out", default="docs/results", help="folder of the pages (default "
                   "docs/results; only the pages of the families found are replaced)")
    s.set_defaults(func=_cmd_results)
    s = sub.add_parser("demo", help=f"run the default scenario ({DEMO_SCENARIO})")
    s.add_argument("--seed", type=int)
    s.add_argument("--out", help="run folder (default runs/pursuit-demo/seed-N)")
    s.add_argument("--force", action="store_true", help=_FORCE_HELP)
    s.set_defaults(func=_cmd_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``testbed`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:2] == ["count", "train"]:  # the sub-command of count, spelt as the issue asks
        argv = ["count-train", *argv[2:]]
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except TestbedError as exc:
        print(f"testbed: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("testbed: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
