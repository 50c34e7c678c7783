"""The output-folder rule of every command (scenarios.outputs): nothing a user owns is lost."""

import json
import os
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from scenarios.cli import main
from scenarios.outputs import MARKER, OutputFolderError, claim_output, output_folder, read_marker
from tests.algorithms.fire.test_quickblaze import flame_frames
from tests.scenarios.test_fire_command import write as write_video

#: a run of a fraction of a second (whose checks pass)
ORBIT = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "orbit.frames=5"]


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes (what must not change)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _cli(argv, capsys) -> tuple[int, str]:
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


# --- the rule itself ----------------------------------------------------------------------------


def test_absent_and_empty_folders_are_written_with_the_marker_and_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        with output_folder(tmp_path / "new", "fire") as tmp:
            (tmp / "a.txt").write_text("a")
        (tmp_path / "empty").mkdir()
        with output_folder(tmp_path / "empty", "fire") as tmp:
            (tmp / "b.txt").write_text("b")
    finally:
        os.umask(old)
    assert read_marker(tmp_path / "new") == {"command": "fire", "identity": None}
    assert (tmp_path / "new" / "a.txt").read_text() == "a"
    assert (tmp_path / "empty" / "b.txt").read_text() == "b"
    assert stat.S_IMODE((tmp_path / "new").stat().st_mode) == 0o755  # not mkdtemp's 0700
    assert stat.S_IMODE((tmp_path / "new" / MARKER).stat().st_mode) == 0o644  # not 0600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "new"]  # no lock, no .part


def test_folders_of_others_are_refused_and_left_as_they_were(tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "a.avi").write_bytes(b"precious")
    with pytest.raises(OutputFolderError, match=f"holds files that testbed fire did not write "
                       f"\\(no {MARKER}\\)"):
        with output_folder(user, "fire"):
            pytest.fail("the block must not run")
    assert _tree(user) == {"a.avi": b"precious"}
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    with pytest.raises(OutputFolderError, match="is a file; expected a folder"):
        with output_folder(a_file, "run"):
            pass
    with pytest.raises(OutputFolderError, match="notes.txt is a file, not a folder"):
        with output_folder(a_file / "sub", "run"):
            pass
    assert a_file.read_text() == "mine"
    with output_folder(tmp_path / "fire-out", "fire") as tmp:
        (tmp / "events.json").write_text("{}")
    with pytest.raises(OutputFolderError, match="holds the output of testbed fire, not of "
                       "testbed count"):
        with output_folder(tmp_path / "fire-out", "count", force=True):
            pass
    # force never replaces a folder holding other files
    with pytest.raises(OutputFolderError, match="did not write"):
        with output_folder(user, "fire", force=True):
            pass
    assert _tree(user) == {"a.avi": b"precious"}


def test_an_output_holding_an_input_is_refused(tmp_path):
    with output_folder(tmp_path / "out", "fire") as tmp:
        (tmp / "events.json").write_text("{}")
    video = tmp_path / "out" / "clip.avi"
    video.write_bytes(b"input")
    with pytest.raises(OutputFolderError, match="holds the input"):
        with output_folder(tmp_path / "out", "fire", inputs=[video, None, "rtsp://cam/1"]):
            pass
    assert video.read_bytes() == b"input"


def test_earlier_outputs_are_replaced_whole_and_only_when_the_new_one_is_complete(tmp_path):
    out = tmp_path / "out"
    with output_folder(out, "reconstruct") as tmp:
        (tmp / "fits.json").write_text("old fits")
        (tmp / "mesh.ply").write_text("old mesh")
    with pytest.raises(RuntimeError, match="boom"):
        with output_folder(out, "reconstruct") as tmp:
            (tmp / "mesh.ply").write_text("half a mesh")
            raise RuntimeError("boom")
    assert _tree(out) == {MARKER: (out / MARKER).read_bytes(), "fits.json": b"old fits",
                          "mesh.ply": b"old mesh"}
    with output_folder(out, "reconstruct") as tmp:
        (tmp / "mesh.ply").write_text("new mesh")
    assert sorted(_tree(out)) == [MARKER, "mesh.ply"]  # no stale fits.json
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_another_identity_is_refused_unless_forced(tmp_path):
    out = tmp_path / "run"
    with output_folder(out, "run", identity={"seed": 1, "config": {"a": 1}}) as tmp:
        (tmp / "metrics.json").write_text("1")
    with output_folder(out, "run", identity={"config": {"a": 1}, "seed": 1}) as tmp:
        (tmp / "metrics.json").write_text("same")  # the same identity, keys in another order
    with pytest.raises(OutputFolderError, match="made with another configuration; choose another "
                       "folder, or pass --force"):
        with output_folder(out, "run", identity={"seed": 1, "config": {"a": 2}}):
            pass
    assert (out / "metrics.json").read_text() == "same"
    with output_folder(out, "run", identity={"seed": 1, "config": {"a": 2}}, force=True) as tmp:
        (tmp / "metrics.json").write_text("2")
    assert read_marker(out)["identity"] == {"seed": 1, "config": {"a": 2}}


