"""Tests of pcseg.io.images: colour and depth files, stored depth samples to metres."""

import warnings

import cv2
import numpy as np
import pytest

from pcseg.io import read_color, read_depth
from tests.helpers import NYU, SAMPLES

SEVEN = SAMPLES / "sevenscenes_3"


def test_depth_formats_agree(tmp_path):
    raw = cv2.imread(str(NYU / "depth_filled.png"), cv2.IMREAD_UNCHANGED)
    d_png = read_depth(NYU / "depth_filled.png", depth_scale=10000)
    np.save(tmp_path / "d.npy", raw.astype(np.float32) / 10000)
    d_npy = read_depth(tmp_path / "d.npy", depth_scale=1.0)
    cv2.imwrite(str(tmp_path / "d.pgm"), raw)
    d_pgm = read_depth(tmp_path / "d.pgm", depth_scale=10000)
    np.testing.assert_allclose(d_png, d_npy, atol=1e-6)
    np.testing.assert_array_equal(d_png, d_pgm)
    swapped = raw.byteswap()
    cv2.imwrite(str(tmp_path / "le.pgm"), swapped)
    np.testing.assert_array_equal(read_depth(tmp_path / "le.pgm", 10000, byteswap=True), d_png)


def test_color_formats(tmp_path):
    c = read_color(NYU / "rgb.png")
    cv2.imwrite(str(tmp_path / "c.ppm"), cv2.cvtColor(c, cv2.COLOR_RGB2BGR))
    np.testing.assert_array_equal(read_color(tmp_path / "c.ppm"), c)
    cv2.imwrite(str(tmp_path / "g.png"), c[:, :, 0])
    assert read_color(tmp_path / "g.png").shape == (480, 640, 3)


def _color_as_before(path):
    """read_color's pixels the long way: decoded as stored, then BGR -> RGB (or grey x 3)."""
    img = cv2.imdecode(np.fromfile(str(path), np.uint8), cv2.IMREAD_UNCHANGED)
    return np.repeat(img[:, :, None], 3, axis=2) if img.ndim == 2 else \
        cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def test_jpeg_decoded_straight_to_rgb_is_the_same_image(tmp_path):
    """JPEGs of 1 or 3 components decode into RGB directly; the pixels are those of the
    decode-then-convert path, for every chroma subsampling, progressive or not, grey, and
    a JPEG under a .png name (the content decides)."""
    from pcseg.io.headers import jpeg_components
    c = read_color(NYU / "rgb.png")[:-3, :-5]
    bgr = cv2.cvtColor(c, cv2.COLOR_RGB2BGR)
    files = sorted(SEVEN.glob("*.color.jpg"))
    for samp in (cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422,
                 cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444):
        for prog in (0, 1):
            path = tmp_path / f"c{samp}_{prog}.jpg"
            cv2.imwrite(str(path), bgr, [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, samp,
                                         cv2.IMWRITE_JPEG_PROGRESSIVE, prog])
            files.append(path)
    cv2.imwrite(str(tmp_path / "g.jpg"), c[:, :, 1])
    (tmp_path / "j.png").write_bytes((tmp_path / "g.jpg").read_bytes())
    files += [tmp_path / "g.jpg", tmp_path / "j.png"]
    for path in files:
        got = read_color(path)
        assert got.dtype == np.uint8 and got.ndim == 3 and got.flags.c_contiguous
        np.testing.assert_array_equal(got, _color_as_before(path))
    assert jpeg_components((tmp_path / "g.jpg").read_bytes()) == 1
    assert jpeg_components(files[0].read_bytes()) == 3
    assert jpeg_components((NYU / "rgb.png").read_bytes()) is None
    assert jpeg_components(b"\xff\xd8\xff") is None


def test_invalid_depth_sentinels_are_holes(tmp_path):
    import pytest

    from pcseg.errors import InputError
    from pcseg.io.images import depth_to_metres, invalid_depth_values
    raw = np.full((4, 5), 20000, np.uint16)
    raw[0, 0], raw[1, 1], raw[2, 2] = 65535, 0, 60000
    cv2.imwrite(str(tmp_path / "d.png"), raw)
    # 65535 in 0.1 mm is 6.55 m, inside depth_max_m: a hole only because it is a sentinel.
    d = read_depth(tmp_path / "d.png", depth_scale=10000)
    assert d[0, 0] == 0 and d[1, 1] == 0 and d[2, 2] == np.float32(6.0)
    assert (d > 0).sum() == 18
    d = depth_to_metres(raw, 10000, invalid_values=invalid_depth_values("65535, 60000"))
    assert d[2, 2] == 0 and (d > 0).sum() == 17
    assert depth_to_metres(raw, 10000, depth_max_m=5.0)[2, 2] == 0  # beyond depth_max_m
    assert invalid_depth_values(None) == (0.0, 65535.0)
    assert invalid_depth_values("2047") == (0.0, 2047.0)
    with pytest.raises(InputError, match="0,65535"):
        invalid_depth_values("a,b")


