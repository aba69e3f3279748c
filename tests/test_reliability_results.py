"""The study's results are all-or-nothing, ``--out`` and the options are checked up front, and
saved controller descriptions are validated (no slow study here: fake writers stand in)."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import pytest

from experiments import reproduce
from experiments.reproduce import OutputFolderError, check_output_folder, write_results_atomically
from powersys.controllers import CONTROLLER_REGISTRY, controller_from_dict, controller_to_dict


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes), folders as ``b"<dir>"``."""
    return {str(p.relative_to(folder)): (b"<dir>" if p.is_dir() else p.read_bytes())
            for p in sorted(folder.rglob("*"))}


def _siblings(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name != folder.name)


@pytest.fixture
def old_results(tmp_path: Path) -> Path:
    """A previous run's results plus a user's own files (one of them in a subfolder)."""
    out = tmp_path / "results"
    out.mkdir()
    (out / "summary.json").write_text('{"old": 1}')
    (out / "report.md").write_text("# old report\n")
    (out / "my_notes.txt").write_text("keep me\n")
    (out / "mine").mkdir()
    (out / "mine" / "plot.py").write_text("print(1)\n")
    return out


def _writer(files: dict[str, str], fail_after: int | None = None,
            exc: BaseException | None = None):
    calls: list[Path] = []

    def write(folder: Path) -> list[str]:
        calls.append(folder)
        assert folder.is_dir() and not any(folder.iterdir())
        assert folder.parent == calls[0].parent
        for i, (name, text) in enumerate(files.items()):
            if fail_after is not None and i == fail_after:
                raise exc if exc is not None else RuntimeError("disk full (simulated)")
            (folder / name).write_text(text)
        return list(files)

    write.calls = calls
    return write


def test_success_replaces_the_folder_and_keeps_user_files(old_results):
    write = _writer({"summary.json": '{"new": 2}', "report.md": "# new report\n",
                     "fig.png": "png"})
    names = write_results_atomically(old_results, write)
    assert names == ["summary.json", "report.md", "fig.png"]
    assert len(write.calls) == 1
    # the writer got a hidden temporary sibling, not the output folder itself
    tmp = write.calls[0]
    assert tmp.parent == old_results.parent and tmp.name.startswith(".results.tmp-")
    assert _snapshot(old_results) == {
        "fig.png": b"png", "mine": b"<dir>", "mine/plot.py": b"print(1)\n",
        "my_notes.txt": b"keep me\n", "report.md": b"# new report\n",
        "summary.json": b'{"new": 2}'}
    assert _siblings(old_results) == []  # no temporary folder, no backup left behind


def test_success_creates_a_missing_folder_and_its_parents(tmp_path):
    out = tmp_path / "a" / "b" / "results"
    write_results_atomically(out, _writer({"summary.json": "{}"}))
    assert _snapshot(out) == {"summary.json": b"{}"}
    assert _siblings(out) == []


@pytest.mark.parametrize("exc", [RuntimeError("disk full (simulated)"), KeyboardInterrupt()])
def test_a_failing_writer_leaves_the_old_folder_untouched(old_results, exc, caplog):
    before = _snapshot(old_results)
    write = _writer({"summary.json": '{"new": 2}', "report.md": "# new\n", "fig.png": "png"},
                    fail_after=2, exc=exc)
    with caplog.at_level(logging.ERROR, logger="experiments.reproduce"):
        with pytest.raises(type(exc)):
            write_results_atomically(old_results, write)
    assert _snapshot(old_results) == before
    assert _siblings(old_results) == []
    assert not write.calls[0].exists()
    assert f"the previous results in {old_results} were left intact" in caplog.text


