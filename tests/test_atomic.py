"""Atomic file output (:mod:`pcseg.atomic`)."""

import os
import stat

import pytest

from pcseg.atomic import atomic_path, write_bytes, write_text


def test_write_text_and_bytes_leave_only_the_final_file(tmp_path):
    write_text(tmp_path / "sub" / "a.json", "{\"é\": 1}\n")
    assert (tmp_path / "sub" / "a.json").read_bytes() == "{\"é\": 1}\n".encode()
    write_bytes(tmp_path / "sub" / "a.json", b"new")
    assert (tmp_path / "sub" / "a.json").read_bytes() == b"new"
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["a.json"]


def test_failure_leaves_nothing_under_the_final_name(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "model.json") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".json" and tmp.name.startswith(".")
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert not list(tmp_path.iterdir())


def test_outputs_get_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644


def test_write_json_never_writes_nan_or_infinity(tmp_path):
    import json
    import math

    from pcseg.atomic import finite_json, write_json
    write_json(tmp_path / "s.json", {"beta": math.inf, "e": [1.5, math.nan], "n": "x", "k": 3})
    text = (tmp_path / "s.json").read_text()
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"beta": None, "e": [1.5, None], "n": "x", "k": 3}
    assert finite_json((1.0, -math.inf)) == [1.0, None]


def test_write_text_takes_the_undecodable_bytes_of_a_path(tmp_path):
    import os

    from pcseg.atomic import write_text
    name = os.fsdecode(b"out-\xff")  # '\udcff' in the text, as sys.argv gives it
    write_text(tmp_path / "report.md", f"written to {name}\n")
    assert (tmp_path / "report.md").read_text() == "written to out-\\udcff\n"
