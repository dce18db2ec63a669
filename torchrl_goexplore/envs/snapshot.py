"""Simulator snapshots as self-describing, fixed-size ``uint8`` tensors.

A snapshot travels through tensordicts, ``ParallelEnv`` pipes, replay buffers and archive
files, so it is plain bytes with a small header, never a live simulator object:

``magic "GXSN" | version u8 | backend u8 | flags u16 | fingerprint u32 | length u32 | crc32 u32``
followed by ``length`` payload bytes and zero padding up to the fixed size.

The fingerprint identifies the simulator (ROM name, MuJoCo model sizes, ...), so a snapshot
taken in one environment is refused by another with a clear error instead of silently
restoring garbage. The CRC catches corrupt or truncated snapshots.

Backends know how to clone and restore one simulator kind:

* :class:`ALEBackend`: ``cloneState`` / ``restoreState`` of ale-py, serialized. ALE does not
  restore the screen, so for pixel observations the (zlib-compressed) screen is stored too.
* :class:`MujocoBackend`: ``mj_getState`` with ``mjSTATE_INTEGRATION`` then ``mj_forward``,
  plus what a gymnasium(-robotics) env keeps outside ``MjData``: the goal and the step counter
  of its ``TimeLimit`` wrapper.
"""

from __future__ import annotations

import abc
import struct
import zlib
from typing import Any

import numpy as np

__all__ = [
    "ALEBackend",
    "MujocoBackend",
    "ProtocolBackend",
    "SnapshotBackend",
    "SnapshotError",
    "decode_snapshot",
    "encode_snapshot",
    "find_backend",
    "snapshot_length",
]

MAGIC = b"GXSN"
VERSION = 1
_HEADER = struct.Struct("<4sBBHIII")
HEADER_SIZE = _HEADER.size


class SnapshotError(ValueError):
    """A snapshot that cannot be restored: corrupt, truncated, or from another env."""


def encode_snapshot(
    backend_id: int, fingerprint: int, payload: bytes, size: int | None = None
) -> np.ndarray:
    """Packs ``payload`` into a snapshot array of ``size`` bytes (or the exact size if None).

    Examples:
        >>> arr = encode_snapshot(1, 42, b"state", size=64)
        >>> arr.shape, arr.dtype
        ((64,), dtype('uint8'))
        >>> decode_snapshot(arr, backend_id=1, fingerprint=42)
        b'state'
    """
    total = HEADER_SIZE + len(payload)
    if size is None:
        size = total
    if total > size:
        raise SnapshotError(
            f"snapshot of {total} bytes does not fit snapshot_size={size}; "
            f"raise snapshot_size to at least {total}"
        )
    crc = zlib.crc32(payload) & 0xFFFFFFFF
    out = np.zeros(size, dtype=np.uint8)
    header = _HEADER.pack(
        MAGIC, VERSION, backend_id, 0, fingerprint & 0xFFFFFFFF, len(payload), crc
    )
    out[:HEADER_SIZE] = np.frombuffer(header, dtype=np.uint8)
    out[HEADER_SIZE:total] = np.frombuffer(payload, dtype=np.uint8)
    return out


def snapshot_length(arr: np.ndarray | bytes) -> int:
    """Number of meaningful bytes (header + payload) in a possibly padded snapshot."""
    buf = _as_bytes(arr)
    if len(buf) < HEADER_SIZE:
        raise SnapshotError(f"snapshot truncated: {len(buf)} bytes, header needs {HEADER_SIZE}")
    _, _, _, _, _, length, _ = _HEADER.unpack_from(buf)
    return HEADER_SIZE + length


def decode_snapshot(
    arr: np.ndarray | bytes, backend_id: int | None = None, fingerprint: int | None = None
) -> bytes:
    """Validates a snapshot and returns its payload.

    Raises:
        SnapshotError: bad magic or version, truncated or corrupt payload, or a snapshot made
            by another backend / another environment than the one expected.
    """
    buf = _as_bytes(arr)
    if len(buf) < HEADER_SIZE:
        raise SnapshotError(f"snapshot truncated: {len(buf)} bytes, header needs {HEADER_SIZE}")
    magic, version, backend, _, fp, length, crc = _HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise SnapshotError("not a snapshot (bad magic bytes): was it written by this library?")
    if version != VERSION:
        raise SnapshotError(f"snapshot format version {version}, this library reads {VERSION}")
    if backend_id is not None and backend != backend_id:
        raise SnapshotError(
            f"snapshot made by backend {_BACKEND_NAMES.get(backend, backend)!r}, "
            f"this env uses {_BACKEND_NAMES.get(backend_id, backend_id)!r}"
        )
    if fingerprint is not None and fp != (fingerprint & 0xFFFFFFFF):
        raise SnapshotError(
            "snapshot comes from another environment (fingerprint "
            f"{fp:#010x}, this env {fingerprint & 0xFFFFFFFF:#010x})"
        )
    payload = buf[HEADER_SIZE : HEADER_SIZE + length]
    if len(payload) != length:
        raise SnapshotError(f"snapshot truncated: payload has {len(payload)} of {length} bytes")
    if zlib.crc32(payload) & 0xFFFFFFFF != crc:
        raise SnapshotError("snapshot corrupt: checksum mismatch")
    return bytes(payload)


