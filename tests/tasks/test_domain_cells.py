"""Domain-knowledge cells: Montezuma, Pitfall (RAM) and Fetch (object-centred)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.tasks.fetch import FetchCells
from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PitfallCells


def _ram(n):
    return torch.zeros(n, 128, dtype=torch.uint8)


# -- Montezuma ---------------------------------------------------------------------------
def test_montezuma_packing_by_hand():
    ram = _ram(3)
    # level, room, inventory, x, y
    for i, (lv, room, inv, x, y) in enumerate(
        [(0, 1, 0x00, 77, 235), (2, 23, 0x0E, 0, 15), (1, 5, 0x02 | 0x10 | 0x01, 159, 148)]
    ):
        ram[i, 57], ram[i, 3], ram[i, 65], ram[i, 42], ram[i, 43] = lv, room, inv, x, y
    keys = MontezumaCells().cells(ram)
    assert keys.dtype == torch.int64 and keys.shape == (3,)

    def pack(*fields):
        key = 0
        for f in fields:
            key = key * 256 + f
        return key

    # x is read on a screen twice as wide (the paper's cells, the default)
    assert keys.tolist() == [
        pack(0, 1, 0, 77 * 2 // 16, 235 // 16),
        pack(2, 23, 3, 0, 0),
        pack(1, 5, 1, 159 * 2 // 16, 148 // 16),  # only bits 0x0E count as keys
    ]
    narrow = MontezumaCells(x_repeat=1).cells(ram)
    assert narrow.tolist()[0] == pack(0, 1, 0, 77 // 16, 235 // 16)


def test_montezuma_decode_round_trip():
    rng = np.random.default_rng(0)
    ram = torch.from_numpy(rng.integers(0, 256, (500, 128), dtype=np.uint8))
    cells = MontezumaCells(grid=8)
    keys = cells.cells(ram).numpy()
    f = cells.decode(keys)
    assert list(f) == ["level", "room", "keys", "x", "y"]
    r = ram.numpy().astype(np.int64)
    np.testing.assert_array_equal(f["level"], r[:, 57])
    np.testing.assert_array_equal(f["room"], r[:, 3])
    inv = r[:, 65]
    np.testing.assert_array_equal(f["keys"], [bin(v & 0x0E).count("1") for v in inv])
    np.testing.assert_array_equal(f["x"], r[:, 42] * 2 // 8)
    np.testing.assert_array_equal(f["y"], r[:, 43] // 8)
    assert (keys >= 0).all()


def test_montezuma_reads_next_observation_from_tensordict():
    ram = _ram(2)
    ram[:, 3] = torch.tensor([4, 9])
    other = _ram(2)
    cells = MontezumaCells()
    td = TensorDict({"observation": other, "next": {"observation": ram}}, [2])
    assert torch.equal(cells(td), cells.cells(ram))
    assert torch.equal(cells(TensorDict({"observation": ram}, [2])), cells.cells(ram))
    custom = MontezumaCells(in_key="ram")
    assert torch.equal(custom(TensorDict({"ram": ram}, [2])), cells.cells(ram))


def test_montezuma_x_repeat_and_lives_fields():
    rng = np.random.default_rng(2)
    ram = torch.from_numpy(rng.integers(0, 256, (500, 128), dtype=np.uint8))
    ram[:, 58] = torch.from_numpy(rng.integers(0, 6, 500, dtype=np.uint8))
    r = ram.numpy().astype(np.int64)
    cells = MontezumaCells(x_repeat=1, lives=True)
    f = cells.decode(cells.cells(ram).numpy())
    assert list(f) == ["lives", "level", "room", "keys", "x", "y"]
    np.testing.assert_array_equal(f["x"], r[:, 42] // 16)
    np.testing.assert_array_equal(f["y"], r[:, 43] // 16)
    np.testing.assert_array_equal(f["lives"], r[:, 58])
    plain = MontezumaCells().decode(MontezumaCells().cells(ram).numpy())
    for name in ("level", "room", "keys", "y"):
        np.testing.assert_array_equal(f[name], plain[name])
    # the lives sit above the other fields: the Montezuma weights read the same layout
    keys = cells.cells(ram).numpy()
    np.testing.assert_array_equal((keys >> 8) & 0xFF, f["x"])
    np.testing.assert_array_equal((keys >> 16) & 0xFF, f["keys"])


def test_montezuma_lives_tell_cells_apart():
    ram = _ram(2)
    ram[:, 3], ram[:, 42], ram[:, 43] = 1, 77, 235
    ram[0, 58], ram[1, 58] = 5, 2
    assert MontezumaCells().cells(ram)[0] == MontezumaCells().cells(ram)[1]
    with_lives = MontezumaCells(lives=True).cells(ram)
    assert with_lives[0] != with_lives[1]


@pytest.mark.parametrize("x_repeat", [0, 17])
def test_montezuma_x_repeat_validation(x_repeat):
    with pytest.raises(ValueError, match="x_repeat"):
        MontezumaCells(x_repeat=x_repeat)


@pytest.mark.parametrize("cls", [MontezumaCells, PitfallCells])
@pytest.mark.parametrize("grid", [0, -16])
def test_grid_validation(cls, grid):
    with pytest.raises(ValueError, match="grid"):
        cls(grid=grid)


def test_grid_one_keeps_pixels():
    ram = _ram(1)
    ram[0, 42], ram[0, 43] = 77, 200
    cells = MontezumaCells(grid=1, x_repeat=1)
    f = cells.decode(cells.cells(ram).numpy())
    assert (f["x"][0], f["y"][0]) == (77, 200)


def test_done_cell_is_never_produced():
    rng = np.random.default_rng(1)
    ram = torch.from_numpy(rng.integers(0, 256, (2000, 128), dtype=np.uint8))
    assert (MontezumaCells().cells(ram) != DONE_CELL).all()
    assert (PitfallCells().cells(ram) >= 0).all()


# -- Pitfall -----------------------------------------------------------------------------
def _pack(*fields):
    key = 0
    for f in fields:
        key = key * 256 + f
    return key


def test_pitfall_packing_and_decode():
    ram = _ram(3)
    ram[0, 0], ram[0, 1], ram[0, 97], ram[0, 105] = 0xA0, 196, 40, 100
    ram[1, 0], ram[1, 1], ram[1, 97], ram[1, 105] = 0x80, 3, 255, 0
    ram[2, 0], ram[2, 1], ram[2, 97], ram[2, 105] = 0x0F, 104, 7, 86  # low nibble: not lives
    cells = PitfallCells()
    keys = cells.cells(ram)
    assert keys.tolist() == [_pack(2, 196, 2, 6), _pack(1, 3, 15, 0), _pack(0, 104, 0, 5)]
    f = cells.decode(keys.numpy())
    assert list(f) == ["lives", "room", "x", "y"]
    assert f["lives"].tolist() == [2, 1, 0]
    assert f["room"].tolist() == [196, 3, 104]
    assert f["x"].tolist() == [2, 15, 0]
    assert f["y"].tolist() == [6, 0, 5]
    # the paper's twice-wide screen: x on an 8-pixel grid, y still on 16 pixels
    wide = PitfallCells(x_repeat=2)
    assert wide.decode(wide.cells(ram).numpy())["x"].tolist() == [5, 31, 0]
    assert wide.decode(wide.cells(ram).numpy())["y"].tolist() == [6, 0, 5]


def test_pitfall_legacy_layout():
    ram = _ram(2)
    ram[:, 0] = 0xA0
    ram[0, 1], ram[0, 97], ram[0, 105] = 196, 40, 100
    ram[1, 1], ram[1, 97], ram[1, 105] = 3, 255, 0
    cells = PitfallCells(x_repeat=1, lives=False)
    keys = cells.cells(ram)
    assert keys.tolist() == [_pack(196, 2, 6), _pack(3, 15, 0)]
    assert list(cells.decode(keys.numpy())) == ["room", "x", "y"]


def test_pitfall_ignores_other_ram():
    ram = _ram(1)
    noisy = torch.full((1, 128), 200, dtype=torch.uint8)
    noisy[0, 0], noisy[0, 1], noisy[0, 97], noisy[0, 105] = 0x0C, 0, 0, 0
    assert torch.equal(PitfallCells().cells(ram), PitfallCells().cells(noisy))


@pytest.mark.parametrize("x_repeat", [0, 17])
def test_pitfall_x_repeat_validation(x_repeat):
    with pytest.raises(ValueError, match="x_repeat"):
        PitfallCells(x_repeat=x_repeat)


def _pitfall_left_to(env, room, steps=60):
    """Walks left from the start into ``room`` (entered at its right edge)."""
    ale = env.unwrapped.ale

    def right_of(r):
        bit = ((r >> 3) ^ (r >> 4) ^ (r >> 5) ^ (r >> 7)) & 1
        return ((r << 1) & 0xFF) | bit

    ale.setRAM(1, right_of(room))
    for _ in range(steps):
        env.step(4)  # LEFT
        if ale.getRAM()[1] == room:
            return
    raise AssertionError(f"did not reach room {room}")


def _pitfall_cell(cells, ale):
    ram = torch.from_numpy(ale.getRAM().copy()).unsqueeze(0)
    return {k: int(v[0]) for k, v in cells.decode(cells.cells(ram).numpy()).items()}


def test_pitfall_fields_in_the_emulator():
    """Surface and tunnel differ in y; a lost life respawns at the room's left edge."""
    from torchrl_goexplore.envs import make_atari

    env = make_atari("ALE/Pitfall-v5")
    env.reset(seed=0)
    ale = env.unwrapped.ale
    cells = PitfallCells()
    start = _pitfall_cell(cells, ale)
    assert start == {"lives": 2, "room": 196, "x": 1, "y": 2}
    # room 160: a swamp with crocodiles and no vine; walking left into it loses a life
    _pitfall_left_to(env, 160)
    assert _pitfall_cell(cells, ale)["x"] == 9  # right edge
    for _ in range(100):
        env.step(4)
        if ale.lives() < 3:
            break
    for _ in range(20):
        env.step(0)
    after = _pitfall_cell(cells, ale)
    assert after["lives"] == 1 and after["room"] == 160 and after["x"] == 1  # x = 20
    # the tunnel: down the ladder of the start room
    env.reset(seed=0)
    for _ in range(200):
        env.step(3 if ale.getRAM()[97] < 74 else 5)  # RIGHT to the ladder, then DOWN
        if _pitfall_cell(cells, ale)["y"] >= 5:
            break
    tunnel = _pitfall_cell(cells, ale)
    assert tunnel["room"] == 196 and tunnel["y"] >= 5 > start["y"]


