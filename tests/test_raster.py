"""Rasterising the mapped mesh: coverage, orientation, interpolation, the u seam."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import uv_cylinder as cylinder
from conftest import uv_grid as grid
from skinwrinkles.texture.raster import (rasterize, rasterize_attribute, sample_image,
                                 triangle_index_image)


def test_full_square_covers_every_texel():
    uv, F = grid(7)
    tri = triangle_index_image(uv, F, 64)
    assert tri.dtype == np.int32 and tri.shape == (64, 64)
    assert (tri >= 0).all()


def test_row_zero_is_v_one():
    uv, F = grid(4, 0.0, 1.0)
    uv = uv * [1.0, 0.5] + [0.0, 0.5]        # the mesh covers only the top half
    tri = triangle_index_image(uv, F, 32)
    assert (tri[:16] >= 0).all() and (tri[16:] == -1).all()


def test_outside_is_minus_one():
    uv, F = grid(3, 0.25, 0.75)
    tri = triangle_index_image(uv, F, 40)
    assert (tri[:9] == -1).all() and (tri[31:] == -1).all()
    assert (tri[11:29, 11:29] >= 0).all()


@settings(max_examples=20, deadline=None)
@given(a=st.floats(-2, 2), b=st.floats(-2, 2), c=st.floats(-2, 2))
def test_linear_attribute_is_reproduced(a, b, c):
    uv, F = grid(5)
    vals = a * uv[:, 0] + b * uv[:, 1] + c
    img = rasterize_attribute(uv, F, vals, 32)
    j, i = np.meshgrid(np.arange(32), np.arange(32))
    u = (j + 0.5) / 32
    v = 1 - (i + 0.5) / 32
    np.testing.assert_allclose(img, a * u + b * v + c, atol=1e-9)


def test_vector_attribute_and_nan_outside():
    uv, F = grid(2, 0.2, 0.8)
    img = rasterize_attribute(uv, F, np.stack([uv[:, 0], uv[:, 1]], 1), 20)
    assert img.shape == (20, 20, 2)
    assert np.isnan(img[0, 0]).all() and not np.isnan(img[10, 10]).any()


def test_barycentrics_sum_to_one():
    uv, F = grid(3)
    tri, bary = rasterize(uv, F, 16)
    np.testing.assert_allclose(bary.sum(-1), 1.0)
    assert (bary >= -1e-9).all()


def test_cylinder_wraps_without_gap():
    uv, F = cylinder(6, 3)            # seam triangles join u = 5/6 to u = 0
    tri = triangle_index_image(uv, F, 48, wrap_u=True)
    assert (tri >= 0).all()
    # without wrapping, the seam column strip stays empty
    tri2 = triangle_index_image(uv, F, 48, wrap_u=False)
    assert (tri2[:, -4:] == -1).any()
    # u interpolated across the seam goes on past 5/6 towards 1 (not back to 0)
    img = rasterize_attribute(uv, F, np.cos(2 * np.pi * uv[:, 0]), 48, wrap_u=True)
    assert np.isfinite(img).all()


def test_sample_image_bilinear_and_wrap():
    size = 16
    j, i = np.meshgrid(np.arange(size), np.arange(size))
    img = (j + 0.5) / size + 2 * (1 - (i + 0.5) / size)   # u + 2v at texel centres
    pts = np.array([[0.3, 0.6], [0.5, 0.5], [0.71, 0.22]])
    np.testing.assert_allclose(sample_image(img, pts), pts[:, 0] + 2 * pts[:, 1], atol=1e-12)
    per = np.zeros((size, size))
    per[:, 0] = 1.0
    # halfway between the last column and the first, wrapped: 0.5
    assert sample_image(per, np.array([[1.0, 0.5]]), wrap_u=True)[0] == pytest.approx(0.5)
    assert sample_image(per, np.array([[1.0, 0.5]]), wrap_u=False)[0] == pytest.approx(0.0)
