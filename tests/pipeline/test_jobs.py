"""The jobs of ``pcseg label`` and ``pcseg sequence``, called with an options mapping."""

import json

import pytest

from pcseg.errors import InputError, Interrupted
from pcseg.pipeline import jobs
from tests.helpers import NYU, SAMPLES, small_sequence

FRAME = {"color": str(NYU / "rgb.png"), "depth": str(NYU / "depth_filled.png"),
         "depth_scale": 10000.0, "intrinsics": str(NYU / "intrinsics.json"),
         "segments": 3, "levels": 1, "rounds": 1, "no_render": True}


def test_frame_job_writes_the_files_of_pcseg_label(tmp_path):
    result = jobs.run_job("label", FRAME, tmp_path / "o")
    assert result.ok and result.exit_status == jobs.EXIT_OK and result.out == tmp_path / "o"
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["inputs"]["depth_max_m"] == 10.0 and s["inputs"]["labels"] == "segments"
    assert s["parameters"]["segments"] == 3 and len(s["labels"]) == 3
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == \
        ["cloud.ply", "labels.png", "overlay.png", "summary.json"]


def test_sequence_job(tmp_path):
    result = jobs.label_sequence_job({"input": str(SAMPLES / "sevenscenes_3"), "levels": 1,
                                      "rounds": 1, "no_render": True, "no_progress": True,
                                      "max_frames": 2}, tmp_path)
    assert result.exit_status == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["frames_labeled"] == 2 and (tmp_path / "last" / "cloud.ply").exists()


@pytest.mark.parametrize("options, message", [
    ({**FRAME, "min_region_points": 0}, "--min-region-points is 0"),
    ({**FRAME, "labels": "rooms"}, "valid choices: segments, structure"),
    ({**FRAME, "intrinsics": None}, "intrinsics are needed"),
    ({**FRAME, "clique": "warped"}, "unknown option 'clique' of pcseg label"),
])
def test_bad_options_raise_before_anything_is_written(tmp_path, options, message):
    with pytest.raises(InputError, match=message):
        jobs.run_job("label", options, tmp_path / "o")
    assert not (tmp_path / "o").exists()


SEQ = {"levels": 1, "rounds": 1, "segments": 3, "no_render": True, "no_progress": True}


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_a_rerun_replaces_the_earlier_output_as_a_whole(tmp_path):
    out = tmp_path / "o"
    jobs.run_job("label", {**FRAME, "segments": 6, "per_region": True,
                           "min_region_points": 20}, out)
    assert any(name.startswith("regions/") for name in _files(out))
    (tmp_path / f".o.pcseg-tmp-{2 ** 22 + 7}-beef").mkdir()  # a killed run's (no such pid)
    jobs.run_job("label", FRAME, out)
    assert _files(out) == ["cloud.ply", "labels.png", "overlay.png", "summary.json"]
    s = json.loads((out / "summary.json").read_text())
    assert (s["pcseg_output"], s["status"]) == (1, "complete") and len(s["labels"]) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no temporary left


def test_a_foreign_folder_is_refused_before_work_unless_overwrite(tmp_path):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "todo.txt").write_text("mine")
    with pytest.raises(InputError, match="not a pcseg output .* pass --overwrite"):
        jobs.run_job("label", {**FRAME, "color": "missing.png"}, out)  # before reading input
    assert _files(out) == ["todo.txt"]
    with pytest.raises(InputError, match="is a file"):
        jobs.run_job("label", FRAME, out / "todo.txt")
    with pytest.raises(InputError, match="holds the input"):
        jobs.run_job("label", {**FRAME, "overwrite": True}, NYU.parent)
    jobs.run_job("label", {**FRAME, "overwrite": True}, out)
    assert "todo.txt" not in _files(out) and "summary.json" in _files(out)


def test_sequence_frames_keep_their_identity_and_odd_frames_are_skipped(tmp_path):
    seq = small_sequence(tmp_path / "s", frames=5, width=96, odd=(2,))
    out = tmp_path / "o"
    result = jobs.run_job("sequence", {**seq, **SEQ, "every": 2}, out)
    assert result.exit_status == jobs.EXIT_OK
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "complete" and s["frames_labeled"] == 4
    assert [f["index"] for f in s["frames"]] == [0, 1, 3, 4]
    assert [(k["index"], k["name"]) for k in s["skipped"]] == [(2, "002")]
    assert "is 48x36 but frame '000' is 96x72" in s["skipped"][0]["reason"]
    files = _files(out)
    assert [f for f in files if f.startswith("labels/")] == \
        ["labels/000000.png", "labels/000001.png", "labels/000003.png", "labels/000004.png"]
    # every 2nd listed frame, counted in the listed sequence
    assert sorted({f.split("/")[1] for f in files if f.startswith("frames/")}) == \
        ["000000", "000004"]
    # a shorter rerun leaves none of the longer run's frames behind
    jobs.run_job("sequence", {**seq, **SEQ, "max_frames": 2}, out)
    assert [f for f in _files(out) if f.startswith(("labels/", "frames/"))] == \
        ["labels/000000.png", "labels/000001.png"]


