"""Downscaled-frame cells: area interpolation, quantisation, objective, search, frame pool."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from torchrl_goexplore.cells import (
    DownscaleCells,
    DynamicDownscaleSearch,
    FramePool,
    area_downscale,
    area_weights,
    downscale_objective,
    quantised_keys,
    summed_area_table,
)


def _brute_area(img: np.ndarray, w: int, h: int) -> np.ndarray:
    """Area average with fractional pixel coverage, pixel by pixel."""
    n_h, n_w = img.shape
    out = np.zeros((h, w))
    for i in range(h):
        y0, y1 = i * n_h / h, (i + 1) * n_h / h
        for j in range(w):
            x0, x1 = j * n_w / w, (j + 1) * n_w / w
            total = 0.0
            for y in range(n_h):
                cy = min(y + 1, y1) - max(y, y0)
                if cy <= 0:
                    continue
                for x in range(n_w):
                    cx = min(x + 1, x1) - max(x, x0)
                    if cx > 0:
                        total += cy * cx * float(img[y, x])
            out[i, j] = total / ((y1 - y0) * (x1 - x0))
    return out


# -- summed-area table and area downscale ------------------------------------------------
def test_summed_area_table():
    frames = torch.randint(0, 256, (3, 7, 5), dtype=torch.uint8)
    sat = summed_area_table(frames)
    assert sat.shape == (3, 8, 6) and sat.dtype == torch.float64
    assert (sat[:, 0] == 0).all() and (sat[:, :, 0] == 0).all()
    f = frames.double()
    assert sat[1, 4, 3] == f[1, :4, :3].sum()
    assert torch.equal(sat[:, -1, -1], f.sum((1, 2)))


@pytest.mark.parametrize(
    ("w", "h", "fx", "fy"), [(40, 42, 4, 5), (16, 21, 10, 10), (1, 1, 160, 210)]
)
def test_area_downscale_integer_factor_is_block_mean(w, h, fx, fy):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (2, 210, 160), dtype=np.uint8)
    got = area_downscale(summed_area_table(torch.from_numpy(frames)), w, h).numpy()
    expected = frames.reshape(2, h, fy, w, fx).astype(np.float64).mean((2, 4))
    assert got.shape == (2, h, w)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_area_downscale_hand_values():
    frames = torch.arange(16, dtype=torch.uint8).reshape(1, 4, 4)
    got = area_downscale(summed_area_table(frames), 2, 2)
    assert got.tolist() == [[[2.5, 4.5], [10.5, 12.5]]]
    # 3 pixels into 2 cells: 1.5 pixels each
    row = torch.tensor([[[0, 30, 90]]], dtype=torch.uint8)
    got = area_downscale(summed_area_table(row), 2, 1)
    np.testing.assert_allclose(got.numpy(), [[[(0 + 0.5 * 30) / 1.5, (0.5 * 30 + 90) / 1.5]]])


@pytest.mark.parametrize(("w", "h"), [(5, 4), (3, 7), (11, 6), (17, 13)])
def test_area_downscale_fractional_matches_brute_force(w, h):
    rng = np.random.default_rng(w * 100 + h)
    img = rng.integers(0, 256, (2, 13, 17), dtype=np.uint8)
    got = area_downscale(summed_area_table(torch.from_numpy(img)), w, h).numpy()
    for k in range(2):
        np.testing.assert_allclose(got[k], _brute_area(img[k], w, h), rtol=0, atol=1e-9)


def test_area_downscale_identity_and_constant():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (1, 21, 16), dtype=np.uint8)
    got = area_downscale(summed_area_table(torch.from_numpy(img)), 16, 21).numpy()
    np.testing.assert_allclose(got, img, atol=1e-9)
    const = torch.full((1, 210, 160), 77, dtype=torch.uint8)
    np.testing.assert_allclose(area_downscale(summed_area_table(const), 13, 9).numpy(), 77.0)


def test_area_weights_hand_values():
    w = area_weights(3, 2)
    assert w.dtype == torch.float32 and w.shape == (2, 3)
    np.testing.assert_allclose(w.numpy(), [[2 / 3, 1 / 3, 0], [0, 1 / 3, 2 / 3]], atol=1e-7)
    np.testing.assert_allclose(area_weights(4, 2).numpy(), [[0.5, 0.5, 0, 0], [0, 0, 0.5, 0.5]])
    np.testing.assert_allclose(area_weights(5, 5).numpy(), np.eye(5))


@pytest.mark.parametrize(("n_in", "n_out"), [(160, 3), (210, 7), (160, 11), (210, 209), (17, 5)])
def test_area_weights_rows_are_coverage_fractions(n_in, n_out):
    w = area_weights(n_in, n_out).double().numpy()
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-6)
    assert (w >= 0).all()
    # every input pixel is spread over the outputs in proportion n_out / n_in
    np.testing.assert_allclose(w.sum(0), n_out / n_in, atol=1e-6)
    img = np.random.default_rng(n_in + n_out).integers(0, 256, (1, n_in), dtype=np.uint8)
    np.testing.assert_allclose(w @ img[0], _brute_area(img, n_out, 1)[0], rtol=1e-6)


def test_downscale_cells_means_match_area_downscale():
    # the per-step path (float32 weight products) and the search path (summed-area table)
    rng = np.random.default_rng(5)
    frames = torch.from_numpy(rng.integers(0, 256, (4, 210, 160), dtype=np.uint8))
    for w, h in [(11, 8), (3, 7), (40, 42), (1, 1), (159, 209)]:
        rows, cols = area_weights(210, h), area_weights(160, w)
        means = torch.einsum("hr,brc,wc->bhw", rows.double(), frames.double(), cols.double())
        ref = area_downscale(summed_area_table(frames), w, h)
        np.testing.assert_allclose(means.numpy(), ref.numpy(), rtol=1e-5, atol=1e-4)


# -- quantisation and keys ---------------------------------------------------------------
def _levels(means: torch.Tensor, d: int) -> torch.Tensor:
    """floor(p / 255 * d) levels, inverted from keys by comparing equal-level images."""
    return torch.floor(means / 255.0 * d).clamp(0, d - 1).to(torch.int64)


@pytest.mark.parametrize("d", [2, 3, 8, 12, 255])
def test_quantised_keys_depend_only_on_levels(d):
    # images that share floor(p/255*d) everywhere share a key, others do not
    rng = np.random.default_rng(d)
    means = torch.from_numpy(rng.uniform(0, 255, (400, 2, 3)))
    levels = _levels(means, d)
    keys = quantised_keys(means, d)
    assert keys.dtype == torch.int64 and (keys >= 0).all()
    lv = [tuple(x) for x in levels.flatten(1).tolist()]
    k = keys.tolist()
    for i in range(len(k)):
        for j in range(i + 1, len(k)):
            assert (lv[i] == lv[j]) == (k[i] == k[j])


@pytest.mark.parametrize(
    ("p", "d", "level"),
    [(0, 2, 0), (127, 2, 0), (127.5, 2, 1), (128, 2, 1), (255, 2, 1), (31.875, 8, 1),
     (31.8, 8, 0), (255, 8, 7), (254.9, 8, 7), (100, 12, 4)],
)  # fmt: skip
def test_quantisation_hand_values(p, d, level):
    # floor(p / 255 * d), with 255 mapped to the top level d - 1
    means = torch.tensor([[[float(p)]]], dtype=torch.float64)
    probe = torch.tensor([[[(level + 0.5) * 255.0 / d]]], dtype=torch.float64)
    assert math.floor(min(p / 255 * d, d - 1)) == level
    assert torch.equal(quantised_keys(means, d), quantised_keys(probe, d))
    for other in range(d):
        if other != level:
            probe = torch.tensor([[[(other + 0.5) * 255.0 / d]]], dtype=torch.float64)
            assert not torch.equal(quantised_keys(means, d), quantised_keys(probe, d))


def _exact_level_mismatches():
    """(p, d) pairs with integer means where floor(p*d/255) is exact and the code differs."""
    bad = []
    p = torch.arange(256, dtype=torch.float64).view(256, 1, 1)
    for d in range(2, 256):
        exact = torch.clamp(torch.arange(256) * d // 255, max=d - 1)
        # an image of one pixel per p, compared with the key of an unambiguous probe
        probes = ((exact.double() + 0.5) * 255.0 / d).view(256, 1, 1)
        same = quantised_keys(p, d) == quantised_keys(probes, d)
        bad += [(int(i), d) for i in (~same).nonzero().flatten()]
    return bad


def test_quantisation_integer_means_common_depths():
    p = torch.arange(256, dtype=torch.float64).view(256, 1, 1)
    for d in (2, 3, 4, 8, 12, 16, 32, 64, 128):
        exact = torch.clamp(torch.arange(256) * d // 255, max=d - 1)
        probes = ((exact.double() + 0.5) * 255.0 / d).view(256, 1, 1)
        assert torch.equal(quantised_keys(p, d), quantised_keys(probes, d)), d


def test_quantisation_exact_at_level_boundaries():
    assert _exact_level_mismatches() == []


def _uniform_frames():
    return torch.arange(256, dtype=torch.uint8).view(256, 1, 1).expand(256, 210, 160).contiguous()


def _level_keys(d, w, h):
    """Keys of images whose every cell sits in the middle of level floor(p * d / 255)."""
    exact = torch.clamp(torch.arange(256) * d // 255, max=d - 1)
    probes = ((exact.double() + 0.5) * 255.0 / d).view(256, 1, 1).expand(256, h, w)
    return quantised_keys(probes.contiguous(), d)


@pytest.mark.parametrize(("w", "h"), [(1, 1), (3, 7), (8, 10), (16, 21)])
def test_downscale_cells_uniform_frames_common_depths(w, h):
    frames = _uniform_frames()
    for d in (2, 3, 4, 8, 12, 16, 64, 128):
        keys = DownscaleCells(w, h, d).cells(frames)
        assert torch.equal(keys, _level_keys(d, w, h)), d


@pytest.mark.parametrize(("w", "h"), [(1, 1), (8, 10)])
def test_downscale_cells_uniform_frames_full_depth(w, h):
    keys = DownscaleCells(w, h, 255).cells(_uniform_frames())
    assert len(set(keys.tolist())) == 255  # levels 0..254 (255 clamps to the top level)
    assert torch.equal(keys, _level_keys(255, w, h))


def test_downscale_cells_keys():
    rng = np.random.default_rng(0)
    frames = torch.from_numpy(rng.integers(0, 256, (6, 210, 160), dtype=np.uint8))
    cells = DownscaleCells(w=11, h=8, d=8)
    keys = cells.cells(frames)
    assert keys.shape == (6,) and keys.dtype == torch.int64
    assert torch.equal(keys, cells.cells(frames.clone()))
    assert torch.equal(keys, quantised_keys(area_downscale(summed_area_table(frames), 11, 8), 8))
    assert len(set(keys.tolist())) == 6
    # one uniform cell at w=h=1, d=2: dark and bright frames only
    cells.set_params(1, 1, 2)
    dark = torch.full((2, 210, 160), 10, dtype=torch.uint8)
    bright = torch.full((2, 210, 160), 200, dtype=torch.uint8)
    k = cells.cells(torch.cat([dark, bright]))
    assert k[0] == k[1] and k[2] == k[3] and k[0] != k[2]


def test_downscale_cells_rgb_uses_mean_channel():
    rng = np.random.default_rng(3)
    grey = rng.integers(0, 256, (2, 210, 160), dtype=np.uint8)
    rgb = torch.from_numpy(np.repeat(grey[..., None], 3, axis=-1))
    cells = DownscaleCells(8, 10, 8)
    assert torch.equal(cells.cells(rgb), cells.cells(torch.from_numpy(grey)))


@pytest.mark.parametrize(("w", "h", "d"), [(0, 1, 2), (161, 1, 2), (1, 0, 2), (1, 211, 2),
                                           (1, 1, 0), (1, 1, 257)])  # fmt: skip
def test_downscale_cells_param_validation(w, h, d):
    with pytest.raises(ValueError):
        DownscaleCells(w, h, d)


def test_downscale_cells_state_dict():
    cells = DownscaleCells(3, 4, 5)
    assert cells.params == (3, 4, 5)
    other = DownscaleCells()
    other.load_state_dict(cells.state_dict())
    assert other.params == (3, 4, 5)
    assert cells.decode(np.array([1, 2])) == {}


# -- objective ---------------------------------------------------------------------------
def test_downscale_objective_hand_values():
    # 64 frames in 8 equally likely cells: entropy 1, n == T
    assert downscale_objective(torch.arange(8).repeat(8)) == (1.0, 8)
    # one cell: 0
    assert downscale_objective(torch.zeros(10, dtype=torch.int64)) == (0.0, 1)
    # 16 frames, 4 cells with counts 8, 4, 2, 2; T = 2
    keys = torch.tensor([0] * 8 + [1] * 4 + [2] * 2 + [3] * 2)
    p = np.array([8, 4, 2, 2]) / 16
    entropy = -(p * np.log(p)).sum() / np.log(4)
    obj, n = downscale_objective(keys)
    assert n == 4
    assert obj == pytest.approx(entropy / math.sqrt(abs(4 - 2) / 2 + 1))
    # every frame its own cell: entropy 1, n = N = 8 T
    obj, n = downscale_objective(torch.arange(40), target_fraction=0.125)
    assert n == 40 and obj == pytest.approx(1 / math.sqrt(7 + 1))
    obj, n = downscale_objective(torch.arange(40), target_fraction=1.0)
    assert obj == pytest.approx(1.0)


# -- search ------------------------------------------------------------------------------
def _synthetic_frames(n: int = 200) -> np.ndarray:
    """A floor and three blocks moving at different speeds over a black screen."""
    frames = np.zeros((n, 210, 160), dtype=np.uint8)
    frames[:, 180:, :] = 80
    for i in range(n):
        x = (i * 3) % 130
        y = (i * 7) % 170
        frames[i, 20:50, x : x + 30] = 200
        frames[i, y : y + 40, 60:80] = 255
        z = (i * 11) % 150
        frames[i, 100:110, z : z + 10] = 150
    return frames


def _objective(frames, params, target_fraction=0.125):
    w, h, d = params
    sat = summed_area_table(torch.from_numpy(frames))
    return downscale_objective(quantised_keys(area_downscale(sat, w, h), d), target_fraction)


@pytest.mark.parametrize(
    ("n_frames", "proposals"), [(200, 60), pytest.param(400, 200, marks=pytest.mark.slow)]
)
def test_dynamic_search_improves_on_start(n_frames, proposals):
    frames = _synthetic_frames(n_frames)
    start = (1, 1, 2)
    target = 0.125 * len(frames)
    start_obj, start_n = _objective(frames, start)
    search = DynamicDownscaleSearch(proposals=proposals)
    params, info = search.search(frames, start, np.random.default_rng(0))
    w, h, d = params
    assert 1 <= w <= 159 and 1 <= h <= 209 and 2 <= d <= 255
    obj, n = _objective(frames, params)
    assert info == {"objective": obj, "cells_in_pool": n, "pool": n_frames}
    assert obj >= start_obj and obj > 0.5
    assert abs(n - target) < abs(start_n - target)
    assert abs(n - target) / target < 0.5


def test_dynamic_search_keeps_optimum():
    # a pool already at its best: the search never accepts a worse candidate
    frames = _synthetic_frames(48)
    search = DynamicDownscaleSearch(proposals=15)
    first, info1 = search.search(frames, (8, 10, 8), np.random.default_rng(1))
    second, info2 = search.search(frames, first, np.random.default_rng(2))
    assert info2["objective"] >= info1["objective"]


def test_dynamic_search_proposals_follow_bounds_and_means():
    search = DynamicDownscaleSearch(proposals=1)
    rng = np.random.default_rng(0)
    props = np.array([search._propose((1, 1, 2), rng) for _ in range(4000)])
    assert props.min(0).tolist() >= [1, 1, 2]
    assert (props <= [159, 209, 255]).all()
    # geometric with the minimum means (8, 10.5, 12) when the current values are smaller
    np.testing.assert_allclose(props[:, :2].mean(0), [8.0, 10.5], rtol=0.08)
    big = np.array([search._propose((100, 150, 200), rng) for _ in range(4000)])
    assert big[:, 0].mean() > 60 and (big <= [159, 209, 255]).all()


def test_dynamic_search_validation():
    with pytest.raises(ValueError, match="proposals"):
        DynamicDownscaleSearch(proposals=0)
    with pytest.raises(ValueError, match="target_fraction"):
        DynamicDownscaleSearch(target_fraction=0.0)
    with pytest.raises(ValueError, match="at least 2 frames"):
        DynamicDownscaleSearch(proposals=1).search(
            np.zeros((1, 210, 160), np.uint8), (1, 1, 2), np.random.default_rng(0)
        )


def test_dynamic_search_clips_start_to_bounds():
    frames = _synthetic_frames(16)
    params, info = DynamicDownscaleSearch(proposals=1).search(
        frames, (160, 210, 256), np.random.default_rng(0)
    )
    assert params[0] <= 159 and params[1] <= 209 and params[2] <= 255


# -- frame pool --------------------------------------------------------------------------
def test_frame_pool_ring():
    pool = FramePool(capacity=3, p=0.5, frame_shape=(2, 2))
    frames = np.arange(5 * 4, dtype=np.uint8).reshape(5, 2, 2)
    pool.add(frames[:2])
    assert pool.size == 2 and pool.cursor == 2
    np.testing.assert_array_equal(pool.data(), frames[:2])
    pool.add(frames[2:])
    assert pool.size == 3 and pool.cursor == 2
    # slots 0 and 1 were overwritten by frames 3 and 4, slot 2 holds frame 2
    np.testing.assert_array_equal(pool.data(), frames[[3, 4, 2]])
    pool.clear()
    assert pool.size == 0 and pool.data().shape == (0, 2, 2)
    pool.add(frames[4:])
    np.testing.assert_array_equal(pool.data(), frames[4:])


def test_frame_pool_validation():
    with pytest.raises(ValueError, match="capacity"):
        FramePool(capacity=0)
    with pytest.raises(ValueError, match="p must be"):
        FramePool(capacity=2, p=1.5)
    assert FramePool(capacity=2).frames.shape == (2, 210, 160)


def test_area_from_rows_transposed_layout_matches():
    from torchrl_goexplore.cells.downscale import area_from_rows, area_rows

    frames = torch.randint(0, 256, (3, 210, 160), dtype=torch.uint8)
    sat = summed_area_table(frames, torch.float32)
    rows = area_rows(sat, 7)
    plain = area_from_rows(rows, 210, 13, 7)
    fast = area_from_rows(rows.transpose(1, 2).contiguous(), 210, 13, 7, transposed=True)
    assert torch.allclose(plain, fast)
    assert torch.allclose(
        plain.double(), area_downscale(summed_area_table(frames), 13, 7), atol=1e-3
    )
