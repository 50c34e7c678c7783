"""Slow tests run out of sample: every seed they use comes through ``bar_seed``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from scenarios.config import ConfigError
from scenarios.registry import library, load_spec
from tests.scenarios.honest_seeds import bar_seed

SLOW_TESTS = sorted(Path(__file__).parent.glob("*_slow.py"))


def test_bar_seed_refuses_every_tuning_seed_and_passes_the_others():
    specs = library()
    assert any(s.tuning_seeds for s in specs.values())
    for name, spec in specs.items():
        for seed in spec.tuning_seeds:
            with pytest.raises(AssertionError, match=f"uses tuning seed\\(s\\) \\[{seed}\\]"):
                bar_seed(name, seed)
        fresh = max(spec.tuning_seeds, default=0) + 1
        assert bar_seed(name, fresh) == fresh
    # a run over several consecutive world seeds must avoid the tuning seeds with all of them
    assert specs["pursuit-experiment-1"].tuning_seeds == (1001, 1002, 1003, 1004)
    assert bar_seed("pursuit-experiment-1", 1, span=10) == 1
    with pytest.raises(AssertionError, match=r"\[1001, 1002\]"):
        bar_seed("pursuit-experiment-1", 993, span=10)
    assert bar_seed("pursuit-experiment-1", 1005, span=10) == 1005
    with pytest.raises(ValueError, match="span"):
        bar_seed("pursuit-experiment-1", 1, span=0)


def test_tuning_seeds_are_read_and_checked_from_the_scenario_file(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: x\nrunner: rgbd_orbit\n")
    assert load_spec(p).tuning_seeds == ()
    p.write_text("name: x\nrunner: rgbd_orbit\ntuning_seeds: [3, 5]\n")
    assert load_spec(p).tuning_seeds == (3, 5)
    p.write_text("name: x\nrunner: rgbd_orbit\ntuning_seeds: [a]\n")
    with pytest.raises(ConfigError, match="tuning_seeds"):
        load_spec(p)


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Name) and n.func.id == name]


@pytest.mark.parametrize("path", SLOW_TESTS, ids=lambda p: p.name)
def test_every_slow_run_takes_its_seed_from_bar_seed(path):
    """Each ``run_scenario(resolve(X), seed=bar_seed(X, ...))`` names the same scenario twice,
    so the seed is checked against the tuning seeds of the scenario that actually runs."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    runs = _calls(tree, "run_scenario")
    assert runs, f"{path.name}: no run_scenario call"
    for call in runs:
        where = f"{path.name}:{call.lineno}"
        seed = next((k.value for k in call.keywords if k.arg == "seed"), None)
        assert isinstance(seed, ast.Call) and isinstance(seed.func, ast.Name) \
            and seed.func.id == "bar_seed", f"{where}: seed= must be bar_seed(...)"
        spec = call.args[0]
        assert isinstance(spec, ast.Call) and getattr(spec.func, "id", None) == "resolve", where
        assert ast.dump(spec.args[0]) == ast.dump(seed.args[0]), \
            f"{where}: bar_seed checks another scenario than the one run"