def test_a_failing_swap_puts_the_old_folder_back(old_results, monkeypatch, caplog):
    """The second rename (new -> out) fails: the backup is renamed back, nothing is lost."""
    before = _snapshot(old_results)
    real_rename = reproduce.os.rename
    calls = []

    def rename(src, dst):
        calls.append((Path(src).name, Path(dst).name))
        if len(calls) == 2:
            raise OSError("rename failed (simulated)")
        real_rename(src, dst)

    monkeypatch.setattr(reproduce.os, "rename", rename)
    with caplog.at_level(logging.ERROR, logger="experiments.reproduce"):
        with pytest.raises(OSError, match="simulated"):
            write_results_atomically(old_results, _writer({"summary.json": "{}"}))
    assert calls[0][0] == "results" and calls[0][1].startswith(".results.bak-")
    assert calls[1][0].startswith(".results.tmp-") and calls[1][1] == "results"
    assert calls[2] == (calls[0][1], "results")
    assert _snapshot(old_results) == before
    assert _siblings(old_results) == []
    assert "were left intact" in caplog.text


def test_a_crash_between_the_renames_leaves_the_backup(old_results, monkeypatch):
    """Should the process die after the first rename, the old results are in the backup."""
    before = _snapshot(old_results)
    real_rename = reproduce.os.rename
    calls = []

    class Killed(BaseException):
        pass

    def rename(src, dst):
        calls.append(1)
        if len(calls) >= 2:  # the process "dies": neither the swap nor the undo happens
            raise Killed
        real_rename(src, dst)

    monkeypatch.setattr(reproduce.os, "rename", rename)
    with pytest.raises(Killed):
        write_results_atomically(old_results, _writer({"summary.json": "{}"}))
    backups = [p for p in old_results.parent.iterdir() if p.name.startswith(".results.bak-")]
    assert len(backups) == 1 and _snapshot(backups[0]) == before
    assert not old_results.exists()


def test_failure_without_previous_results_leaves_nothing(tmp_path):
    out = tmp_path / "results"
    with pytest.raises(RuntimeError):
        write_results_atomically(out, _writer({"a": "1", "b": "2"}, fail_after=1))
    assert list(tmp_path.iterdir()) == []


def test_an_output_path_that_is_a_file_is_rejected_before_writing(tmp_path):
    out = tmp_path / "results"
    out.write_text("not a folder")
    write = _writer({"summary.json": "{}"})
    with pytest.raises(OutputFolderError, match=r"--out .*results.*not a directory"):
        write_results_atomically(out, write)
    assert write.calls == []
    assert out.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_an_output_path_below_a_file_is_rejected(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFolderError, match="not a directory"):
        check_output_folder(tmp_path / "file" / "sub" / "results")


def test_an_unwritable_parent_is_rejected_before_writing(tmp_path, monkeypatch):
    out = tmp_path / "results"
    probed = []

    def probe(folder):
        probed.append(Path(folder))
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(reproduce, "_probe_writable", probe)
    write = _writer({"summary.json": "{}"})
    with pytest.raises(OutputFolderError, match=r"--out .*cannot create files in its parent"):
        write_results_atomically(out, write)
    assert probed == [tmp_path.resolve()] and write.calls == []
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_existing_folder_is_rejected(old_results, monkeypatch):
    def probe(folder):
        if Path(folder) == old_results.resolve():
            raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(reproduce, "_probe_writable", probe)
    with pytest.raises(OutputFolderError, match="cannot be read or written"):
        check_output_folder(old_results)


def test_the_current_directory_and_the_project_are_rejected(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path), str(tmp_path.parent), str(reproduce.ROOT)):
        with pytest.raises(OutputFolderError, match="one of its parents"):
            check_output_folder(out)