def test_a_second_writer_is_told_the_folder_is_in_use(tmp_path):
    out = tmp_path / "out"
    with claim_output(out, "run"):
        with pytest.raises(OutputFolderError, match=f"in use by another testbed command "
                           f"\\(process {os.getpid()}\\)"):
            with output_folder(out, "run"):
                pass
        # another process too (flock is per open file, across processes)
        code = textwrap.dedent(f"""
            from scenarios.outputs import OutputFolderError, output_folder
            try:
                with output_folder({str(out)!r}, "run"):
                    raise SystemExit(0)
            except OutputFolderError as exc:
                raise SystemExit(3 if "in use" in str(exc) else 4)
        """)
        assert subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[2]
                              ).returncode == 3
    with output_folder(out, "run") as tmp:  # released
        (tmp / "x").write_text("x")
    assert not (tmp_path / ".out.lock").exists()


def test_what_a_killed_writer_left_is_removed_by_the_next(tmp_path):
    stale = [tmp_path / ".seed-1.ab12cd_9.part", tmp_path / ".seed-1.old-4242"]
    others = [tmp_path / ".seed-1.x.ab12cd_9.part", tmp_path / ".seed-10.ab12cd_9.part"]
    for p in stale + others:
        p.mkdir()
        (p / "metrics.json").write_text("{}")
    with output_folder(tmp_path / "seed-1", "run") as tmp:
        (tmp / "metrics.json").write_text("{}")
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in others)  # partials of other folders are theirs


# --- the commands -------------------------------------------------------------------------------


def test_fire_into_the_folder_of_its_video_keeps_the_video(tmp_path, capsys):
    c = tmp_path / "c"
    c.mkdir()
    write_video(c / "a.avi", flame_frames()[:5])
    before = _tree(c)
    rc, err = _cli(["fire", str(c / "a.avi"), "--out", str(c), "--no-video"], capsys)
    assert rc == 2 and "holds" in err and str(c) in err
    assert _tree(c) == before
    rc, _ = _cli(["fire", str(c / "a.avi"), "--out", str(tmp_path / "ok"), "--no-video"], capsys)
    assert rc == 0 and (tmp_path / "ok" / "events.json").is_file()
    write_video(tmp_path / "ok" / "b.avi", flame_frames()[:5])
    rc, err = _cli(["fire", str(tmp_path / "ok" / "b.avi"), "--out", str(tmp_path / "ok"),
                    "--no-video"], capsys)
    assert rc == 2 and "holds the input" in err
    assert (tmp_path / "ok" / "b.avi").is_file()


def test_pursue_into_the_folder_of_its_sequence_is_refused(tmp_path, capsys):
    seq = tmp_path / "seq"
    seq.mkdir()
    write_video(seq / "flight.avi", flame_frames()[:5])
    (seq / "notes.txt").write_text("field notes")
    before = _tree(seq)
    rc, err = _cli(["pursue", str(seq / "flight.avi"), "--init", "20,20,24,24", "--no-opencv",
                    "--out", str(seq)], capsys)
    assert rc == 2 and "holds" in err
    assert _tree(seq) == before


def test_run_twice_with_other_overrides_keeps_the_first_unless_forced(tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _cli(["run", "rgbd-orbit", *ORBIT], capsys)[0] == 0
    folder = tmp_path / "runs" / "rgbd-orbit" / "seed-1"
    first = _tree(folder)
    assert _cli(["run", "rgbd-orbit", *ORBIT], capsys)[0] == 0  # the same run: replaced
    rc, err = _cli(["run", "rgbd-orbit", *ORBIT, "--set", "orbit.frames=6"], capsys)
    assert rc == 2 and "another configuration" in err and "--force" in err
    assert _tree(folder)["config.yaml"] == first["config.yaml"]
    rc, _ = _cli(["run", "rgbd-orbit", *ORBIT, "--set", "orbit.frames=6", "--force"], capsys)
    assert rc == 0
    assert yaml.safe_load((folder / "config.yaml").read_text())["config"]["orbit"]["frames"] == 6
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    rc, err = _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(notes)], capsys)
    assert rc == 2 and "is a file" in err and notes.read_text() == "mine"


def test_a_run_while_another_writes_its_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    with claim_output(out, "run"):
        rc, err = _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(out)], capsys)
    assert rc == 2 and "in use" in err
    assert not out.exists()