def _as_bytes(arr: Any) -> bytes:
    if isinstance(arr, (bytes, bytearray, memoryview)):
        return bytes(arr)
    if hasattr(arr, "numpy"):
        arr = arr.detach().cpu().numpy()
    arr = np.ascontiguousarray(arr)
    if arr.dtype != np.uint8:
        raise SnapshotError(f"snapshot must be a uint8 array, got dtype {arr.dtype}")
    return arr.tobytes()


def _unwrapped(env: Any) -> Any:
    return getattr(env, "unwrapped", env)


class SnapshotBackend(abc.ABC):
    """Clones and restores one kind of simulator held by a gymnasium env.

    Subclasses set ``backend_id`` (the byte stored in the header) and ``name``, and
    implement the abstract methods below.
    """

    backend_id: int = 0
    name: str = "base"

    @classmethod
    @abc.abstractmethod
    def supports(cls, env: Any) -> bool:
        """Whether this backend can snapshot ``env``."""

    @abc.abstractmethod
    def fingerprint(self, env: Any) -> int:
        """A 32-bit identity of the simulator (game, model sizes) stored in snapshots."""

    @abc.abstractmethod
    def clone(self, env: Any) -> bytes:
        """The payload that restores ``env`` to its current state."""

    @abc.abstractmethod
    def restore(self, env: Any, payload: bytes) -> Any:
        """Restores ``env`` and returns the gymnasium observation of the restored state."""

    @abc.abstractmethod
    def observation(self, env: Any) -> Any:
        """The gymnasium observation of the env's current state."""

    def snapshot(self, env: Any, size: int | None = None) -> np.ndarray:
        """Clones ``env`` into a snapshot array (see :func:`encode_snapshot`)."""
        return encode_snapshot(self.backend_id, self.fingerprint(env), self.clone(env), size)

    def load(self, env: Any, snapshot: np.ndarray | bytes) -> Any:
        """Validates ``snapshot`` for ``env``, restores it and returns the observation."""
        payload = decode_snapshot(snapshot, self.backend_id, self.fingerprint(env))
        return self.restore(env, payload)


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


class MujocoBackend(SnapshotBackend):
    """Snapshots of gymnasium / gymnasium-robotics MuJoCo envs.

    Payload: ``mjSTATE_INTEGRATION`` (time, qpos, qvel, act, warm start, controls, mocap,
    ...), the env's ``goal`` when it has one (robotics envs), and the ``TimeLimit`` step
    counter. Restoring calls ``mj_forward``, which recomputes the derived quantities (body
    and site positions) from the restored state. ``mj_step`` leaves those one integration
    behind, so an env whose step reads them (gymnasium-robotics Fetch) restores bit for bit
    only behind :class:`~torchrl_goexplore.envs.robotics.MujocoRefreshWrapper`, which
    refreshes them after every step.

    Examples:
        >>> import gymnasium as gym, gymnasium_robotics
        >>> gym.register_envs(gymnasium_robotics)
        >>> env = gym.make("FetchReach-v4")
        >>> _ = env.reset(seed=0)
        >>> backend = MujocoBackend()
        >>> snap = backend.snapshot(env)
        >>> _ = env.step(env.action_space.sample())
        >>> sorted(backend.load(env, snap))
        ['achieved_goal', 'desired_goal', 'observation']
    """

    backend_id = 2
    name = "mujoco"

    @classmethod
    def supports(cls, env: Any) -> bool:
        u = _unwrapped(env)
        return hasattr(u, "model") and hasattr(u, "data") and "mujoco" in type(u.model).__module__

    def fingerprint(self, env: Any) -> int:
        m = _unwrapped(env).model
        name = type(_unwrapped(env)).__name__
        return zlib.crc32(f"mujoco:{name}:{m.nq}:{m.nv}:{m.nu}:{m.nbody}:{m.nmocap}".encode())

    def clone(self, env: Any) -> bytes:
        import mujoco

        u = _unwrapped(env)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(u.model, spec), dtype=np.float64)
        mujoco.mj_getState(u.model, u.data, state, spec)
        goal = np.asarray(getattr(u, "goal", np.zeros(0)), dtype=np.float64).ravel()
        limit = _find_time_limit(env)
        steps = int(limit._elapsed_steps or 0) if limit is not None else -1
        return struct.pack("<IIq", state.size, goal.size, steps) + state.tobytes() + goal.tobytes()

    def restore(self, env: Any, payload: bytes) -> Any:
        import mujoco

        u = _unwrapped(env)
        n_state, n_goal, steps = struct.unpack_from("<IIq", payload)
        offset = struct.calcsize("<IIq")
        state = np.frombuffer(payload, dtype=np.float64, count=n_state, offset=offset).copy()
        offset += 8 * n_state
        goal = np.frombuffer(payload, dtype=np.float64, count=n_goal, offset=offset)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        if state.size != mujoco.mj_stateSize(u.model, spec):
            raise SnapshotError("MuJoCo state size does not match this model")
        mujoco.mj_setState(u.model, u.data, state, spec)
        mujoco.mj_forward(u.model, u.data)
        if n_goal:
            u.goal = goal.copy()
        limit = _find_time_limit(env)
        if limit is not None and steps >= 0:
            limit._elapsed_steps = steps
        return self.observation(env)

    def observation(self, env: Any) -> Any:
        return _unwrapped(env)._get_obs()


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
_BACKEND_NAMES = {b.backend_id: b.name for b in _BACKENDS}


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
