"""Sweeps: expansion, local pool and Ray with equal results, resume, failures, the report."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats

from scenarios.cli import main
from scenarios.config import ConfigError
from scenarios.registry import resolve
from scenarios.runner import run_scenario
from scenarios.sweeps import PlotSpec, expand, load_sweep, run_sweep, sweep_library
from scenarios.sweeps.report import write_report

#: a short flight keeps each run well under a second
SHORT = {"plot": False, "flight.duration_s": 2.0}
#: the swept keys: odometry noise (Experiment I's axis) and the box sensor's noise
NOISE = "flight.world.navdata.odometry_noise_level"
BOX = "flight.world.box.box_noise_lambda"


def _sweep_file(tmp_path: Path, name: str = "small", **extra) -> Path:
    data = {"name": name, "scenarios": ["pursuit-localization"], "seeds": {"start": 1,
            "count": 2}, "set": dict(SHORT), "grid": {NOISE: [0.0, 0.5]},
            "report": [{"x": NOISE,
                        "metrics": ["rmse_m.joint", "rmse_m.no_filter"]}]}
    data.update(extra)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_expansion_order_overrides_and_folders(tmp_path):
    sweep = load_sweep(_sweep_file(tmp_path, cases=[{"flight.world.scene": "park"},
                                                    {"flight.world.scene": "room"}]))
    tasks = expand(sweep)
    assert len(tasks) == 2 * 2 * 2
    assert [t.index for t in tasks] == list(range(8))
    t = tasks[3]  # park, noise 0.5, seed 2
    assert (t.seed, t.params) == (2, {"flight.world.scene": "park", NOISE: 0.5})
    assert t.overrides == ("plot=false", "flight.duration_s=2.0", 'flight.world.scene="park"',
                           f"{NOISE}=0.5")
    assert t.folder == f"runs/pursuit-localization/flight.world.scene=park,{NOISE}=0.5/seed-2"
    assert len({t.folder for t in tasks}) == 8
    assert sweep.swept_keys() == ["flight.world.scene", NOISE]


def test_sweep_file_errors_name_the_key_before_anything_runs(tmp_path):
    with pytest.raises(ConfigError, match=rf"grid.{NOISE}: expected a non-empty"):
        load_sweep(_sweep_file(tmp_path, grid={NOISE: []}))
    with pytest.raises(ConfigError, match=r"bogus: unknown key"):
        load_sweep(_sweep_file(tmp_path, bogus=1))
    with pytest.raises(ConfigError, match=r"labels: expected 2 labels"):
        load_sweep(_sweep_file(tmp_path, report=[{"x": "seed", "metrics": ["a", "b"],
                                                   "labels": ["a"]}]))
    with pytest.raises(ConfigError, match="no such sweep file"):
        load_sweep(tmp_path / "missing.yaml")
    for seeds, words in [({"start": 1, "count": -1}, "seeds: count: expected an integer >= 1, "
                          "got -1"), ({"start": -2}, "seeds: start: expected an integer >= 0"),
                         ([1, "x"], r"seeds\[1\]: expected an integer, got 'x'"),
                         (5, r"seeds: expected SeedRange \| list\[int\], got 5")]:
        with pytest.raises(ConfigError, match=words):
            load_sweep(_sweep_file(tmp_path, seeds=seeds))
    bad = load_sweep(_sweep_file(tmp_path, grid={"flight.world.sceen": ["park"]}))
    with pytest.raises(ConfigError, match=r"pursuit-localization.*flight.world.sceen: unknown key"):
        expand(bad)
    bad = load_sweep(_sweep_file(tmp_path, scenarios=["no-such-scenario"]))
    with pytest.raises(ConfigError, match="scenarios: no scenario named 'no-such-scenario'"):
        expand(bad)
    out = tmp_path / "never"
    with pytest.raises(ConfigError, match="flight.world.sceen"):
        run_sweep(load_sweep(_sweep_file(tmp_path, grid={"flight.world.sceen": ["x"]})), out)
    assert not out.exists()
    with pytest.raises(ConfigError, match="--backend"):
        run_sweep(load_sweep(_sweep_file(tmp_path)), out, backend="slurm")


def test_shipped_sweeps_expand():
    lib = sweep_library()
    exp1 = lib["experiment-1"]
    tasks = expand(exp1)
    assert len(tasks) == 12 * 10
    assert {t.params[NOISE] for t in tasks} == {round(0.1 * k, 1)
                                                                 for k in range(12)}
    assert exp1.report[0].metrics == ["rmse_m.joint", "rmse_m.sensor_correction",
                                      "rmse_m.no_filter"]
    for sweep in lib.values():
        assert expand(sweep)


def test_local_sweep_equals_single_runs_resumes_and_records_a_failing_run(tmp_path):
    sweep = load_sweep(_sweep_file(tmp_path, cases=[{}, {"ekf_params": "/nonexistent.yaml"}]))
    out = tmp_path / "sweep"
    seen = []
    s = run_sweep(sweep, out, workers=2, progress=lambda *a: seen.append(a))
    assert (s.total, s.done, s.skipped, s.failed) == (8, 4, 0, 4) and not s.ok
    assert seen[-1][:4] == (4, 4, 0, 8)
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["failed"] * 4
    assert all("no such EKF parameter file" in r["error"] for r in rows[4:])
    assert all(r["rmse_m.joint"] == "" for r in rows[4:])
    errors = sorted((out / "errors").iterdir())
    assert len(errors) == 4 and "Traceback" in errors[0].read_text()
    # a sweep run is the same as `testbed run` with the same seed and overrides
    task = expand(sweep)[2]
    single, _ = run_scenario(resolve("pursuit-localization"), seed=task.seed,
                             overrides=list(task.overrides), out_dir=tmp_path / "single")
    assert (single / "metrics.json").read_bytes() == (out / task.folder /
                                                      "metrics.json").read_bytes()
    m = json.loads((single / "metrics.json").read_text())
    assert float(rows[2]["rmse_m.joint"]) == m["rmse_m"]["joint"]
    # resume: complete runs are skipped, failed ones are tried again
    table = (out / "results.csv").read_bytes()
    s = run_sweep(sweep, out, workers=2)
    assert (s.done, s.skipped, s.failed) == (0, 4, 4)
    assert (out / "results.csv").read_bytes() == table
    # a deleted run, and one from another scenario version of the inputs, are redone
    import shutil

    shutil.rmtree(out / rows[1]["run"])
    cfg = out / rows[3]["run"] / "config.yaml"
    data = yaml.safe_load(cfg.read_text())
    data["overrides"] = ["plot=true"]
    cfg.write_text(yaml.safe_dump(data))
    s = run_sweep(sweep, out, workers=1)
    assert (s.done, s.skipped, s.failed) == (2, 2, 4)
    assert (out / "results.csv").read_bytes() == table
    info = json.loads((out / "sweep.json").read_text())
    assert info["done"] == 2 and info["skipped"] == 2 and info["backend"] == "local"


def test_ray_backend_gives_the_local_results(tmp_path):
    sweep = load_sweep(_sweep_file(tmp_path))
    local = run_sweep(sweep, tmp_path / "local", workers=2)
    ray = run_sweep(sweep, tmp_path / "ray", backend="ray", workers=2)
    assert local.ok and ray.ok and ray.done == 4
    a, b = (tmp_path / "local"), (tmp_path / "ray")
    assert (a / "results.csv").read_bytes() == (b / "results.csv").read_bytes()
    for t in expand(sweep):
        for f in ("metrics.json", "config.yaml"):  # report.md holds wall times
            assert (a / t.folder / f).read_bytes() == (b / t.folder / f).read_bytes()
        assert (b / t.folder / "timing.json").is_file()
    assert json.loads((b / "sweep.json").read_text())["backend"] == "ray"


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(c) for c in text]
    return out


def _workers(pid: int) -> list[int]:
    found = []
    for c in _children(pid):
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            found.append(c)
    return found


def _start(sweep_file: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "scenarios.cli", "sweep", str(sweep_file),
                             "--out", str(out), "--workers", "2", "--no-report"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_ok_rows(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 120) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if (out / "results.csv").is_file() and sum(
                r["status"] == "ok" for r in _rows(out)) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("sweep made no progress")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_killed_worker_is_retried_and_killed_sweep_resumes(tmp_path):
    p = _sweep_file(tmp_path, seeds={"start": 1, "count": 3},
                    set={"plot": False, "flight.duration_s": 8.0})
    ref = tmp_path / "ref"
    proc = _start(p, ref)
    _wait_ok_rows(ref, 1, proc)
    victims = _workers(proc.pid)
    assert victims, "no worker process found"
    os.kill(victims[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "worker process died" in err
    rows = _rows(ref)
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    # kill the whole sweep (driver and workers) part-way, then start it again
    out = tmp_path / "resumed"
    proc = _start(p, out)
    _wait_ok_rows(out, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    done_before = sum(r["status"] == "ok" for r in _rows(out))
    assert 2 <= done_before < 6
    s = run_sweep(load_sweep(p), out, workers=2)
    assert s.ok and s.skipped >= done_before and s.done == 6 - s.skipped
    assert (out / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()
    assert not list((out / "runs").rglob(".*.part"))


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_workers_end_when_the_sweep_is_killed(tmp_path):
    """kill -9 of the sweep alone (not its process group): its pool workers end too, instead
    of finishing the queued runs and idling; the folder is free for the next sweep."""
    p = _sweep_file(tmp_path, seeds={"start": 1, "count": 4},
                    set={"plot": False, "flight.duration_s": 8.0})
    out = tmp_path / "s"
    proc = _start(p, out)
    _wait_ok_rows(out, 1, proc)
    workers = _workers(proc.pid)
    assert workers, "no worker process found"
    proc.kill()
    proc.wait(timeout=30)
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "pool workers outlived their sweep"
    assert time.monotonic() - t0 < 10
    s = run_sweep(load_sweep(p), out, workers=2)
    assert s.ok


def test_report_intervals_groups_and_cli(tmp_path, capsys):
    p = _sweep_file(tmp_path, seeds={"start": 1, "count": 3},
                    cases=[{BOX: 0.1}, {BOX: 0.3}])
    out = tmp_path / "sweep"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 0
    line = capsys.readouterr().out
    assert "12 runs (12 run, 0 already complete, 0 failed)" in line and "report:" in line
    rows = _rows(out)
    summary = list(csv.DictReader((out / "report" / "summary.csv").open()))
    assert len(summary) == 2 * 2 * 2  # groups x metrics x noise levels
    pick = [r for r in summary if r["metric"] == "rmse_m.joint" and r["x"] == "0.5"
            and f"{BOX}=0.3" in r["group"]][0]
    vals = np.array([float(r["rmse_m.joint"]) for r in rows
                     if r[NOISE] == "0.5" and r[BOX] == "0.3"])
    assert len(vals) == 3 and int(pick["n"]) == 3
    half = stats.t.ppf(0.975, 2) * vals.std(ddof=1) / math.sqrt(3)
    assert float(pick["mean"]) == pytest.approx(vals.mean(), rel=1e-12)
    assert float(pick["ci_high"]) - float(pick["mean"]) == pytest.approx(half, rel=1e-9)
    assert (out / "report" / f"plot-1-{NOISE.replace('.', '_')}.png").stat().st_size > 1000
    assert "95 % interval" in (out / "report" / "report.md").read_text()
    # an ad-hoc plot from the command line, and clear errors
    assert main(["report", str(out), "--x", BOX, "--metric",
                 "rmse_m.sensor_correction"]) == 0
    assert "report:" in capsys.readouterr().out
    summary = list(csv.DictReader((out / "report" / "summary.csv").open()))
    assert {r["x"] for r in summary} == {"0.1", "0.3"}
    assert main(["report", str(out), "--metric", "rmse_m.nope"]) == 2
    assert "rmse_m.nope" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="x: 'flight.world.scene' is not a column"):
        write_report(out, [PlotSpec(x="flight.world.scene", metrics=["rmse_m.joint"])])


def _write_sweep_folder(folder: Path, runs: list[dict], **spec) -> None:
    folder.mkdir()
    data = {"name": "pooled", "scenarios": ["field-mature-rows"], "seeds": [1, 2, 3]}
    data.update(spec)
    (folder / "sweep.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    keys = ["run", "scenario", "seed", "status", "error", "overrides", "case", "hits", "fruits",
            "rate"]
    with (folder / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, keys, extrasaction="ignore")
        w.writeheader()
        for i, r in enumerate(runs):
            w.writerow({"run": f"r{i}", "scenario": "field-mature-rows", "error": "",
                        "overrides": "", **r})


def test_report_totals_pool_counts_over_seeds(tmp_path, capsys):
    """Sums over the seeds per group, Wilson's interval for counts, failed runs left out."""
    runs = [{"seed": 1, "status": "ok", "case": "a", "hits": 27, "fruits": 28, "rate": 0.5},
            {"seed": 2, "status": "ok", "case": "a", "hits": 26, "fruits": 29, "rate": 0.25},
            {"seed": 3, "status": "failed", "case": "a", "hits": "", "fruits": "", "rate": ""},
            {"seed": 1, "status": "ok", "case": "b", "hits": 20, "fruits": 22, "rate": 1.5},
            {"seed": 2, "status": "ok", "case": "b", "hits": 22, "fruits": 22, "rate": 2.5}]
    folder = tmp_path / "sweep"
    _write_sweep_folder(folder, runs, cases=[{"case": "a"}, {"case": "b"}], totals=[
        {"numerator": "hits", "denominator": "fruits", "label": "hit rate"},
        {"numerator": "rate", "denominator": "fruits"}])
    md = write_report(folder).read_text()
    totals = list(csv.DictReader((folder / "report" / "totals.csv").open()))
    assert [(t["group"], t["label"]) for t in totals] == [
        ("field-mature-rows, case=a", "hit rate"), ("field-mature-rows, case=b", "hit rate"),
        ("field-mature-rows, case=a", "rate / fruits"), ("field-mature-rows, case=b",
                                                         "rate / fruits")]
    a, b = totals[0], totals[1]
    assert (int(a["runs"]), int(a["missing"])) == (2, 1)
    assert float(a["sum_numerator"]) == 53 and float(a["sum_denominator"]) == 57
    assert float(a["ratio"]) == pytest.approx(53 / 57, rel=1e-12)
    # Wilson: (p + z^2/2n) / (1 + z^2/n) +- z / (1 + z^2/n) sqrt(p (1 - p) / n + z^2 / 4n^2)
    z, n, p = stats.norm.ppf(0.975), 57, 53 / 57
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert float(a["ci_low"]) == pytest.approx(centre - half, rel=1e-9)
    assert float(a["ci_high"]) == pytest.approx(centre + half, rel=1e-9)
    assert float(b["ratio"]) == pytest.approx(42 / 44) and float(b["ci_high"]) < 1.0
    # not whole counts: the ratio without an interval
    assert float(totals[3]["ratio"]) == pytest.approx(4.0 / 44) and totals[3]["ci_low"] == ""
    assert "## Totals over seeds" in md and "| 53 / 57 | 0.9298 |" in md
    # a metric that is not in the table is named
    _write_sweep_folder(tmp_path / "bad", runs, totals=[{"numerator": "hitz",
                                                         "denominator": "fruits"}])
    with pytest.raises(ConfigError, match="hitz"):
        write_report(tmp_path / "bad")
    # from the command line, instead of the file's totals
    assert main(["report", str(folder), "--total", "hits/fruits"]) == 0
    totals = list(csv.DictReader((folder / "report" / "totals.csv").open()))
    assert [t["label"] for t in totals] == ["hits / fruits"] * 2
    assert float(totals[0]["ratio"]) == pytest.approx(53 / 57, rel=1e-12)
    assert main(["report", str(folder), "--total", "hits"]) == 2
    assert "expected NUMERATOR/DENOMINATOR" in capsys.readouterr().err
    # a report without totals leaves no stale totals.csv behind
    (folder / "sweep.yaml").write_text(yaml.safe_dump({"name": "pooled", "scenarios": [
        "field-mature-rows"], "seeds": [1, 2, 3], "cases": [{"case": "a"}, {"case": "b"}]}))
    assert "Totals" not in write_report(folder, [PlotSpec(x="seed", metrics=["hits"])]).read_text()
    assert not (folder / "report" / "totals.csv").exists()