def test_a_sweep_into_another_sweeps_folder_is_refused(tmp_path, capsys):
    def sweep_file(name):
        p = tmp_path / f"{name}.yaml"
        p.write_text(yaml.safe_dump({"name": name, "scenarios": ["rgbd-orbit"],
                                     "seeds": [1], "set": {"camera.width": 160,
                                                           "camera.height": 120,
                                                           "orbit.frames": 5}}))
        return str(p)

    out = tmp_path / "sw"
    rc, _ = _cli(["sweep", sweep_file("b"), "--out", str(out), "--workers", "1", "--no-report"],
                 capsys)
    assert rc == 0
    before = _tree(out)
    rc, err = _cli(["sweep", sweep_file("a"), "--out", str(out), "--workers", "1"], capsys)
    assert rc == 2 and "another configuration" in err
    assert _tree(out) == before
    rc, err = _cli(["sweep", sweep_file("b"), "--out", str(out), "--workers", "0"], capsys)
    assert rc == 2 and "--workers: expected a positive integer, got 0" in err
    rc, _ = _cli(["sweep", sweep_file("a"), "--out", str(out), "--workers", "1", "--no-report",
                  "--force"], capsys)
    assert rc == 0
    assert json.loads((out / MARKER).read_text())["identity"] == {"sweep": "a"}
    assert yaml.safe_load((out / "sweep.yaml").read_text())["name"] == "a"


def test_results_never_write_into_the_runs_they_read(tmp_path, capsys):
    runs = tmp_path / "runs"
    assert _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(runs / "o")], capsys)[0] == 0
    rc, err = _cli(["results", str(runs / "o"), "--out", str(runs)], capsys)
    assert rc == 2 and "holds the input" in err
    rc, _ = _cli(["results", str(runs), "--out", str(tmp_path / "pages")], capsys)
    assert rc == 0 and (tmp_path / "pages" / "foundation.md").is_file()
    assert read_marker(tmp_path / "pages")["command"] == "results"


def test_a_killed_run_leaves_its_earlier_output_and_the_next_run_cleans_up(tmp_path, capsys):
    """kill -9 of ``testbed run`` mid-work: the earlier output is intact, no process is left,
    and the next run removes the killed one's partial folder and completes."""
    out = tmp_path / "r"
    assert _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(out)], capsys)[0] == 0
    before = _tree(out)
    slow = ["--set", "camera.width=160", "--set", "camera.height=120", "--set",
            "orbit.frames=400", "--force"]
    proc = subprocess.Popen([sys.executable, "-m", "scenarios.cli", "run", "rgbd-orbit", *slow,
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.monotonic()
        while not list(tmp_path.glob(".r.*.part")) and time.monotonic() - t0 < 120:
            assert proc.poll() is None, "the run ended before it was killed"
            time.sleep(0.05)
        assert list(tmp_path.glob(".r.*.part")), "the run never started its partial folder"
    finally:
        os.killpg(proc.pid, 9)
        proc.wait(timeout=30)
    assert _tree(out) == before  # the earlier output, untouched
    group = [p for p in Path("/proc").glob("[0-9]*") if _group_of(p) == proc.pid]
    assert not group, "a process of the killed run is left"
    assert _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(out)], capsys)[0] == 0
    assert not list(tmp_path.glob(".r.*")), "the killed run's partial folder or lock is left"
    assert _tree(out)["metrics.json"] == before["metrics.json"]


def _group_of(proc_dir: Path) -> int | None:
    try:
        return int((proc_dir / "stat").read_text().rsplit(")", 1)[1].split()[2])
    except (OSError, ValueError, IndexError):
        return None


def test_segment_train_writes_a_new_model_file_or_replaces_its_own_when_forced(tmp_path,
                                                                               capsys):
    from tests.scenarios.test_segment_command import folders as make_folders

    pytest.importorskip("maxflow")
    f = make_folders.__wrapped__(tmp_path)
    train = ["segment", "train", "--images", str(f / "train"), "--masks", str(f / "train_m"),
             "--neighbours", "0", "--out"]
    notes = tmp_path / "notes.npz"
    notes.write_bytes(b"mine")
    for target, words in [(notes, "was not written by testbed segment train"),
                          (f / "train", "is one of the inputs"), (f / "test", "is a folder"),
                          (f / "train" / "m.npz", "lies in the input folder"),
                          (f / "train" / "f0.png", "lies in the input folder")]:
        before = _tree(tmp_path)
        rc, err = _cli([*train, str(target)], capsys)
        assert rc == 2 and words in err, err
        assert _tree(tmp_path) == before
    model = tmp_path / "m" / "model.npz"
    assert _cli([*train, str(model)], capsys)[0] == 0
    first = model.read_bytes()
    rc, err = _cli([*train, str(model)], capsys)
    assert rc == 2 and "--force" in err and model.read_bytes() == first
    assert _cli([*train, str(model), "--seed", "5", "--force"], capsys)[0] == 0
    assert model.read_bytes() != first
    assert not [p.name for p in model.parent.iterdir() if p.name != "model.npz"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_out_is_refused_before_the_work(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc, err = _cli(["run", "rgbd-orbit", *ORBIT, "--out", str(ro / "r")], capsys)
        assert rc == 2 and "not writable" in err
        (tmp_path / "in").mkdir()
        rc, err = _cli(["segment", "train", "--images", str(tmp_path / "in"), "--masks",
                        str(tmp_path / "in"), "--out", str(ro / "m.npz")], capsys)
        assert rc == 2 and "not writable" in err
    finally:
        ro.chmod(0o755)
    assert not list(ro.iterdir())