def _interrupt_after(monkeypatch, n_steps, exc):
    """label_sequence stops with ``exc`` after ``n_steps`` frames (as a signal would)."""
    from pcseg.pipeline import sequence

    real = sequence.label_sequence

    def stopping(*args, **kwargs):
        steps = real(*args, **kwargs)

        def gen():
            for k, step in enumerate(steps):
                if k == n_steps:
                    raise exc
                yield step
        return gen()
    monkeypatch.setattr(sequence, "label_sequence", stopping)


# The exceptions are made in the test: a parametrized instance lives as long as the session,
# and once raised its traceback keeps the run's Open3D tensors alive until Open3D's exit
# check, which then reports them as leaked and makes the process exit 1.
@pytest.mark.parametrize("make, by", [(KeyboardInterrupt, "SIGINT"),
                                      (lambda: Interrupted(15), "SIGTERM")])
def test_an_interrupted_sequence_keeps_the_frames_done_marked(tmp_path, monkeypatch, make, by):
    seq = small_sequence(tmp_path / "s", frames=4, width=64)
    out = tmp_path / "o"
    exc = make()
    _interrupt_after(monkeypatch, 2, exc)
    with pytest.raises(type(exc)):
        jobs.run_job("sequence", {**seq, **SEQ, "every": 1}, out)
    exc.__traceback__ = None
    s = json.loads((out / "summary.json").read_text())
    assert (s["status"], s["interrupted_at_frame"], s["interrupted_by"]) == \
        ("interrupted", 2, by)
    assert s["frames_labeled"] == 2 and [f["index"] for f in s["frames"]] == [0, 1]
    files = _files(out)
    assert [f for f in files if f.startswith("labels/")] == \
        ["labels/000000.png", "labels/000001.png"]
    assert "last/labels.png" in files and "timeline.png" in files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "s"]


def test_an_interrupt_before_the_first_frame_keeps_the_previous_output(tmp_path, monkeypatch):
    seq = small_sequence(tmp_path / "s", frames=2, width=64)
    out = tmp_path / "o"
    jobs.run_job("sequence", {**seq, **SEQ}, out)
    before = {f: (out / f).read_bytes() for f in _files(out)}
    _interrupt_after(monkeypatch, 0, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        jobs.run_job("sequence", {**seq, **SEQ, "segments": 2}, out)
    assert {f: (out / f).read_bytes() for f in _files(out)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "s"]


def test_batch_items_write_in_place(tmp_path):
    item = tmp_path / ".tmp-item"
    item.mkdir()
    (item / "item.log").write_text("the batch's log")
    jobs.run_job("label", FRAME, item, staged=False)
    assert _files(item) == ["cloud.ply", "item.log", "labels.png", "overlay.png",
                            "summary.json"]


@pytest.mark.parametrize("n_labels", [1, 5, jobs.COUNT_PASSES_MAX, jobs.COUNT_PASSES_MAX + 3])
def test_label_counts_are_bincounts_of_the_valid_pixels(n_labels):
    import numpy as np
    rng = np.random.default_rng(n_labels)
    labels = rng.integers(-1, n_labels, size=(48, 64)).astype(np.int32)
    labels[:, :3] = -1
    counts = jobs.label_counts(labels, n_labels)
    expected = np.bincount(labels[labels >= 0], minlength=n_labels)
    assert counts.dtype == expected.dtype and np.array_equal(counts, expected)
    assert counts.sum() == np.count_nonzero(labels >= 0) < labels.size
    # A label beyond n_labels (not from a solve) still counts, as bincount counts it.
    labels[0, 5] = n_labels + 1
    assert np.array_equal(jobs.label_counts(labels, n_labels),
                          np.bincount(labels[labels >= 0], minlength=n_labels))
    assert len(jobs.label_counts(labels, n_labels)) == n_labels + 2
