"""PNG and EXR files, read back with independent decoders (pypng's Reader, OpenEXR's File)."""

import numpy as np
import OpenEXR
import png
import pytest

from skinwrinkles.io.output import (exr_bytes, png_bytes, save_exr, save_png8, save_png16,
                                    to_uint16, to_uint8)


def read_png(path):
    w, h, rows, info = png.Reader(filename=str(path)).read()
    a = np.vstack([np.asarray(r) for r in rows]).reshape(h, w, info["planes"])
    return a, info


def images(seed=0):
    rng = np.random.default_rng(seed)
    yield rng.random((7, 11))                          # grey, odd sizes
    yield rng.random((5, 9, 3))                        # RGB
    yield np.linspace(0, 1, 64 * 3).reshape(8, 8, 3)   # exact 0 and 1 included


@pytest.mark.parametrize("k", range(3))
def test_png16_reads_back_as_16_bit_with_the_same_values(tmp_path, k):
    img = list(images())[k]
    p = save_png16(tmp_path / "x.png", img)
    a, info = read_png(p)
    assert info["bitdepth"] == 16 and not info["alpha"]
    assert info["greyscale"] == (img.ndim == 2)
    np.testing.assert_array_equal(a.reshape(img.shape), to_uint16(img))


def test_png8_reads_back_with_the_same_values(tmp_path):
    for img in images(1):
        a, info = read_png(save_png8(tmp_path / "x.png", img))
        assert info["bitdepth"] == 8
        np.testing.assert_array_equal(a.reshape(img.shape), to_uint8(img))
    rgba = (np.arange(4 * 3 * 4) % 256).astype(np.uint8).reshape(4, 3, 4)
    a, info = read_png(save_png8(tmp_path / "y.png", rgba))
    assert info["alpha"] and a.shape == (4, 3, 4)
    np.testing.assert_array_equal(a, rgba)


@pytest.mark.parametrize("k", range(3))
def test_exr_reads_back_as_the_same_float32(tmp_path, k):
    img = list(images(2))[k]
    p = save_exr(tmp_path / "x.exr", img)
    f = OpenEXR.File(str(p), separate_channels=True)
    ch = {name: c.pixels for name, c in f.channels().items()}
    if img.ndim == 2:
        assert set(ch) == {"Y"}
        got = ch["Y"]
    else:
        assert set(ch) == {"R", "G", "B"}
        got = np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, img.astype(np.float32))
    assert p.read_bytes() == exr_bytes(img)


def test_same_image_same_bytes():
    for img in images(3):
        assert png_bytes(to_uint16(img)) == png_bytes(to_uint16(img.copy()))
        assert exr_bytes(img) == exr_bytes(img.copy())


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError):
        png_bytes(np.zeros((4, 4), np.float64))
    with pytest.raises(ValueError):
        png_bytes(np.zeros((4, 4, 5), np.uint8))
    with pytest.raises(ValueError):
        exr_bytes(np.zeros((4, 4, 2)))