def test_list_shows_sweeps(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    assert "sweeps (testbed sweep NAME):" in text and "experiment-1" in text
    assert "pursuit-localization" in text


def test_experiment1_sweep_reproduces_the_experiment1_runner(tmp_path):
    """The sweep form of Experiment I gives the runner's per-level means and intervals."""
    levels, flight = [0.0, 0.6], {"flight.duration_s": 3.0}
    p = _sweep_file(tmp_path, set={"plot": False, **flight},
                    grid={NOISE: levels})
    out = tmp_path / "sweep"
    assert run_sweep(load_sweep(p), out, workers=2).ok
    write_report(out, [load_sweep(sweep_library()["experiment-1"].source).report[0]])
    summary = list(csv.DictReader((out / "report" / "summary.csv").open()))
    folder, _ = run_scenario(resolve("pursuit-experiment-1"), seed=1, out_dir=tmp_path / "e1",
                             overrides=[f"noise_levels={levels}", "seeds=2",
                                        "flight.duration_s=3.0"])
    ref = json.loads((folder / "metrics.json").read_text())["rmse_by_noise"]
    for r in summary:
        want = ref[f"{float(r['x']):.2f}"][r["metric"].removeprefix("rmse_m.")]
        assert float(r["mean"]) == pytest.approx(want["mean_m"], rel=1e-12)
        assert float(r["ci_high"]) - float(r["mean"]) == pytest.approx(
            want["ci95_half_width_m"], rel=1e-9)