# -- Fetch -------------------------------------------------------------------------------
TABLE = 0.42470


def _fetch_obs(obj, rel):
    obs = torch.zeros(len(obj), 25, dtype=torch.float64)
    obs[:, 3:6] = torch.tensor(obj, dtype=torch.float64)
    obs[:, 6:9] = torch.tensor(rel, dtype=torch.float64)
    return obs


def test_fetch_fields_by_hand():
    goal = torch.tensor([[1.30, 0.75, TABLE + 0.20]] * 4, dtype=torch.float64)
    obj = [
        [1.30, 0.75, TABLE + 0.20],  # at the goal, lifted
        [1.30, 0.75, TABLE],  # on the table, 0.2 below the goal
        [1.37, 0.75, TABLE + 0.05],  # lifted (> 0.02), 0.166 from the goal
        [1.30, 0.75, TABLE + 0.01],  # barely raised: not lifted
    ]
    rel = [[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.031, 0.0], [0.03, 0.0, 0.0]]
    cells = FetchCells()
    f = cells.decode(cells.cells_from(_fetch_obs(obj, rel), goal).numpy())
    assert list(f) == ["ox", "oy", "oz", "goal_bin", "near", "lifted", "at_target"]
    assert f["at_target"].tolist() == [1, 0, 0, 0]
    assert f["lifted"].tolist() == [1, 0, 1, 0]
    assert f["near"].tolist() == [1, 1, 0, 0]  # |rel| < 0.03 (0.03 itself is not near)
    dist = np.linalg.norm(np.array(obj) - goal.numpy(), axis=1)
    np.testing.assert_array_equal(f["goal_bin"], np.searchsorted([0.05, 0.1, 0.2, 0.3], dist))
    assert f["goal_bin"][0] == 0 and f["goal_bin"][2] == 2
    expected_grid = np.floor(np.array(obj) / cells.grid).astype(np.int64) + 128
    np.testing.assert_array_equal(f["ox"], expected_grid[:, 0])
    np.testing.assert_array_equal(f["oy"], expected_grid[:, 1])
    np.testing.assert_array_equal(f["oz"], expected_grid[:, 2])