def test_main_rejects_a_bad_out_before_any_computation(tmp_path, monkeypatch, capsys):
    out = tmp_path / "results"
    out.write_text("x")

    def no_study(*args, **kwargs):
        raise AssertionError("the study must not start")

    monkeypatch.setattr(reproduce, "run", no_study)
    monkeypatch.setattr(reproduce, "_study", no_study)
    with pytest.raises(SystemExit) as info:
        reproduce.main(["--quick", "--out", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(out) in err and "not a directory" in err


def test_run_leaves_previous_results_when_the_study_fails(old_results, monkeypatch, caplog):
    before = _snapshot(old_results)

    def failing_study(cfg, t_start, jobs=1):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "_study", failing_study)
    with caplog.at_level(logging.ERROR, logger="experiments.reproduce"):
        with pytest.raises(KeyboardInterrupt):
            reproduce.run(reproduce.StudyConfig.quick_mode(), old_results)
    assert _snapshot(old_results) == before and _siblings(old_results) == []
    assert f"the previous results in {old_results} were left intact" in caplog.text


def test_run_writes_through_the_atomic_swap(old_results, monkeypatch):
    def fake_study(cfg, t_start, jobs=1):
        def write(folder):
            (folder / "summary.json").write_text("{}")
            (folder / "fig.png").write_text("png")
            return ["summary.json", "fig.png"]
        return {"ok": True}, write

    monkeypatch.setattr(reproduce, "_study", fake_study)
    assert reproduce.run(reproduce.StudyConfig.quick_mode(), old_results) == {"ok": True}
    snap = _snapshot(old_results)
    assert snap["summary.json"] == b"{}" and snap["my_notes.txt"] == b"keep me\n"
    assert "report.md" in snap  # a file the run does not write is carried over
    assert _siblings(old_results) == []


@pytest.mark.parametrize("value", ["0", "-1", "abc", "1.5"])
def test_threads_must_be_a_positive_integer(value, capsys):
    with pytest.raises(SystemExit) as info:
        reproduce.main(["--threads", value, "--quick"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--threads" in err and "positive integer" in err


def test_threads_beyond_the_cpu_count_are_rejected(capsys):
    with pytest.raises(SystemExit):
        reproduce.build_parser().parse_args(["--threads", str(10**6)])
    assert "--threads" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["-1", str(2**64), "x"])
def test_seed_must_fit_the_generators(value, capsys):
    with pytest.raises(SystemExit) as info:
        reproduce.build_parser().parse_args(["--seed", value])
    assert info.value.code == 2
    assert "--seed" in capsys.readouterr().err


def test_valid_options_parse():
    args = reproduce.build_parser().parse_args(["--threads", "1", "--seed", str(2**64 - 1)])
    assert args.threads == 1 and args.seed == 2**64 - 1
    defaults = reproduce.build_parser().parse_args([])
    assert defaults.threads == reproduce.DEFAULT_THREADS == 1
    assert defaults.jobs == (2 if (os.cpu_count() or 1) >= 2 else 1)


@pytest.mark.parametrize("value", ["0", "-1", "1.5", "two"])
def test_jobs_must_be_a_positive_integer(value, capsys):
    with pytest.raises(SystemExit) as info:
        reproduce.build_parser().parse_args(["--jobs", value])
    assert info.value.code == 2
    assert "--jobs" in capsys.readouterr().err


# --- controller_from_dict ------------------------------------------------------------------

def _valid_types_listed(message: str) -> bool:
    return all(repr(t) in message for t in ("LeadLag", "CPSS", "ANFISController", "Parallel"))


def test_controller_types():
    assert tuple(CONTROLLER_REGISTRY) == ("LeadLag", "CPSS", "ANFISController", "LinearFeedback",
                                          "Parallel", "IEEEST")
    assert controller_from_dict(None) is None


@pytest.mark.parametrize("data", [[1, 2], "CPSS", 3.0])
def test_controller_from_dict_rejects_a_non_dict(data):
    with pytest.raises(TypeError) as info:
        controller_from_dict(data)
    assert type(data).__name__ in str(info.value) and _valid_types_listed(str(info.value))


def test_controller_from_dict_needs_a_type():
    with pytest.raises(ValueError, match="'type'") as info:
        controller_from_dict({"K": 1.0})
    assert "K" in str(info.value) and _valid_types_listed(str(info.value))


@pytest.mark.parametrize("kind", ["PID", "", None, ["CPSS"]])
def test_controller_from_dict_rejects_an_unknown_type(kind):
    with pytest.raises(ValueError, match="unknown controller type") as info:
        controller_from_dict({"type": kind})
    assert repr(kind) in str(info.value) and _valid_types_listed(str(info.value))


def test_parallel_needs_parts():
    with pytest.raises(ValueError, match="Parallel.*'parts'"):
        controller_from_dict({"type": "Parallel", "limits": None})
    with pytest.raises(ValueError, match="empty"):
        controller_from_dict({"type": "Parallel", "parts": []})
    with pytest.raises(TypeError, match="'parts' must be a list"):
        controller_from_dict({"type": "Parallel", "parts": {"type": "CPSS"}})


def test_parallel_rejects_unknown_keys():
    with pytest.raises(ValueError) as info:
        controller_from_dict({"type": "Parallel", "parts": [], "gain": 2, "limit": 1})
    msg = str(info.value)
    assert "unknown key" in msg and "'gain'" in msg and "'limit'" in msg and "'parts'" in msg


def test_parallel_names_the_bad_part():
    with pytest.raises(ValueError, match=r"parts\[0\].*unknown controller type 'PID'"):
        controller_from_dict({"type": "Parallel", "parts": [{"type": "PID"}]})
    with pytest.raises(ValueError, match=r"parts\[0\]: null"):
        controller_from_dict({"type": "Parallel", "parts": [None]})


def test_controller_round_trip_still_works():
    import torch

    from powersys import CPSS, LeadLag, Parallel

    ll = LeadLag(K=torch.tensor(5.0, dtype=torch.float64))
    cpss = CPSS(K=torch.tensor(3.0, dtype=torch.float64))
    par = Parallel(ll, cpss, limits=(-0.1, 0.1))
    back = controller_from_dict(controller_to_dict(par))
    assert isinstance(back, Parallel) and len(back.parts) == 2
    assert type(back.parts[1]) is CPSS
    assert controller_to_dict(back) == controller_to_dict(par)


# ---------------------------------------------------------------- controllers.json as a file
def test_load_controllers_reads_the_committed_results_back():
    from experiments.report import load_controllers

    path = Path(__file__).resolve().parents[1] / "results" / "controllers.json"
    loaded = load_controllers(path)
    saved = json.loads(path.read_text())
    assert set(loaded) == set(saved)
    for name, slots in loaded.items():
        for slot, ctrl in slots.items():
            again = controller_to_dict(ctrl)
            if again is None:
                assert saved[name][slot] is None
            else:  # the description survives a round trip (time constants to 1e-12)
                assert _close(json.loads(json.dumps(again)), saved[name][slot])


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return set(a) == set(b) and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(u, v) for u, v in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=1e-12, abs=1e-15)
    return a == b


@pytest.mark.parametrize("content, match", [
    ("", "it is empty"),
    ('{"GA-LL": {"pss": null, "tcsc": {"type": "LeadLag", "K": 1.0', "not valid JSON"),
    ("[1, 2, 3]", "expected"),
    ('{"GA-LL": {"tcsc": null}}', "expected"),
    ('{"GA-LL": {"pss": null, "tcsc": {"type": "PID"}}}', "design 'GA-LL', tcsc: unknown"),
    ('{"GA-LL": {"pss": null, "tcsc": {"type": "LeadLag", "K": 1.0, "limts": null}}}',
     "design 'GA-LL', tcsc: not a valid LeadLag description"),
])
def test_load_controllers_names_the_file_and_the_problem(tmp_path, content, match):
    from experiments.report import load_controllers

    path = tmp_path / "controllers.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=match) as info:
        load_controllers(path)
    assert "controllers.json" in str(info.value)


def test_load_controllers_missing_file(tmp_path):
    from experiments.report import load_controllers

    with pytest.raises(FileNotFoundError):
        load_controllers(tmp_path / "nope.json")
