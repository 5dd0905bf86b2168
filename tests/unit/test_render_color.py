"""Tests of sgdstat.render.color: sRGB curve, tone mapping, exposure, CIELAB, CIEDE2000."""

import numpy as np
import pytest
from skimage import color as skcolor

from sgdstat.render.color import (
    SRGB_LUMINANCE,
    delta_e_ciede2000,
    luminance,
    reinhard_exposure,
    rgb_to_lab,
    srgb_decode,
    srgb_encode,
    to_display,
    tonemap,
)

# Sharma, Wu & Dalal (2005), Color Res. Appl. 30(1) 21-30, Table 1: pairs 1, 4, 7, 9, 11,
# 13, 15, 17, 19, 25, 29, 33, 34 (L1, a1, b1, L2, a2, b2, Delta E00 to 4 decimals).
SHARMA_PAIRS = np.array(
    [
        [50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425],
        [50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461],
        [50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492],
        [50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030],
        [60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644],
        [22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373],
        [6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377],
        [2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082],
    ]
)


def _rgb_to_xyz_from_primaries():
    """Linear sRGB -> XYZ from the sRGB primaries (IEC 61966-2-1) and the D65 white point.

    The white is the tabulated D65 XYZ (0.95047, 1, 1.08883) (ASTM E308), which is the one
    scikit-image normalises CIELAB with.
    """
    xy = np.array([[0.64, 0.33], [0.30, 0.60], [0.15, 0.06]])
    prim = np.stack([xy[:, 0] / xy[:, 1], np.ones(3), (1 - xy[:, 0] - xy[:, 1]) / xy[:, 1]])
    white = np.array([0.95047, 1.0, 1.08883])
    return prim * np.linalg.solve(prim, white)


SRGB_TO_XYZ = _rgb_to_xyz_from_primaries()


def test_ciede2000_reproduces_sharma_table():
    de = delta_e_ciede2000(SHARMA_PAIRS[:, 0:3], SHARMA_PAIRS[:, 3:6])
    np.testing.assert_allclose(de, SHARMA_PAIRS[:, 6], rtol=0, atol=5e-5)


def test_ciede2000_is_symmetric_on_sharma_pairs():
    a, b = SHARMA_PAIRS[:, 0:3], SHARMA_PAIRS[:, 3:6]
    np.testing.assert_allclose(delta_e_ciede2000(a, b), delta_e_ciede2000(b, a), rtol=0, atol=1e-12)


def test_delta_e_of_an_image_with_itself_is_zero():
    rng = np.random.default_rng(3)
    img = rng.random((8, 9, 3))
    lab = rgb_to_lab(img)
    assert np.all(delta_e_ciede2000(lab, lab) == 0.0)


def test_srgb_curve_round_trip_and_breakpoint_continuity():
    x = np.linspace(0, 1, 10001)
    np.testing.assert_allclose(srgb_decode(srgb_encode(x)), x, rtol=0, atol=1e-12)
    lo, hi = srgb_encode(np.array([0.0031308, np.nextafter(0.0031308, 1)]))
    assert abs(hi - lo) < 1e-6
    assert srgb_encode(1.0) == pytest.approx(1.0, abs=1e-12)
    assert srgb_encode(-0.5) == 0.0 and srgb_encode(2.0) == pytest.approx(1.0)


def test_srgb_encode_matches_skimage_linearisation():
    rng = np.random.default_rng(4)
    lin = rng.random((50, 3))
    xyz_skimage = skcolor.rgb2xyz(srgb_encode(lin)[None])[0]
    # the two matrices agree to ~1e-4 (rounding of the primaries); a wrong transfer curve
    # (e.g. a pure 2.2 gamma) differs by ~1e-2
    np.testing.assert_allclose(xyz_skimage, lin @ SRGB_TO_XYZ.T, rtol=0, atol=3e-4)


def test_luminance_weights_are_the_xyz_y_row():
    np.testing.assert_allclose(SRGB_LUMINANCE, SRGB_TO_XYZ[1], rtol=0, atol=1e-4)
    assert luminance([1.0, 1.0, 1.0]) == pytest.approx(1.0, abs=1e-12)


def test_reinhard_maps_luminance_and_keeps_channel_ratios():
    rgb = np.array([[0.2, 0.3, 0.1], [0.02, 0.01, 0.015]])
    exposure = 1.7
    out = tonemap(rgb, exposure)
    y = exposure * (rgb @ SRGB_LUMINANCE)
    np.testing.assert_allclose(out @ SRGB_LUMINANCE, y / (1 + y), rtol=1e-12)
    np.testing.assert_allclose(out / out[:, :1], rgb / rgb[:, :1], rtol=1e-12)


def test_tonemap_clip_operator_and_bounds():
    rgb = np.array([[0.5, 2.0, -1.0]])
    np.testing.assert_array_equal(tonemap(rgb, 1.0, operator="clip"), [[0.5, 1.0, 0.0]])
    big = tonemap(np.full((4, 3), 1e6), 1.0)
    assert np.all((big >= 0) & (big <= 1))


@pytest.mark.parametrize("kwargs", [dict(operator="aces"), dict(exposure=0.0), dict(exposure=-1.0)])
def test_tonemap_rejects_bad_arguments(kwargs):
    args = dict(exposure=1.0) | kwargs
    with pytest.raises(ValueError):
        tonemap(np.ones((2, 3)), args.pop("exposure"), **args)


def test_reinhard_exposure_of_uniform_image_hits_the_key():
    img = np.full((5, 5, 3), 0.37)
    exposure = reinhard_exposure(img, key=0.18, eps=0.0)
    assert exposure * 0.37 == pytest.approx(0.18, rel=1e-12)


def test_reinhard_exposure_uses_only_masked_pixels():
    img = np.zeros((4, 4, 3))
    img[:2] = 0.5
    mask = np.zeros((4, 4), bool)
    mask[:2] = True
    assert reinhard_exposure(img, mask, eps=0.0) == pytest.approx(0.18 / 0.5, rel=1e-12)
    with pytest.raises(ValueError):
        reinhard_exposure(img, np.zeros((4, 4), bool))


def test_to_display_is_tonemap_then_srgb():
    rng = np.random.default_rng(5)
    rgb = rng.random((6, 3)) * 3
    np.testing.assert_allclose(to_display(rgb, 0.8), srgb_encode(tonemap(rgb, 0.8)), rtol=0, atol=0)
