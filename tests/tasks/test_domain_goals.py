"""What policy-based Go-Explore reads from domain cells: encode, one_hot, neighbours."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.cells.packed import NO_NEIGHBOUR
from torchrl_goexplore.tasks.fetch import FetchCells
from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PitfallCells


def _mz_key(cells, *, level=0, room=1, keys=0, x=5, y=10, lives=None):
    fields = {"level": level, "room": room, "keys": keys, "x": x, "y": y}
    if lives is not None:
        fields["lives"] = lives
    return int(cells.encode(fields))


# -- encode ------------------------------------------------------------------------------
def test_encode_inverts_decode():
    cells = MontezumaCells(lives=True)
    ram = torch.randint(0, 256, (50, 128), dtype=torch.uint8)
    keys = cells.cells(ram).numpy()
    np.testing.assert_array_equal(cells.encode(cells.decode(keys)), keys)
    pit = PitfallCells()
    keys = pit.cells(ram).numpy()
    np.testing.assert_array_equal(pit.encode(pit.decode(keys)), keys)


def test_encode_rejects_bad_fields():
    cells = MontezumaCells()
    with pytest.raises(ValueError, match="missing"):
        cells.encode({"room": 1})
    with pytest.raises(ValueError, match="'x' must be in 0..255"):
        cells.encode({"level": 0, "room": 1, "keys": 0, "x": 256, "y": 0})


# -- one_hot -----------------------------------------------------------------------------
def test_montezuma_one_hot_layout():
    cells = MontezumaCells()
    sizes = cells.one_hot_sizes
    assert sizes == {"level": 3, "room": 24, "keys": 4, "x": 32, "y": 16}
    assert cells.one_hot_size == 3 + 24 + 4 + 32 + 16 + 2
    key = _mz_key(cells, level=1, room=7, keys=2, x=19, y=15)
    goal = cells.one_hot(torch.tensor([key]))[0]
    assert goal.dtype == torch.float32 and goal.sum() == 6
    expected = [1, 3 + 7, 3 + 24 + 2, 3 + 24 + 4 + 19, 3 + 24 + 4 + 32 + 15, 81 - 2]
    assert torch.nonzero(goal).view(-1).tolist() == expected


def test_one_hot_done_cell_and_shape():
    cells = MontezumaCells()
    keys = torch.tensor([[DONE_CELL, _mz_key(cells)], [_mz_key(cells, room=3), DONE_CELL]])
    goals = cells.one_hot(keys)
    assert goals.shape == (2, 2, 81)
    assert torch.nonzero(goals[0, 0]).view(-1).tolist() == [80]  # only the done slot
    assert goals[0, 1, 79] == 1 and goals[0, 1, 80] == 0
    np.testing.assert_array_equal(cells.one_hot(keys.numpy()), goals)


def test_one_hot_later_levels_share_the_last_slot():
    cells = MontezumaCells()
    goals = cells.one_hot(np.array([_mz_key(cells, level=2), _mz_key(cells, level=5)]))
    assert goals[0, :3].tolist() == [0, 0, 1] and goals[1, :3].tolist() == [0, 0, 1]


def test_one_hot_sizes_follow_the_grid_and_fields():
    assert MontezumaCells(grid=8, x_repeat=1).one_hot_sizes["x"] == 32
    assert MontezumaCells(x_repeat=1).one_hot_sizes["x"] == 16
    assert list(MontezumaCells(lives=True).one_hot_sizes) == [
        "lives", "level", "room", "keys", "x", "y"
    ]  # fmt: skip
    assert PitfallCells().one_hot_sizes == {"lives": 5, "room": 256, "x": 16, "y": 16}
    assert PitfallCells(lives=False, x_repeat=2).one_hot_size == 256 + 32 + 16 + 2
    # every RAM byte fits its slots: nothing is clipped but the Montezuma level
    ram = torch.full((1, 128), 255, dtype=torch.uint8)
    pit = PitfallCells()
    assert pit.one_hot(pit.cells(ram)).sum() == 5
    assert len(FetchCells().one_hot_sizes) == len(FetchCells.fields)


# -- Montezuma neighbours ----------------------------------------------------------------
def _fields(cells, key):
    return {k: int(v) for k, v in cells.decode(np.int64(key)).items()}


def test_neighbours_inside_a_room():
    cells = MontezumaCells()
    key = _mz_key(cells, level=2, room=5, keys=1, x=7, y=12)
    left, right, below, above = cells.neighbours(np.array([key]))[0]
    base = {"level": 2, "room": 5, "keys": 1}
    assert _fields(cells, left) == {**base, "x": 6, "y": 12}
    assert _fields(cells, right) == {**base, "x": 8, "y": 12}
    assert _fields(cells, below) == {**base, "x": 7, "y": 11}
    assert _fields(cells, above) == {**base, "x": 7, "y": 13}


def test_neighbours_across_room_edges():
    cells = MontezumaCells()
    # x cells 0 .. 19 (RAM x 1 .. 152 read twice as wide), y cells 8 .. 15 (RAM y 134 .. 255)
    left = cells.neighbours(np.array([_mz_key(cells, room=1, x=0, y=12)]))[0, 0]
    assert _fields(cells, left)["room"] == 0 and _fields(cells, left)["x"] == 19
    right = cells.neighbours(np.array([_mz_key(cells, room=1, x=19, y=12)]))[0, 1]
    assert _fields(cells, right)["room"] == 2 and _fields(cells, right)["x"] == 0
    inside = cells.neighbours(np.array([_mz_key(cells, room=1, x=18, y=9)]))[0]
    assert _fields(cells, inside[1])["x"] == 19 and _fields(cells, inside[2])["y"] == 8
    below = cells.neighbours(np.array([_mz_key(cells, room=0, x=9, y=8)]))[0, 2]
    assert _fields(cells, below) == {"level": 0, "room": 4, "keys": 0, "x": 9, "y": 15}
    above = cells.neighbours(np.array([_mz_key(cells, room=4, x=9, y=15)]))[0, 3]
    assert _fields(cells, above)["room"] == 0 and _fields(cells, above)["y"] == 8


def test_no_neighbour_off_the_pyramid():
    cells = MontezumaCells()
    # room 2 ends the top row; nothing is above the top row; nothing below the bottom one
    assert cells.neighbours(np.array([_mz_key(cells, room=2, x=19)]))[0, 1] == NO_NEIGHBOUR
    assert cells.neighbours(np.array([_mz_key(cells, room=1, y=15)]))[0, 3] == NO_NEIGHBOUR
    assert cells.neighbours(np.array([_mz_key(cells, room=20, y=8)]))[0, 2] == NO_NEIGHBOUR
    assert (cells.neighbours(np.array([DONE_CELL])) == NO_NEIGHBOUR).all()


def test_neighbours_keep_lives_and_batch():
    cells = MontezumaCells(lives=True)
    keys = np.array([_mz_key(cells, lives=4, x=3), _mz_key(cells, lives=1, room=9, x=0)])
    out = cells.neighbours(keys)
    assert out.shape == (2, 4) and out.dtype == np.int64
    assert {int(v) for v in cells.decode(out[0])["lives"]} == {4}
    assert _fields(cells, out[1, 0])["room"] == 8 and _fields(cells, out[1, 0])["lives"] == 1


@pytest.mark.parametrize(("action", "x", "side"), [(3, 152, 1), (4, 12, 0)])  # RIGHT, LEFT
def test_neighbour_across_an_edge_is_the_next_cell_in_the_game(action, x, side):
    from torchrl_goexplore.envs.atari import make_atari

    env = make_atari("ALE/MontezumaRevenge-v5", frameskip=1)
    env.reset(seed=0)
    for _ in range(240):  # the player lands on the start floor
        env.step(0)
    env.unwrapped.ale.setRAM(3, 4)  # room 4, near an edge of the floor
    env.unwrapped.ale.setRAM(42, x)
    cells = MontezumaCells()
    seen = [int(cells.cells(torch.from_numpy(env.unwrapped.ale.getRAM())[None])[0])]
    for _ in range(20):
        ram, *_ = env.step(action)
        seen.append(int(cells.cells(torch.from_numpy(ram)[None])[0]))
    env.close()
    rooms = [_fields(cells, c)["room"] for c in seen]
    last = rooms.index(5 if action == 3 else 3) - 1
    assert rooms[last] == 4
    # one frame shows the new room with the old x; the frame after is the cell entered
    assert _fields(cells, seen[last + 1])["x"] == _fields(cells, seen[last])["x"]
    assert cells.neighbours(np.array([seen[last]]))[0, side] == seen[last + 2]


# -- Pitfall neighbours ------------------------------------------------------------------
def test_pitfall_room_steps_are_inverse():
    from torchrl_goexplore.tasks.pitfall import _pitfall_room_left, _pitfall_room_right

    rooms = np.arange(256)
    np.testing.assert_array_equal(_pitfall_room_left(_pitfall_room_right(rooms)), rooms)
    ring, room = [], 196  # the start room: the ring holds every non-zero byte
    for _ in range(255):
        ring.append(room)
        room = int(_pitfall_room_right(np.int64(room)))
    assert room == 196 and sorted(ring) == list(range(1, 256))


def test_pitfall_neighbours_by_hand():
    cells = PitfallCells()  # x cells 0 .. 9 (RAM x 8 .. 148), y cells 0 .. 5 (RAM y 0 .. 86)
    key = int(cells.encode({"lives": 2, "room": 196, "x": 4, "y": 2}))
    left, right, below, above = (_fields(cells, k) for k in cells.neighbours(np.array([key]))[0])
    assert left == {"lives": 2, "room": 196, "x": 3, "y": 2}
    assert right == {"lives": 2, "room": 196, "x": 5, "y": 2}
    assert below == {"lives": 2, "room": 196, "x": 4, "y": 3}
    assert above == {"lives": 2, "room": 196, "x": 4, "y": 1}
    edge = cells.encode({"lives": 2, "room": 196, "x": 0, "y": 0})
    out = cells.neighbours(edge)[0]
    assert _fields(cells, out[0]) == {"lives": 2, "room": 226, "x": 9, "y": 0}
    assert out[3] == NO_NEIGHBOUR  # nothing above the top
    floor = cells.encode({"lives": 0, "room": 196, "x": 0, "y": 5})  # the tunnel
    out = cells.neighbours(floor)[0]
    assert _fields(cells, out[0])["room"] == 56 and out[2] == NO_NEIGHBOUR
    assert (cells.neighbours(np.array([DONE_CELL])) == NO_NEIGHBOUR).all()


@pytest.mark.parametrize(
    ("action", "x", "y", "side"), [(3, 140, 32, 1), (4, 15, 32, 0), (3, 140, 86, 1)]
)
def test_pitfall_neighbour_across_an_edge_is_the_next_cell_in_the_game(action, x, y, side):
    from torchrl_goexplore.envs.atari import make_atari

    env = make_atari("ALE/Pitfall-v5", frameskip=1)
    env.reset(seed=0)
    for _ in range(100):
        env.step(0)
    ale = env.unwrapped.ale
    ale.setRAM(97, x)
    ale.setRAM(105, y)
    cells = PitfallCells()
    seen = [int(cells.cells(torch.from_numpy(ale.getRAM())[None])[0])]
    for _ in range(20):
        ram, *_ = env.step(action)
        seen.append(int(cells.cells(torch.from_numpy(ram)[None])[0]))
    env.close()
    rooms = [_fields(cells, c)["room"] for c in seen]
    last = next(i for i, r in enumerate(rooms) if r != 196) - 1
    assert cells.neighbours(np.array([seen[last]]))[0, side] == seen[last + 1]


# -- Fetch goals -------------------------------------------------------------------------
def _fetch_key(cells, **fields):
    base = {"ox": 144, "oy": 137, "oz": 133, "goal_bin": 2, "near": 0, "lifted": 0}
    return int(cells.encode({**base, "at_target": 0, **fields}))


def test_fetch_one_hot_has_a_slot_per_workspace_position():
    cells = FetchCells()
    assert cells.one_hot_sizes == {
        "ox": 10, "oy": 9, "oz": 9, "goal_bin": 5, "near": 2, "lifted": 2, "at_target": 2
    }  # fmt: skip
    assert cells.one_hot_size == 41
    # the workspace's low corner is each grid field's first slot, its high corner the last
    first = cells.one_hot(np.array([_fetch_key(cells, ox=140, oy=133, oz=132)]))[0]
    last = cells.one_hot(np.array([_fetch_key(cells, ox=149, oy=141, oz=140)]))[0]
    assert torch.nonzero(first).view(-1).tolist()[:3] == [0, 10, 19]
    assert torch.nonzero(last).view(-1).tolist()[:3] == [9, 18, 27]
    # outside the box (the object on the floor): the slot at the box's edge
    below = cells.one_hot(np.array([_fetch_key(cells, oz=128)]))[0]
    assert torch.nonzero(below).view(-1).tolist()[2] == 19
    assert cells.one_hot(np.array([DONE_CELL]))[0].nonzero().view(-1).tolist() == [40]


def test_fetch_starts_and_targets_fall_inside_the_workspace():
    from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory

    cells = FetchCells()
    low = cells.one_hot_low
    for seed in range(8):
        env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=seed)()
        obs, _ = env.reset()
        env.close()
        for key in (
            int(cells.cells_from(torch.as_tensor(obs["observation"])[None],
                                 torch.as_tensor(obs["desired_goal"])[None])[0]),
            cells.cell_of_goal(obs["desired_goal"]),
        ):  # fmt: skip
            fields = _fields(cells, key)
            for name in ("ox", "oy", "oz"):
                assert 0 < fields[name] - low[name] < cells.one_hot_sizes[name] - 1, (seed, name)


def test_fetch_cell_of_goal_is_the_object_held_at_the_target():
    cells = FetchCells()
    goal = np.array([1.30, 0.70, 0.65])  # in the air: held
    obs = torch.zeros(1, 25, dtype=torch.float64)
    obs[0, 3:6] = torch.as_tensor(goal)  # object at the goal, the gripper around it
    key = int(cells.cells_from(obs, torch.as_tensor(goal)[None])[0])
    assert cells.cell_of_goal(goal) == key
    fields = _fields(cells, key)
    assert (fields["near"], fields["lifted"], fields["at_target"], fields["goal_bin"]) == (
        1, 1, 1, 0
    )  # fmt: skip
    on_table = _fields(cells, cells.cell_of_goal(np.array([1.30, 0.70, 0.4247])))
    assert (on_table["near"], on_table["lifted"], on_table["at_target"]) == (0, 0, 1)


def test_fetch_neighbours_move_the_object_one_grid_step():
    cells = FetchCells()
    key = _fetch_key(cells, near=1)
    around = cells.neighbours(np.array([key, DONE_CELL]))
    assert around.shape == (2, 4) and (around[1] == NO_NEIGHBOUR).all()
    moved = [_fields(cells, k) for k in around[0]]
    assert [(m["ox"], m["oy"]) for m in moved] == [(143, 137), (145, 137), (144, 136), (144, 138)]
    assert all(m["oz"] == 133 and m["near"] == 1 and m["goal_bin"] == 2 for m in moved)
    # at the workspace's edge there is no neighbour beyond it
    edge = cells.neighbours(np.array([_fetch_key(cells, ox=140, oy=141)]))[0]
    assert edge[0] == NO_NEIGHBOUR and edge[3] == NO_NEIGHBOUR
    assert edge[1] >= 0 and edge[2] >= 0


def test_fetch_workspace_is_checked():
    with pytest.raises(ValueError, match="workspace must be"):
        FetchCells(workspace=((1.0, 0.4, 0.4), (0.9, 1.1, 0.96)))


def test_fetch_goal_cells_put_an_object_off_the_workspace_at_its_edge():
    task_cells = make_goal_cells_fetch()
    obs = torch.zeros(3, 25, dtype=torch.float64)
    obs[:, 3:6] = torch.tensor([[1.30, 0.70, 0.02], [1.30, 0.70, 0.10], [0.50, -0.4, 0.02]])
    goal = torch.tensor([[1.30, 0.70, 0.6]] * 3, dtype=torch.float64)
    keys = task_cells.cells_from(obs, goal).numpy()
    assert keys[0] == keys[1]  # on the floor and falling: one cell, the lowest slot
    fields = [_fields(task_cells, k) for k in keys]
    assert [f["oz"] for f in fields] == [132, 132, 132] and (fields[2]["ox"], fields[2]["oy"]) == (
        140, 133
    )  # fmt: skip
    # exploration's cells keep every position
    free = FetchCells().cells_from(obs, goal).numpy()
    assert len(set(free.tolist())) == 3
    # what the policy sees: one encoding per key
    np.testing.assert_array_equal(
        task_cells.one_hot(keys).numpy(), FetchCells().one_hot(free).numpy()
    )


def make_goal_cells_fetch():
    from torchrl_goexplore.tasks import get_task

    return get_task("fetch").goal_cells("FetchPickAndPlace-v4")
