"""``pcseg batch`` item hashes: by content or by stat, over the options and input files."""

import os
import shutil

from pcseg import batch
from tests.helpers import SAMPLES


def test_item_hash_content_and_stat(tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", seq)
    item = batch.BatchItem("s", "sequence", {"input": str(seq), "segments": 3})
    h = {m: batch.item_hash(item, m) for m in batch.HASH_MODES}
    assert h["content"] != h["stat"]
    # same bytes elsewhere: the content hash does not move with the data
    moved = tmp_path / "moved"
    shutil.copytree(seq, moved)
    assert batch.item_hash(batch.BatchItem("s", "sequence", {"input": str(moved), "segments": 3})) \
        == h["content"]
    # a touch changes only the stat hash
    pose = seq / "frame-000001.pose.txt"
    os.utime(pose, ns=(pose.stat().st_atime_ns, pose.stat().st_mtime_ns + 10 ** 9))
    assert batch.item_hash(item) == h["content"] and batch.item_hash(item, "stat") != h["stat"]
    # a changed byte, a new file, another option: all change the content hash
    data = bytearray(pose.read_bytes())
    data[0] ^= 1
    pose.write_bytes(bytes(data))
    h2 = batch.item_hash(item)
    assert h2 != h["content"]
    # a file the item does not read changes nothing; a new frame does
    (seq / "notes.txt").write_text("x")
    assert batch.item_hash(item) == h2
    for suffix in ("color.jpg", "depth.png", "pose.txt"):
        shutil.copy(seq / f"frame-000002.{suffix}", seq / f"frame-000003.{suffix}")
    assert batch.item_hash(item) != h2
    other = batch.BatchItem("s", "sequence", {"input": str(seq), "segments": 4})
    assert batch.item_hash(other) != batch.item_hash(item)
    # missing inputs hash to a marker and change once they appear
    frame = batch.BatchItem("f", "frame", {"color": str(tmp_path / "c.png"),
                                      "depth": str(tmp_path / "d.png"), "depth_scale": 1.0,
                                      "intrinsics": str(tmp_path / "i.json")})
    h3 = batch.item_hash(frame)
    (tmp_path / "c.png").write_bytes(b"x")
    assert batch.item_hash(frame) != h3
