"""The snapshot backends: ALE, MuJoCo, and envs that serialise their own state.

:func:`find_backend` picks the backend of a gymnasium env; each writes and reads the
payload of a :mod:`~torchrl_goexplore.envs.snapshot` snapshot.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np

from torchrl_goexplore.envs.snapshot import (
    HEADER_SIZE,
    SnapshotBackend,
    SnapshotError,
    _unwrapped,
)

__all__ = ["DERIVED_FIELDS", "ALEBackend", "MujocoBackend", "ProtocolBackend", "find_backend"]

#: ``MjData`` fields that MuJoCo derives from the state (kinematics, velocities, forces,
#: sensors). After ``mj_step`` they describe the state before its last integration, and
#: gymnasium envs read them between steps (Ant reads ``xpos`` before stepping and
#: ``cfrc_ext`` for its observation and contact cost). A snapshot stores those that differ from
#: a recomputation at the snapshot's state. The order is part of the payload layout.
DERIVED_FIELDS: tuple[str, ...] = (
    "xpos",
    "xquat",
    "xmat",
    "xipos",
    "ximat",
    "xanchor",
    "xaxis",
    "geom_xpos",
    "geom_xmat",
    "site_xpos",
    "site_xmat",
    "cam_xpos",
    "cam_xmat",
    "light_xpos",
    "light_xdir",
    "subtree_com",
    "cdof",
    "cinert",
    "ten_length",
    "actuator_length",
    "cvel",
    "cdof_dot",
    "ten_velocity",
    "actuator_velocity",
    "actuator_force",
    "qfrc_bias",
    "qfrc_passive",
    "qfrc_actuator",
    "qfrc_smooth",
    "qacc_smooth",
    "qfrc_constraint",
    "qacc",
    "cacc",
    "cfrc_int",
    "cfrc_ext",
    "subtree_linvel",
    "subtree_angmom",
    "sensordata",
    "energy",
)


class ALEBackend(SnapshotBackend):
    """Snapshots of ale-py's ``AtariEnv`` (any ROM).

    The payload is the serialized ``ALEState`` and, for pixel observations
    (``obs_type`` ``"rgb"`` or ``"grayscale"``), the compressed screen, since
    ``restoreState`` leaves the screen buffer as it was.

    Examples:
        >>> import gymnasium as gym, ale_py
        >>> gym.register_envs(ale_py)
        >>> env = gym.make("ALE/Pong-v5", obs_type="ram", repeat_action_probability=0.0)
        >>> _ = env.reset(seed=0)
        >>> backend = ALEBackend()
        >>> snap = backend.snapshot(env)
        >>> _ = env.step(2)
        >>> obs = backend.load(env, snap)
        >>> obs.shape
        (128,)
    """

    backend_id = 1
    name = "ale"

    @classmethod
    def supports(cls, env: Any) -> bool:
        return hasattr(_unwrapped(env), "ale")

    def fingerprint(self, env: Any) -> int:
        u = _unwrapped(env)
        game = getattr(u, "_game", None) or getattr(u, "game", None) or str(getattr(u, "spec", ""))
        return zlib.crc32(f"ale:{game}".encode())

    def _obs_type(self, env: Any) -> str:
        return getattr(_unwrapped(env), "_obs_type", "rgb")

    def default_size(self, env: Any) -> int:
        """16 kB for RAM observations, 64 kB with the screen of pixel observations."""
        return 16384 if self._obs_type(env) == "ram" else 65536

    def restore_starts_episode(self, env: Any) -> bool:
        """``True`` for a bare ``AtariEnv`` without sticky actions: the state holds the
        episode's frame counters, and ALE's reset draws only the sticky-action stream (a
        wrapper may keep episode state of its own, such as a time limit's count)."""
        u = _unwrapped(env)
        return env is u and float(u.ale.getFloat("repeat_action_probability")) == 0.0

    def clone(self, env: Any) -> bytes:
        u = _unwrapped(env)
        state = u.ale.cloneState().serialize()
        obs_type = self._obs_type(env)
        if obs_type == "rgb":
            screen = zlib.compress(u.ale.getScreenRGB().tobytes(), 1)
        elif obs_type == "grayscale":
            screen = zlib.compress(u.ale.getScreenGrayscale().tobytes(), 1)
        else:
            screen = b""
        return struct.pack("<I", len(state)) + state + screen

    def restore(self, env: Any, payload: bytes) -> Any:
        import ale_py

        u = _unwrapped(env)
        (n,) = struct.unpack_from("<I", payload)
        state = ale_py.ALEState(payload[4 : 4 + n])
        u.ale.restoreState(state)
        screen = payload[4 + n :]
        obs_type = self._obs_type(env)
        if obs_type == "ram":
            return u.ale.getRAM().copy()
        h, w = u.ale.getScreenDims()
        shape = (h, w, 3) if obs_type == "rgb" else (h, w)
        if not screen:
            raise SnapshotError(f"snapshot holds no screen but the env observes {obs_type!r}")
        return np.frombuffer(zlib.decompress(screen), dtype=np.uint8).reshape(shape).copy()

    @staticmethod
    def screen_of(payload: bytes, shape: tuple[int, ...]) -> np.ndarray:
        """Decodes the screen stored in an ALE payload (``shape`` (210, 160) for grey)."""
        (n,) = struct.unpack_from("<I", payload)
        screen = payload[4 + n :]
        if not screen:
            raise SnapshotError("snapshot holds no screen (the env observed RAM)")
        return np.frombuffer(zlib.decompress(screen), dtype=np.uint8).reshape(shape)

    def observation(self, env: Any) -> Any:
        u = _unwrapped(env)
        obs_type = self._obs_type(env)
        if obs_type == "ram":
            return u.ale.getRAM().copy()
        if obs_type == "grayscale":
            return u.ale.getScreenGrayscale()
        return u.ale.getScreenRGB()


def _find_time_limit(env: Any) -> Any:
    while env is not None:
        if hasattr(env, "_elapsed_steps"):
            return env
        env = getattr(env, "env", None)
    return None


_MJ_HEAD = struct.Struct("<IIqI")


_MJ_FIELD = struct.Struct("<BI")


class MujocoBackend(SnapshotBackend):
    """Snapshots of gymnasium / gymnasium-robotics MuJoCo envs, exact in replay.

    Payload: a header (sizes and the ``TimeLimit`` step counter), then, zlib-compressed,
    ``mjSTATE_INTEGRATION`` (time, qpos, qvel, act, warm start, controls, mocap, applied
    forces, ...), the env's ``goal`` when it has one (robotics envs), and the derived
    quantities of :data:`DERIVED_FIELDS` that differ from a recomputation at the stored
    state.

    The integration state alone determines every later ``mj_step`` bit for bit. It does not
    determine what an env reads *between* steps: ``mj_step`` leaves body positions,
    velocities and forces as they were before its last integration, and gymnasium calls
    ``mj_rnePostConstraint`` after it for the contact forces. Ant-v5 reads the torso
    position before stepping (its forward reward) and ``cfrc_ext`` in its observation; Fetch
    reads body positions in its mocap action. A restore therefore sets the state, recomputes
    (``mj_forward``, ``mj_rnePostConstraint``) and writes back the stored quantities, so the
    restored env reads what the original read, and its observations and rewards repeat the
    original run's exactly. Quantities outside :data:`DERIVED_FIELDS` (the mass matrix,
    the contact list and constraint arrays) are those of the restored state.

    Examples:
        >>> import gymnasium as gym
        >>> env = gym.make("Ant-v5")
        >>> _ = env.reset(seed=0)
        >>> _ = env.action_space.seed(0)
        >>> for _ in range(10):
        ...     _ = env.step(env.action_space.sample())
        >>> backend = MujocoBackend()
        >>> snap = backend.snapshot(env, size=backend.default_size(env))
        >>> action = env.action_space.sample()
        >>> obs, reward, *_ = env.step(action)
        >>> other = gym.make("Ant-v5")
        >>> _ = other.reset(seed=1)
        >>> _ = backend.load(other, snap)
        >>> obs2, reward2, *_ = other.step(action)
        >>> bool((obs == obs2).all()), bool(reward == reward2)
        (True, True)
    """

    backend_id = 2
    name = "mujoco"
    layout = 2

    def __init__(self) -> None:
        self._scratch: dict[int, tuple[Any, Any]] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._scratch = {}

    @classmethod
    def supports(cls, env: Any) -> bool:
        u = _unwrapped(env)
        return hasattr(u, "model") and hasattr(u, "data") and "mujoco" in type(u.model).__module__

    def fingerprint(self, env: Any) -> int:
        m = _unwrapped(env).model
        name = type(_unwrapped(env)).__name__
        dims = (
            m.nq, m.nv, m.nu, m.na, m.nbody, m.njnt, m.ngeom, m.nsite, m.ncam, m.nlight,
            m.ntendon, m.nsensordata, m.nmocap, m.neq, m.nuserdata,
        )  # fmt: skip
        return zlib.crc32(f"mujoco:{name}:{dims}".encode())

    def default_size(self, env: Any) -> int:
        """A bound on this model's snapshots, in whole kB, at least 8 kB."""
        import mujoco

        u = _unwrapped(env)
        goal = np.asarray(getattr(u, "goal", np.zeros(0))).size
        n_state = mujoco.mj_stateSize(u.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        derived = sum(_MJ_FIELD.size + getattr(u.data, f).nbytes for f in DERIVED_FIELDS)
        body = 8 * (n_state + goal) + derived
        bound = HEADER_SIZE + _MJ_HEAD.size + body + 5 * (body // 16383 + 1) + 6  # zlib worst
        return max(8192, -(-bound // 1024) * 1024)

    @staticmethod
    def _get_state(m: Any, d: Any) -> np.ndarray:
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec), dtype=np.float64)
        mujoco.mj_getState(m, d, state, spec)
        return state

    @staticmethod
    def _set_and_recompute(m: Any, d: Any, state: np.ndarray) -> None:
        import mujoco

        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)

    def _recomputed(self, m: Any, state: np.ndarray) -> Any:
        """A scratch ``MjData`` of model ``m`` set to ``state`` and recomputed."""
        import mujoco

        entry = self._scratch.get(id(m))
        if entry is None or entry[0] is not m:
            entry = (m, mujoco.MjData(m))
            self._scratch[id(m)] = entry
        self._set_and_recompute(m, entry[1], state)
        return entry[1]

    def clone(self, env: Any) -> bytes:
        u = _unwrapped(env)
        m, d = u.model, u.data
        state = self._get_state(m, d)
        fresh = self._recomputed(m, state)
        records = []
        for i, field in enumerate(DERIVED_FIELDS):
            now = getattr(d, field).tobytes()
            if now != getattr(fresh, field).tobytes():
                records.append(_MJ_FIELD.pack(i, len(now)) + now)
        goal = np.asarray(getattr(u, "goal", np.zeros(0)), dtype=np.float64).ravel()
        limit = _find_time_limit(env)
        steps = int(limit._elapsed_steps or 0) if limit is not None else -1
        body = state.tobytes() + goal.tobytes() + b"".join(records)
        # the integration state is mostly zeros (applied forces, unused warm starts):
        # compressed, a FetchPickAndPlace snapshot takes about 0.7 kB instead of 2.4 kB
        head = _MJ_HEAD.pack(state.size, goal.size, steps, len(body))
        return head + zlib.compress(body, 1)

    def _parse(self, env: Any, payload: bytes) -> tuple[np.ndarray, np.ndarray, int, list]:
        import mujoco

        u = _unwrapped(env)
        if len(payload) < _MJ_HEAD.size:
            raise SnapshotError("MuJoCo snapshot payload too short")
        n_state, n_goal, steps, n_body = _MJ_HEAD.unpack_from(payload)
        if n_state != mujoco.mj_stateSize(u.model, mujoco.mjtState.mjSTATE_INTEGRATION):
            raise SnapshotError("MuJoCo state size does not match this model")
        try:
            body = zlib.decompress(payload[_MJ_HEAD.size :])
        except zlib.error as err:
            raise SnapshotError(f"MuJoCo snapshot payload is corrupt ({err})") from None
        if len(body) != n_body or n_body < 8 * (n_state + n_goal):
            raise SnapshotError("MuJoCo snapshot payload has the wrong length")
        state = np.frombuffer(body, dtype=np.float64, count=n_state).copy()
        offset = 8 * n_state
        goal = np.frombuffer(body, dtype=np.float64, count=n_goal, offset=offset).copy()
        offset += 8 * n_goal
        fields, pos = [], offset
        while pos < len(body):
            if pos + _MJ_FIELD.size > len(body):
                raise SnapshotError("MuJoCo snapshot holds a cut derived field")
            i, n = _MJ_FIELD.unpack_from(body, pos)
            pos += _MJ_FIELD.size
            if i >= len(DERIVED_FIELDS) or getattr(u.data, DERIVED_FIELDS[i]).nbytes != n:
                raise SnapshotError("MuJoCo snapshot holds a derived field this model lacks")
            if pos + n > len(body):
                raise SnapshotError("MuJoCo snapshot holds a cut derived field")
            fields.append((DERIVED_FIELDS[i], body[pos : pos + n]))
            pos += n
        return state, goal, steps, fields

    def restore(self, env: Any, payload: bytes) -> Any:
        u = _unwrapped(env)
        state, goal, steps, fields = self._parse(env, payload)
        self._set_and_recompute(u.model, u.data, state)
        for field, raw in fields:
            target = getattr(u.data, field)
            target[...] = np.frombuffer(raw, dtype=target.dtype).reshape(target.shape)
        if goal.size:
            u.goal = goal
        limit = _find_time_limit(env)
        if limit is not None and steps >= 0:
            limit._elapsed_steps = steps
        return self.observation(env)

    def observation(self, env: Any) -> Any:
        u = _unwrapped(env)
        agent = _maze_agent(u)
        if agent is not None:
            obs = agent._get_obs()
            # PointMaze's point env answers (observation, info), AntMaze's ant the array
            return u._get_obs(obs[0] if isinstance(obs, tuple) else obs)
        return u._get_obs()


def _maze_agent(env: Any) -> Any:
    """The agent env inside a gymnasium-robotics maze (``point_env`` / ``ant_env``): the
    maze builds its observation dict from the agent's observation array."""
    for name in ("point_env", "ant_env"):
        agent = getattr(env, name, None)
        if agent is not None:
            return agent
    return None


class ProtocolBackend(SnapshotBackend):
    """The generic fallback: any gymnasium env that serialises its own state.

    The unwrapped env implements ``get_sim_state() -> bytes`` (everything that determines
    the future: positions, counters, RNG) and ``set_sim_state(payload) -> observation``.
    The fingerprint is the env class name plus an optional ``sim_fingerprint()`` string, so
    a snapshot from another kind of env is refused.

    Examples:
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> env = CodeCorridorEnv(length=5)
        >>> _ = env.reset(seed=0)
        >>> snap = ProtocolBackend().snapshot(env)
        >>> _ = env.step(0)
        >>> int(ProtocolBackend().load(env, snap).argmax())  # back at position 0
        0
    """

    backend_id = 4
    name = "protocol"

    @classmethod
    def supports(cls, env: Any) -> bool:
        u = _unwrapped(env)
        return callable(getattr(u, "get_sim_state", None)) and callable(
            getattr(u, "set_sim_state", None)
        )

    def fingerprint(self, env: Any) -> int:
        u = _unwrapped(env)
        extra = u.sim_fingerprint() if callable(getattr(u, "sim_fingerprint", None)) else ""
        return zlib.crc32(f"protocol:{type(u).__name__}:{extra}".encode())

    def clone(self, env: Any) -> bytes:
        return bytes(_unwrapped(env).get_sim_state())

    def restore(self, env: Any, payload: bytes) -> Any:
        obs = _unwrapped(env).set_sim_state(payload)
        limit = _find_time_limit(env)
        if limit is not None:
            steps = getattr(_unwrapped(env), "elapsed_steps", None)
            if steps is not None:
                limit._elapsed_steps = int(steps)
        return obs

    def observation(self, env: Any) -> Any:
        return _unwrapped(env).sim_observation()


_BACKENDS: tuple[type[SnapshotBackend], ...] = (ALEBackend, MujocoBackend, ProtocolBackend)


def find_backend(env: Any) -> SnapshotBackend:
    """Returns the snapshot backend for a gymnasium env.

    Raises:
        TypeError: no backend knows this env; the message lists the supported kinds.
    """
    for backend in _BACKENDS:
        if backend.supports(env):
            return backend()
    raise TypeError(
        f"no snapshot backend for {type(_unwrapped(env)).__name__}: supported are ALE "
        "(ale-py AtariEnv), MuJoCo (gymnasium / gymnasium-robotics envs with model and data), "
        "gymnasium envs with get_sim_state / set_sim_state, and TorchRL envs with "
        "_supports_set_state (see StateRestoreTransform)"
    )
