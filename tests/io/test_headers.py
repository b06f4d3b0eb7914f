"""Tests of pcseg.io.headers: image sizes from file headers, the --max-pixels limit."""

import struct
import time
import zlib

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import read_color, read_depth, read_depth_raw
from pcseg.io.headers import (
    DEFAULT_MAX_PIXELS,
    check_image_size,
    image_size,
    max_pixels,
    pixel_limit,
)
from pcseg.pipeline.options import MAX_PIXELS, options_of
from tests.helpers import NYU, SAMPLES


def png_header(width, height, bit_depth=8, color_type=2):
    """A PNG declaring width x height, with almost no pixel data (cheap to write)."""
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(b"\0" * 4096)) + chunk(b"IEND", b""))


@pytest.mark.parametrize("ext", [".png", ".jpg", ".ppm", ".pgm", ".bmp", ".tiff"])
def test_size_from_the_header_matches_the_decoder(tmp_path, ext):
    img = np.random.default_rng(0).integers(0, 255, (37, 53, 3), dtype=np.uint8)
    if ext == ".pgm":
        img = img[:, :, 0]
    path = tmp_path / f"x{ext}"
    path.write_bytes(cv2.imencode(ext, img)[1].tobytes())
    assert image_size(path) == (53, 37)


def test_progressive_jpeg_npy_and_real_files(tmp_path):
    img = np.zeros((20, 30, 3), np.uint8)
    ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    (tmp_path / "p.jpg").write_bytes(data.tobytes())
    assert image_size(tmp_path / "p.jpg") == (30, 20)
    np.save(tmp_path / "d.npy", np.zeros((7, 9), np.float32))
    assert image_size(tmp_path / "d.npy") == (9, 7)
    assert image_size(NYU / "rgb.png") == (640, 480)
    for path in sorted((SAMPLES / "sevenscenes_3").glob("*.color.*"))[:1]:
        assert image_size(path) == (640, 480)


@pytest.mark.parametrize("data", [b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff", b"P5\n",
                                  b"BM", b"II*\x00\xff\xff\xff\xff", b"\x93NUMPY\x01\x00",
                                  b"not an image at all", b"\xff\xd8" + b"\xff\x01" * 20000])
def test_short_or_unknown_headers_are_left_to_the_decoder(tmp_path, data):
    (tmp_path / "x.bin").write_bytes(data)
    assert image_size(tmp_path / "x.bin") is None


def test_a_huge_declared_image_is_refused_before_decoding(tmp_path):
    path = tmp_path / "huge.png"
    path.write_bytes(png_header(30000, 30000))
    assert path.stat().st_size < 10000
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="declares 30000x30000 = 900,000,000 pixels; the "
                                         "limit is 40,000,000"):
        read_color(path)
    assert time.perf_counter() - t0 < 1.0
    path16 = tmp_path / "huge16.png"
    path16.write_bytes(png_header(20000, 20000, 16, 0))
    for read in (read_depth_raw, read_depth):
        with pytest.raises(InputError, match="--max-pixels"):
            read(path16)


def test_pixel_limit_is_the_option_and_can_be_changed(tmp_path):
    assert DEFAULT_MAX_PIXELS == MAX_PIXELS == options_of("label")["max_pixels"].default
    assert max_pixels() == DEFAULT_MAX_PIXELS
    with pixel_limit(640 * 480 - 1):
        with pytest.raises(InputError, match="limit is 307,199"):
            read_color(NYU / "rgb.png")
        np.save(tmp_path / "d.npy", np.ones((480, 640), np.float32))
        with pytest.raises(InputError, match="declares 640x480"):
            read_depth(tmp_path / "d.npy", depth_scale=1.0)
    assert max_pixels() == DEFAULT_MAX_PIXELS
    assert read_color(NYU / "rgb.png").shape == (480, 640, 3)
    with pytest.raises(InputError, match="max_pixels"):
        with pixel_limit(0):
            pass


def test_zero_size_header(tmp_path):
    (tmp_path / "z.png").write_bytes(png_header(0, 480))
    with pytest.raises(InputError, match="size of 0x480"):
        check_image_size(tmp_path / "z.png", "color")