def test_fetch_at_target_threshold_and_bins():
    goal = torch.tensor([[1.0, 1.0, 1.0]] * 3, dtype=torch.float64)
    obj = [[1.049, 1.0, 1.0], [1.051, 1.0, 1.0], [1.35, 1.0, 1.0]]
    cells = FetchCells()
    f = cells.decode(cells.cells_from(_fetch_obs(obj, [[0.0] * 3] * 3), goal).numpy())
    assert f["at_target"].tolist() == [1, 0, 0]
    assert f["goal_bin"].tolist() == [0, 1, 4]
    strict = FetchCells(distance_threshold=0.01)
    assert strict.decode(strict.cells_from(_fetch_obs(obj[:1], [[0.0] * 3]), goal[:1]).numpy())[
        "at_target"
    ].tolist() == [0]


def test_fetch_lift_parameters():
    goal = torch.zeros(1, 3, dtype=torch.float64)
    obs = _fetch_obs([[1.0, 1.0, 0.5]], [[0.0] * 3])
    low = FetchCells(table_height=0.45, lift=0.02)
    high = FetchCells(table_height=0.49, lift=0.02)
    assert low.decode(low.cells_from(obs, goal).numpy())["lifted"].tolist() == [1]
    assert high.decode(high.cells_from(obs, goal).numpy())["lifted"].tolist() == [0]


def test_fetch_call_uses_goal_from_tensordict():
    obs = _fetch_obs([[1.3, 0.75, TABLE]], [[0.0] * 3])
    goal = torch.tensor([[1.3, 0.75, TABLE]], dtype=torch.float64)
    cells = FetchCells()
    td = TensorDict({"next": {"observation": obs, "desired_goal": goal}}, [1])
    assert torch.equal(cells(td), cells.cells_from(obs, goal))
    assert cells.decode(cells(td).numpy())["at_target"].tolist() == [1]
    far = TensorDict({"observation": obs, "desired_goal": goal + 1.0}, [1])
    assert cells.decode(cells(far).numpy())["at_target"].tolist() == [0]


def test_fetch_cells_needs_goal():
    with pytest.raises(TypeError, match="goal"):
        FetchCells().cells(torch.zeros(1, 25))


def test_fetch_grid_validation():
    with pytest.raises(ValueError, match="grid"):
        FetchCells(grid=0.0)
