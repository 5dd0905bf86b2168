"""MERL .binary reader/writer: round trips, strict validation, bin <-> angle conventions."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from sgdstat.cli import main
from sgdstat.data.merl_io import (
    HEADER_BYTES,
    INVALID_STORED,
    MERL_DIMS,
    MERL_SCALE,
    MerlFormatError,
    angles_to_bins,
    bin_angles,
    bin_edges,
    read_merl,
    read_merl_dims,
    write_merl,
)

N_VALID_FULL = 1_111_430
"""Valid samples per channel of a full-grid NBRDF-derived file (horizon-masked)."""


def _stored(dims, seed=0):
    """Stored values with a few invalid (-1) samples, shape (3, *dims)."""
    rng = np.random.default_rng(seed)
    s = rng.lognormal(0.0, 2.0, size=(3, *dims))
    s[rng.random(s.shape) < 0.1] = INVALID_STORED
    return s


def _raw_file(path, dims, payload: bytes) -> None:
    path.write_bytes(np.asarray(dims, dtype="<i4").tobytes() + payload)


@pytest.mark.parametrize("dims", [MERL_DIMS, (8, 6, 12)])
def test_stored_round_trip_is_byte_identical(tmp_path, dims):
    src = tmp_path / "a.binary"
    stored = _stored(dims)
    # independent writer: the layout written by hand
    _raw_file(src, dims, stored.astype("<f8").tobytes())
    back = read_merl(src, scaled=False)
    assert back.shape == (3, *dims)
    dst = tmp_path / "b.binary"
    write_merl(dst, back, scaled=False)
    assert dst.read_bytes() == src.read_bytes()


def test_scaled_read_applies_channel_scales_and_keeps_invalid(tmp_path):
    dims = (4, 3, 5)
    stored = _stored(dims, seed=1)
    path = tmp_path / "s.binary"
    _raw_file(path, dims, stored.astype("<f8").tobytes())
    brdf = read_merl(path)
    scales = (1 / 1500, 1.15 / 1500, 1.66 / 1500)
    for c in range(3):
        valid = stored[c] >= 0
        np.testing.assert_array_equal(brdf[c][valid], stored[c][valid] * scales[c])
        np.testing.assert_array_equal(brdf[c][~valid], INVALID_STORED)
    # the scaled round trip returns to the stored values within two ulp
    out = tmp_path / "t.binary"
    write_merl(out, brdf)
    again = read_merl(out, scaled=False)
    np.testing.assert_allclose(again, stored, rtol=4.5e-16, atol=0)


def test_layout_is_channel_major_theta_h_theta_d_phi_d(tmp_path):
    dims = (2, 3, 4)
    path = tmp_path / "l.binary"
    payload = np.arange(3 * 24, dtype="<f8")
    _raw_file(path, dims, payload.tobytes())
    s = read_merl(path, scaled=False)
    # flat index = ((c * nth + i) * ntd + j) * npd + k
    assert s[1, 1, 2, 3] == ((1 * 2 + 1) * 3 + 2) * 4 + 3
    assert s[2, 0, 1, 0] == ((2 * 2 + 0) * 3 + 1) * 4 + 0
    assert read_merl_dims(path) == dims


def test_scale_constants():
    np.testing.assert_array_equal(MERL_SCALE, [1 / 1500, 1.15 / 1500, 1.66 / 1500])


# --------------------------------------------------------------------------- malformed
def _good_payload(dims):
    return np.ones(3 * int(np.prod(dims)), dtype="<f8")


MALFORMED = {
    "empty": (lambda p: p.write_bytes(b""), "empty"),
    "short header": (lambda p: p.write_bytes(b"\x5a\x00\x00"), "shorter than the 12-byte header"),
    "text file": (lambda p: p.write_text("this is not a MERL file at all\n"), "not a MERL"),
    "truncated": (
        lambda p: _raw_file(p, (2, 3, 4), _good_payload((2, 3, 4)).tobytes()[:-8]),
        "shorter than its header implies",
    ),
    "trailing bytes": (
        lambda p: _raw_file(p, (2, 3, 4), _good_payload((2, 3, 4)).tobytes() + b"\0" * 8),
        "longer than its header implies",
    ),
    "zero dim": (lambda p: _raw_file(p, (0, 3, 4), b""), "non-positive dims"),
    "negative dim": (lambda p: _raw_file(p, (90, -90, 180), b"\0" * 64), "non-positive dims"),
    "overflow": (lambda p: _raw_file(p, (2**31 - 1, 2**31 - 1, 2**31 - 1), b""), "overflow"),
    "nan": (
        lambda p: _raw_file(
            p, (2, 3, 4), np.where(np.arange(72) == 30, np.nan, 1.0).astype("<f8").tobytes()
        ),
        "non-finite",
    ),
    "inf": (
        lambda p: _raw_file(
            p, (2, 3, 4), np.where(np.arange(72) == 5, -np.inf, 1.0).astype("<f8").tobytes()
        ),
        "non-finite",
    ),
    "invalid channel": (
        lambda p: _raw_file(
            p, (2, 3, 4), np.where(np.arange(72) >= 48, -1.0, 1.0).astype("<f8").tobytes()
        ),
        "channel 2 has no valid",
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_file_raises_naming_file_and_fault(tmp_path, capsys, case):
    make, fault = MALFORMED[case]
    path = tmp_path / f"bad-{case.replace(' ', '_')}.binary"
    make(path)
    with pytest.raises(MerlFormatError) as info:
        read_merl(path)
    msg = str(info.value)
    assert path.name in msg
    assert fault in msg
    assert "\n" not in msg
    # the console script reports it as one line on stderr and exits non-zero
    capsys.readouterr()
    assert main(["inspect", str(path)]) == 1
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err == f"sgdstat inspect: error: {msg}\n"


def test_nan_message_locates_first_bad_bin(tmp_path):
    path = tmp_path / "nan.binary"
    MALFORMED["nan"][0](path)
    # flat 30 = channel 1 (24 values per channel), in-channel flat 6 = (0, 1, 2)
    with pytest.raises(MerlFormatError, match=r"channel 1 \(first at bin \(0, 1, 2\)\)"):
        read_merl(path)


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_merl(tmp_path / "nope.binary")


def test_writer_rejects_bad_arrays(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        write_merl(tmp_path / "x.binary", np.ones((2, 3, 3, 3)))
    with pytest.raises(ValueError, match="non-positive dims"):
        write_merl(tmp_path / "x.binary", np.ones((3, 2, 0, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        write_merl(tmp_path / "x.binary", np.full((3, 2, 2, 2), np.nan))
    assert not (tmp_path / "x.binary").exists()


# --------------------------------------------------------------------------- conventions
def test_bin_angles_hand_computed():
    th, td, pd = bin_angles(MERL_DIMS)
    assert th.shape == (90,) and td.shape == (90,) and pd.shape == (180,)
    deg = np.pi / 180
    # theta_h: (i / 90)^2 * 90 degrees
    assert th[0] == 0.0
    assert th[9] == pytest.approx(0.9 * deg, rel=1e-15)  # (9/90)^2 * 90 = 0.9 deg
    assert th[45] == pytest.approx(22.5 * deg, rel=1e-15)  # (1/2)^2 * 90
    assert th[89] == pytest.approx((89 / 90) ** 2 * 90 * deg, rel=1e-15)
    # theta_d: one degree per bin; phi_d: one degree per bin over [0, 180)
    assert td[30] == pytest.approx(30 * deg, rel=1e-15)
    assert td[89] == pytest.approx(89 * deg, rel=1e-15)
    assert pd[90] == pytest.approx(np.pi / 2, rel=1e-15)
    assert pd[179] == pytest.approx(179 * deg, rel=1e-15)
    # reduced grid uses the same formulas
    th, td, pd = bin_angles((10, 5, 8))
    assert th[5] == pytest.approx(np.pi / 8, rel=1e-15)
    assert td[1] == pytest.approx(np.pi / 10, rel=1e-15)
    assert pd[2] == pytest.approx(np.pi / 4, rel=1e-15)


def test_bin_edges_start_at_bin_angles_and_close_the_range():
    for dims in (MERL_DIMS, (7, 5, 3)):
        edges = bin_edges(dims)
        for e, a, top in zip(edges, bin_angles(dims), (np.pi / 2, np.pi / 2, np.pi), strict=True):
            np.testing.assert_array_equal(e[:-1], a)
            assert e[-1] == pytest.approx(top, rel=1e-15)


def test_angles_to_bins_inverts_bin_angles_and_folds_phi_d():
    dims = MERL_DIMS
    eth, etd, epd = bin_edges(dims)
    # the centre of each cell maps back to its index
    i, _, _ = angles_to_bins(0.5 * (eth[:-1] + eth[1:]), 0.0, 0.0, dims)
    np.testing.assert_array_equal(i, np.arange(90))
    _, j, k = angles_to_bins(0.0, 0.5 * (etd[:-1] + etd[1:]), 0.5 * (epd[:90] + epd[1:91]), dims)
    np.testing.assert_array_equal(j, np.arange(90))
    np.testing.assert_array_equal(k, np.arange(90))
    # hand-computed: sqrt(10.2 / 90) * 90 = 30.30 -> 30; 45.5 deg -> 45; 200.5 - 180 -> 20
    deg = np.pi / 180
    i, j, k = angles_to_bins(10.2 * deg, 45.5 * deg, 200.5 * deg, dims)
    assert (int(i), int(j), int(k)) == (30, 45, 20)
    # phi_d and phi_d + pi share a bin; out-of-range angles are clipped
    assert int(angles_to_bins(0, 0, -0.5 * deg, dims)[2]) == 179
    assert int(angles_to_bins(np.pi / 2, np.pi / 2, 0, dims)[0]) == 89


# --------------------------------------------------------------------------- NBRDF data
def test_nbrdf_file_reads_with_expected_valid_count(nbrdf_merl_dir):
    path = nbrdf_merl_dir("red-plastic")
    assert read_merl_dims(path) == MERL_DIMS
    assert path.stat().st_size == HEADER_BYTES + 3 * 90 * 90 * 180 * 8
    brdf = read_merl(path)
    for c in range(3):
        assert np.count_nonzero(brdf[c] >= 0) == N_VALID_FULL
    # the converter's own reader agrees with ours (values in 1/sr, invalid negative)
    ref, _ = nbrdf_merl_dir._tool.read_merl(str(path))
    valid = brdf >= 0
    np.testing.assert_array_equal(brdf[valid], ref[valid])


def test_nbrdf_file_rewrites_byte_identical(nbrdf_merl_dir, tmp_path):
    for dims in (None, (16, 12, 24)):
        path = nbrdf_merl_dir("red-plastic", dims)
        copy = tmp_path / "copy.binary"
        write_merl(copy, read_merl(path, scaled=False), scaled=False)
        assert copy.read_bytes() == path.read_bytes()


def test_reading_uses_at_most_three_times_the_file_size(nbrdf_merl_dir):
    path = nbrdf_merl_dir("red-plastic")
    size = path.stat().st_size
    tracemalloc.start()
    try:
        read_merl(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= 3 * size
