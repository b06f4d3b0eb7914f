"""``pcseg batch`` item inputs: every file an item reads, listed and checked before hashing."""

import os
import shutil
import time

import pytest

from pcseg import batch
from pcseg.errors import InputError
from tests.helpers import NYU, SAMPLES


def seq_item(path, **options):
    return batch.BatchItem("s", "sequence", {"input": str(path), **options})


def frame_item(**files):
    opts = {"color": str(NYU / "rgb.png"), "depth": str(NYU / "depth_filled.png"),
            "intrinsics": str(NYU / "intrinsics.json"), "depth_scale": 10000.0}
    opts.update({k: str(v) for k, v in files.items()})
    return batch.BatchItem("f", "frame", opts)


@pytest.mark.parametrize("name, layout, frames", [
    ("sevenscenes_3", "sevenscenes", 3), ("tum_pair", "tum", 2), ("redwood_3", "redwood", 3),
    ("icl_nuim_2", "icl_nuim", 2), ("slambook_pgm_2", "slambook_pgm", 2),
    ("nyu_sync", "nyu_sync", 3), ("nyu_raw", "nyu_raw", 1)])
def test_every_sample_lists_its_frames_and_its_side_files(name, layout, frames):
    inputs = batch.list_inputs(seq_item(SAMPLES / name))
    assert inputs.format == layout and inputs.frames == frames
    names = [n for n, _ in inputs.files]
    assert len(names) == len(set(names))
    present = [p for _, p in inputs.files if os.path.exists(p)]
    assert len(present) >= 2 * frames and all(os.path.isabs(p) for _, p in inputs.files)
    assert inputs.n_bytes == sum(os.path.getsize(p) for p in present)
    side = {"sevenscenes_3": "camera-intrinsics.txt", "redwood_3": "trajectory.log",
            "icl_nuim_2": "pose.txt", "slambook_pgm_2": "pose.txt", "tum_pair": "intrinsics.json"}
    if name in side:
        assert side[name] in names
    # start / max_frames bound the frames (the default time limit follows them)
    assert batch.list_inputs(seq_item(SAMPLES / name, start=1)).frames == frames - 1
    assert batch.list_inputs(seq_item(SAMPLES / name, max_frames=1)).frames == 1


def test_files_outside_the_folder_are_read_and_hashed(tmp_path):
    """TUM list entries such as ../other/x.png and absolute globs: listed, hashed by content."""
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "tum_pair", seq)
    other = tmp_path / "other"
    other.mkdir()
    shutil.move(seq / "2.png", other / "2.png")
    (seq / "rgb.txt").write_text("1.0 1.png\n2.0 ../other/2.png\n")
    (seq / "depth.txt").write_text("1.0 1_depth.png\n2.0 2_depth.png\n")
    item = seq_item(seq)
    names = [n for n, _ in batch.list_inputs(item).files]
    assert "../other/2.png" in names and "rgb.txt" in names and "depth.txt" in names
    h = batch.item_hash(item)
    data = bytearray((other / "2.png").read_bytes())
    data[-20] ^= 1
    (other / "2.png").write_bytes(bytes(data))
    assert batch.item_hash(item) != h
    # a file next to it that nothing lists changes nothing
    h = batch.item_hash(item)
    (other / "unrelated.png").write_bytes(b"x")
    assert batch.item_hash(item) == h
    # the folders layout with an absolute glob
    glob_item = seq_item(seq, format="folders", depth_scale=5000.0,
                         intrinsics=str(seq / "intrinsics.json"),
                         color_glob=str(other / "2*.png"), depth_glob="2_depth.png")
    files = dict(batch.list_inputs(glob_item).files)
    assert files["../other/2.png"] == str(other / "2.png")
    h = batch.item_hash(glob_item)
    (other / "2.png").write_bytes((SAMPLES / "tum_pair" / "1.png").read_bytes())
    assert batch.item_hash(glob_item) != h


def test_output_format_and_options_are_hashed(monkeypatch):
    item = seq_item(SAMPLES / "sevenscenes_3", segments=3)
    h = batch.item_hash(item)
    assert batch.item_hash(seq_item(SAMPLES / "sevenscenes_3", segments=4)) != h
    monkeypatch.setattr("pcseg.batch.hashing.OUTPUT_FORMAT", "pcseg-{version}/items-999")
    assert batch.item_hash(item) != h


