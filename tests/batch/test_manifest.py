"""``pcseg batch`` manifests: keys from the declared options, kinds, defaults, bad input."""

import json

import pytest

from pcseg import batch
from pcseg.errors import InputError


def write_jsonl(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_csv_manifest_relative_paths_kinds_and_argv(tmp_path):
    (tmp_path / "data").mkdir()
    m = tmp_path / "jobs.csv"
    m.write_text("# a comment line\n"
                 "ID,Kind,input,color,depth,intrinsics,depth-scale,segments,no_render,clique\n"
                 "kitchen,,seq/a,,,,,4,true,same-pixel\n"
                 ",frame,,data/rgb.png,data/d.png,data/cam.json,10000,,no,\n"
                 "\n")
    items = batch.read_manifest(m)
    assert [i.kind for i in items] == ["sequence", "frame"]
    seq, frame = items
    assert seq.id == "kitchen" and seq.options["input"] == str(tmp_path / "seq" / "a")
    assert seq.options["segments"] == 4 and seq.options["no_render"] is True
    assert seq.argv("o") == [str(tmp_path / "seq" / "a"), "--clique=same-pixel", "--no-render",
                             "--segments=4", "--no-progress", "--out", "o"]
    assert frame.id.startswith("rgb-") and len(frame.id) == len("rgb-") + 8
    assert "no_render" not in frame.options  # false flags are the default
    assert frame.argv() == ["--color=" + str(tmp_path / "data" / "rgb.png"),
                            "--depth=" + str(tmp_path / "data" / "d.png"),
                            "--depth-scale=10000.0",
                            "--intrinsics=" + str(tmp_path / "data" / "cam.json")]
    assert frame.app == "label" and seq.app == "sequence"


def test_jsonl_manifest_and_defaults(tmp_path):
    m = write_jsonl(tmp_path / "m.jsonl", [
        {"id": "a", "input": "s", "segments": 7},
        {"id": "b", "color": "c.png", "depth": "d.png", "fx": 525, "fy": 525, "cx": 319.5,
         "cy": 239.5, "depth_scale": "5000", "beta": 0.5, "labels": None}])
    items = batch.read_manifest(m, defaults=batch.parse_defaults(
        ["segments=3", "no-render=yes", "clique=none", "per_region=1"]))
    a, b = items
    assert a.options["segments"] == 7 and a.options["clique"] == "none" and a.options["no_render"]
    assert "per_region" not in a.options  # a frame-only option
    assert b.options["segments"] == 3 and b.options["per_region"] is True
    assert "clique" not in b.options and "labels" not in b.options
    assert "--beta=0.5" in b.argv()
    # a JSON array works too
    (tmp_path / "m.json").write_text(json.dumps([{"input": "s"}]))
    assert batch.read_manifest(tmp_path / "m.json")[0].kind == "sequence"


@pytest.mark.parametrize("text, message", [
    ("id,input,segmnts\na,s,3\n",
     "unknown key 'segmnts' for a sequence item; valid keys: id, kind"),
    ("id,input,per_region\na,s,true\n", "(an option of frame items)"),
    ("id,input,solver\na,s,graphcut\n", "unknown solver 'graphcut'; valid choices: icm, expansion"),
    ("id,input,clique\na,s,flow\n", "valid choices: warped, same-pixel, none"),
    ("id,input,format\na,s,kitti\n", "valid choices: auto, tum"),
    ("id,kind,input\na,video,s\n", "unknown kind 'video'; valid choices: frame, sequence"),
    ("id,input,segments\na,s,three\n", "line 2: segments is 'three'; expected an integer"),
    ("id,input,beta\na,s,nan\n", "beta is 'nan'; expected a finite number"),
    # the command line's ranges, from the declared table
    ("id,input,rounds\na,s,1000000000000000000\n", "line 2: --rounds is 10000000000000000"),
    ("id,input,beta\na,s,-1\n", "line 2: --beta is -1.0; expected"),
    ("id,input,no_render\na,s,maybe\n", "expected true or false"),
    ("id,input\na,s\na,t\n", "id 'a' is also used at"),
    ("id,input\n../x,s\n", "id '../x' is not a valid item id"),
    ("id,input\n.hidden,s\n", "is not a valid item id"),
    ("id,color,depth,depth_scale\na,c.png,d.png,1000\n", "needs intrinsics (Open3D JSON) or all"),
    ("id,color,depth,intrinsics\na,c.png,d.png,i.json\n", "missing: depth_scale"),
    ("id,segments\na,3\n", "cannot tell the item's kind"),
    ("id,input,out\na,s,o\n", "unknown key 'out'"),
    ("id,input\na,s,extra\n", "has 3 cells but the header has 2 columns"),
    ("id,input,id\na,s,b\n", "the header repeats column 'id'"),
    ("id,input\n", "lists no items"),
    ("", "has no header row"),
    ('id,input\n"a,s\n', "is not valid CSV"),
])
def test_bad_csv_manifests(tmp_path, text, message):
    m = tmp_path / "m.csv"
    m.write_text(text)
    with pytest.raises(InputError, match=None) as exc:
        batch.read_manifest(m)
    assert message in str(exc.value), str(exc.value)


@pytest.mark.parametrize("text, message", [
    ('{"input": "s"}\n[1, 2]\n', "line 2 is a JSON list; expected an object"),
    ('{"input": "s"\n', "line 1 is not a JSON object"),
    ('{"input": "s", "segments": [3]}\n', "expected a single value, not a list"),
    ('{"input": "s", "segments": true}\n', "expected an integer"),
    ('{"input": "s", "segments": 1e400}\n', "expected an integer"),
    ('{"input": "s", "later_rounds": 100000000}\n', "line 1: --later-rounds is 100000000"),
    ('{"input": "s", "rounds": 1e18}\n', "line 1: --rounds is 1000000000000000000; expected"),
    ('{"input": 5}\n', "input is 5; expected text"),
    ('{"input": "a\\u0000b"}\n', "contains the control character"),
    ('{"input": "s", "Input": "t"}\n', "is given twice"),
    ("[" * 50000 + "\n", "is not a JSON array of objects"),
])
def test_bad_jsonl_manifests(tmp_path, text, message):
    m = tmp_path / "m.jsonl"
    m.write_text(text)
    with pytest.raises(InputError) as exc:
        batch.read_manifest(m)
    assert message in str(exc.value), str(exc.value)


def test_bad_manifest_files_and_set(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        batch.read_manifest(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is not a regular file"):
        batch.read_manifest(tmp_path)
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        batch.read_manifest(tmp_path / "bin.csv")
    with pytest.raises(InputError, match="unknown --set option 'segmnts'; valid choices:"):
        batch.parse_defaults(["segmnts=3"])
    with pytest.raises(InputError, match="is not KEY=VALUE"):
        batch.parse_defaults(["segments"])


def test_manifest_keys_are_the_declared_options():
    from pcseg.pipeline.options import options_of
    keys = batch.manifest_options()
    # every declared option but those the batch sets itself (out, no_progress, overwrite)
    batch_set = {"out", "no_progress", "overwrite"}
    assert set(keys["frame"]) == set(options_of("label")) - batch_set
    assert set(keys["sequence"]) == set(options_of("sequence")) - batch_set
    assert keys["frame"]["depth_scale"].type is float and keys["frame"]["byteswap"].type is bool
    assert keys["sequence"]["input"].flag is None