def test_decoder_messages_go_into_the_one_error(tmp_path, capfd):
    """libpng prints on fd 2 by itself; that text belongs in the error, not beside it."""
    import pytest

    from pcseg.errors import InputError
    raw = bytearray((NYU / "depth_filled.png").read_bytes())
    rng = np.random.default_rng(0)
    messages = 0
    for _ in range(10):
        bad = bytearray(raw)
        for _ in range(8):
            bad[int(rng.integers(100, len(bad)))] = int(rng.integers(0, 256))
        (tmp_path / "d.png").write_bytes(bytes(bad))
        try:
            read_depth(tmp_path / "d.png", 10000)
        except InputError as exc:
            messages += "libpng" in str(exc)
    assert messages > 0
    assert "libpng" not in capfd.readouterr().err
    with pytest.raises(InputError, match="could not be decoded"):
        (tmp_path / "c.png").write_bytes(raw[:3000])
        read_color(tmp_path / "c.png")


def test_float64_depth_beyond_float32_is_refused_in_words(tmp_path):
    import warnings

    import pytest

    from pcseg.errors import InputError

    depth = np.full((4, 5), 2.0)
    depth[1, 2] = 1e300  # inf once cast to float32
    np.save(tmp_path / "d.npy", depth)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "overflow encountered in cast" on the way
        with pytest.raises(InputError, match="1 values beyond float32's range .up to 1e"):
            read_depth(tmp_path / "d.npy", depth_scale=1.0)
    depth[1, 2] = 3.0e38  # within float32: read as a (far) depth
    np.save(tmp_path / "d.npy", depth)
    assert read_depth(tmp_path / "d.npy", depth_scale=1.0)[0, 0] == 2.0


def test_small_unsigned_depth_converts_as_the_general_path():
    """8- and 16-bit samples take a shorter path to metres: the same bits as the general
    one (the same samples as float64), at any scale, range and set of sentinels."""
    from pcseg.io.images import depth_to_metres

    rng = np.random.default_rng(3)
    for dtype in (np.uint16, np.uint8):
        top = np.iinfo(dtype).max
        raw = rng.integers(0, top + 1, (48, 64)).astype(dtype)
        raw[:4], raw[4:8] = top, 0
        for scale in (1000.0, 5000.0, 1.0, 0.01, 7.3, 1e30):
            for depth_max in (10.0, 0.5, 1e9, 1e300):
                for invalid in ((0.0, 65535.0), (0.0,), (0.0, 255.0, 1234.0, 12.5, 1e6)):
                    try:
                        want = depth_to_metres(raw.astype(np.float64), scale, depth_max,
                                               invalid_values=invalid)
                    except Exception as exc:  # noqa: BLE001 - the same refusal expected
                        with pytest.raises(type(exc)):
                            depth_to_metres(raw, scale, depth_max, invalid_values=invalid)
                        continue
                    with warnings.catch_warnings():  # no overflow warning either
                        warnings.simplefilter("error")
                        got = depth_to_metres(raw, scale, depth_max, invalid_values=invalid)
                    assert got.dtype == np.float32
                    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


def test_decoder_messages_of_one_decode_do_not_reach_the_next(tmp_path, capfd):
    """The capture file is reused: each failed decode reports its own codec text, and a
    good decode after a bad one reads as before, with nothing left on stderr."""
    from pcseg.errors import InputError

    good = (NYU / "depth_filled.png").read_bytes()
    (tmp_path / "bad.png").write_bytes(good[:3000])
    errors = []
    for _ in range(3):
        with pytest.raises(InputError) as info:
            read_depth(tmp_path / "bad.png", 10000)
        errors.append(str(info.value))
        assert read_depth(NYU / "depth_filled.png", 10000).shape == (480, 640)
    assert errors[0] == errors[1] == errors[2] and "could not be decoded" in errors[0]
    assert "libpng" not in capfd.readouterr().err