def test_the_output_folder_inside_an_input_is_left_out(tmp_path, caplog):
    # a layout that lists one folder: the batch's files under out/ are never seen
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", seq)
    item = seq_item(seq)
    h = batch.item_hash(item)
    (seq / "out" / "items" / "s").mkdir(parents=True)
    for name in ("frame-000009.color.jpg", "frame-000009.depth.png", "summary.json"):
        shutil.copy(seq / "frame-000000.color.jpg", seq / "out" / "items" / "s" / name)
    assert batch.item_hash(item) == h
    # globs that reach into out/: what lies under it is left out, with a warning
    tum = tmp_path / "globbed"
    for sub, name in (("c", "c1.png"), ("d", "d1.png"), ("out", "c9.png"), ("out", "d9.png")):
        (tum / sub).mkdir(parents=True, exist_ok=True)
        shutil.copy(SAMPLES / "tum_pair" / ("1.png" if name[0] == "c" else "1_depth.png"),
                    tum / sub / name)
    item = seq_item(tum, format="folders", depth_scale=5000.0,
                    intrinsics=str(SAMPLES / "tum_pair" / "intrinsics.json"),
                    color_glob="*/c*.png", depth_glob="*/d*.png")
    assert {"out/c9.png", "out/d9.png"} <= {n for n, _ in batch.list_inputs(item).files}
    with caplog.at_level("WARNING"):
        inputs = batch.list_inputs(item, exclude=tum / "out")
    assert {"c/c1.png", "d/d1.png"} <= {n for n, _ in inputs.files}
    assert not any(n.startswith("out/") for n, _ in inputs.files)
    assert "2 input files under the batch's output folder are left out" in caplog.text


@pytest.mark.parametrize("path, message", [
    ("/", "is a whole-system folder"),
    ("/usr", "is a whole-system folder"),
    ("/proc", "is under /proc, a kernel file system"),
    ("/proc/self", "is under /proc"),
    ("/sys/kernel", "is under /sys"),
    ("/dev", "is under /dev"),
])
def test_system_folders_are_refused_at_once(path, message):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=message):
        batch.list_inputs(seq_item(path))
    assert time.perf_counter() - t0 < 2.0


def test_links_to_system_folders_and_special_files_are_refused(tmp_path):
    (tmp_path / "root").symlink_to("/")
    with pytest.raises(InputError, match=r"'.*root' \(a link to '/'\) is a whole-system folder"):
        batch.list_inputs(seq_item(tmp_path / "root"))
    with pytest.raises(InputError, match="depth '/dev/zero' is under /dev"):
        batch.list_inputs(frame_item(depth="/dev/zero"))
    fifo = tmp_path / "c.png"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"color '.*c.png' is a FIFO \(named pipe\); expected a "
                       "regular file"):
        batch.list_inputs(frame_item(color=fifo))
    # a FIFO among a sequence's frames
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", seq)
    (seq / "frame-000001.depth.png").unlink()
    os.mkfifo(seq / "frame-000001.depth.png")
    with pytest.raises(InputError, match="frame-000001.depth.png' is a FIFO"):
        batch.list_inputs(seq_item(seq))
    assert time.perf_counter() - t0 < 2.0
    # hashing a file that became a FIFO after the listing does not block
    inputs = batch.list_inputs(frame_item())
    swapped = batch.ItemInputs((("@color", str(fifo)),), None, 1, 0)
    assert batch.inputs_hash(frame_item(), swapped) != batch.inputs_hash(frame_item(), inputs)


def test_bounds_on_the_files_of_an_item():
    with pytest.raises(InputError, match="reads more than 4 files"):
        batch.list_inputs(seq_item(SAMPLES / "sevenscenes_3"), max_files=4)
    with pytest.raises(InputError, match=r"GiB in 10 files; expected at most"):
        batch.list_inputs(seq_item(SAMPLES / "sevenscenes_3"), max_bytes=1000)


def test_hashing_stops_when_told(tmp_path):
    import threading
    big = tmp_path / "big.bin"
    big.write_bytes(b"\0" * (3 * 2 ** 20))
    stop = threading.Event()
    stop.set()
    item = frame_item(color=big)
    with pytest.raises(batch.HashingStopped):
        batch.inputs_hash(item, batch.list_inputs(item), stop=stop)
