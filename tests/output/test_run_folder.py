"""One run per output folder (:mod:`pcseg.output.run_folder`)."""

import json
import os
import signal

import pytest

from pcseg.errors import InputError
from pcseg.output import run_folder
from pcseg.output.run_folder import (
    RunFolder,
    check_out,
    clean_leftovers,
    is_pcseg_output,
    staged_folder,
    summary_head,
)


def _pcseg_output(folder, files=("labels.png",), status="complete"):
    folder.mkdir(parents=True, exist_ok=True)
    for name in files:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(name)
    (folder / "summary.json").write_text(json.dumps({**summary_head(status), "x": 1}))
    return folder


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_marker_is_the_head_of_summary_json(tmp_path):
    assert is_pcseg_output(_pcseg_output(tmp_path / "o"))
    assert (tmp_path / "o" / "summary.json").read_text().startswith('{"pcseg_output": 1')
    # summaries of earlier pcseg versions (no marker) are recognised by their keys
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "summary.json").write_text(json.dumps({"energy": 1, "outputs": {}}))
    assert is_pcseg_output(tmp_path / "old")
    (tmp_path / "old" / "summary.json").write_text(json.dumps({"frames": [],
                                                               "frames_labeled": 0}))
    assert is_pcseg_output(tmp_path / "old")
    for text in ('{"energy": 1}', "[1, 2]", "not json", "[" * 100000 + "]" * 100000):
        (tmp_path / "old" / "summary.json").write_text(text)
        assert not is_pcseg_output(tmp_path / "old")
    assert not is_pcseg_output(tmp_path / "missing")


def test_check_out_accepts_missing_empty_and_pcseg_folders(tmp_path):
    assert check_out(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    (tmp_path / "empty").mkdir()
    assert check_out(tmp_path / "empty") == tmp_path / "empty"
    assert check_out(_pcseg_output(tmp_path / "o")) == tmp_path / "o"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_check_out_refusals_are_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    cases = [
        (tmp_path / "file", {}, "is a file"),
        (tmp_path / "file" / "sub", {}, "which is a file"),
        (tmp_path / "mine", {}, r"not a pcseg output \(1 entry, e.g. 'thesis.tex'\)"),
        (tmp_path / "mine", {"inputs": [tmp_path / "mine" / "thesis.tex"], "overwrite": True},
         "holds the input"),
        (tmp_path, {"inputs": [None, tmp_path / "mine"]}, "holds the input"),
        ("/", {}, "root"),
        ("", {}, "empty"),
    ]
    for out, kwargs, message in cases:
        with pytest.raises(InputError, match=message) as info:
            check_out(out, **kwargs)
        assert "\n" not in str(info.value)
    assert check_out(tmp_path / "mine", overwrite=True) == tmp_path / "mine"


def test_check_out_refuses_the_current_folder(tmp_path, monkeypatch):
    _pcseg_output(tmp_path / "o")
    (tmp_path / "o" / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "o" / "sub")
    with pytest.raises(InputError, match="holds the current folder"):
        check_out(tmp_path / "o")


def test_symlinked_out_is_written_where_it_points(tmp_path):
    _pcseg_output(tmp_path / "real")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with staged_folder(tmp_path / "link") as folder:
        _pcseg_output(folder, ("b.txt",))
    assert (tmp_path / "link").is_symlink() and _tree(tmp_path / "real") == \
        ["b.txt", "summary.json"]


def test_commit_replaces_an_earlier_output_as_a_whole(tmp_path):
    out = _pcseg_output(tmp_path / "o", ("labels.png", "regions/r1.ply", "structure.glb"))
    with staged_folder(out) as folder:
        assert folder.parent == tmp_path and folder.name.startswith(".o.pcseg-tmp-")
        assert _tree(out) == ["labels.png", "regions", "regions/r1.ply", "structure.glb",
                              "summary.json"]  # untouched while the run writes
        _pcseg_output(folder, ("labels.png", "cloud.ply"))
    assert _tree(out) == ["cloud.ply", "labels.png", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no temporary, no old copy


def test_failure_or_interrupt_leaves_the_previous_state(tmp_path):
    out = _pcseg_output(tmp_path / "o", ("labels.png",))
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    for exc in (RuntimeError("disk full"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), staged_folder(out) as folder:
            (folder / "labels.png").write_text("half")
            raise exc
        assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    # a failure before anything existed leaves nothing
    with pytest.raises(RuntimeError), staged_folder(tmp_path / "new") as folder:
        raise RuntimeError("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_signal_during_the_swap_comes_after_it(tmp_path, monkeypatch):
    out = _pcseg_output(tmp_path / "o", ("old.png",))
    run = RunFolder(out)
    _pcseg_output(run.open(), ("new.png",))
    rename = os.rename

    def interrupted_rename(src, dst):  # Ctrl-C between the two renames
        if not os.path.lexists(dst) and str(src).endswith("o"):
            signal.raise_signal(signal.SIGINT)
        rename(src, dst)
    monkeypatch.setattr(run_folder.os, "rename", interrupted_rename)
    with pytest.raises(KeyboardInterrupt):
        run.commit()
    assert _tree(out) == ["new.png", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # the old copy removed too
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_commit_refuses_a_folder_filled_during_the_run(tmp_path):
    run = RunFolder(tmp_path / "o")
    folder = run.open()
    _pcseg_output(folder)
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="filled by something else"):
        run.commit()
    assert _tree(tmp_path / "o") == ["notes.txt"] and not folder.exists()


def test_unstaged_writes_in_place(tmp_path):
    (tmp_path / "item").mkdir()
    (tmp_path / "item" / "item.log").write_text("log")  # the batch's own file
    with staged_folder(tmp_path / "item", staged=False) as folder:
        assert folder == tmp_path / "item"
        _pcseg_output(folder)
    assert _tree(tmp_path / "item") == ["item.log", "labels.png", "summary.json"]


def test_leftovers_of_killed_runs_are_cleaned_by_the_next_run(tmp_path):
    out = _pcseg_output(tmp_path / "o")
    dead = 2 ** 22 + 12345  # above the default pid_max: no such process
    stale = tmp_path / f".o{run_folder.STAGE_TAG}{dead}-abcd"
    _pcseg_output(stale, ("half.png",))
    alive = tmp_path / f".o{run_folder.STAGE_TAG}1-abcd"  # pid 1 runs: a concurrent run
    alive.mkdir()
    other = tmp_path / f".other{run_folder.STAGE_TAG}{dead}-abcd"  # another --out's
    other.mkdir()
    with staged_folder(out) as folder:
        _pcseg_output(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["o", alive.name, other.name])


def test_a_swap_killed_between_its_renames_is_undone(tmp_path):
    # killed after moving the previous output aside, before renaming the new one in
    old = _pcseg_output(tmp_path / f".o{run_folder.OLD_TAG}{2 ** 22 + 1}-abcd", ("prev.png",))
    os.utime(old, (1, 1))
    newer = _pcseg_output(tmp_path / f".o{run_folder.OLD_TAG}{2 ** 22 + 2}-abcd",
                          ("newer.png",))
    clean_leftovers(tmp_path / "o")
    assert _tree(tmp_path / "o") == ["newer.png", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert not newer.exists()
