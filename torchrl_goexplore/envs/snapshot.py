"""Simulator snapshots as self-describing, fixed-size ``uint8`` tensors.

A snapshot travels through tensordicts, ``ParallelEnv`` pipes, replay buffers and archive
files, so it is plain bytes with a small header, never a live simulator object:

``magic "GXSN" | version u8 | backend u8 | layout u16 | fingerprint u32 | length u32 | crc32 u32``
followed by ``length`` payload bytes and zero padding up to the fixed size. ``layout`` is the
backend's payload layout revision.

An array of zeros means "no snapshot". Anything else must be a valid snapshot: the
fingerprint identifies the simulator (ROM name, MuJoCo model sizes, ...), so a snapshot taken
in one environment is refused by another with a clear error instead of silently restoring
garbage, and the CRC and the zero padding catch corrupt or truncated snapshots.

Backends (:class:`SnapshotBackend`, implemented in
:mod:`~torchrl_goexplore.envs.snapshot_backends`) know how to clone and restore one
simulator kind:

* :class:`~torchrl_goexplore.envs.snapshot_backends.ALEBackend`: ``cloneState`` /
  ``restoreState`` of ale-py, serialized. ALE does not restore the screen, so for pixel
  observations the (zlib-compressed) screen is stored too.
* :class:`~torchrl_goexplore.envs.snapshot_backends.MujocoBackend`: ``mj_getState`` with
  ``mjSTATE_INTEGRATION``, the quantities MuJoCo derived during the last step where they
  differ from a recomputation at the restored state (body positions, contact forces, ...),
  plus what a gymnasium(-robotics) env keeps outside ``MjData``: the goal and the step
  counter of its ``TimeLimit`` wrapper.
"""

from __future__ import annotations

import abc
import struct
import zlib
from typing import Any

import numpy as np

__all__ = [
    "SnapshotBackend",
    "SnapshotError",
    "decode_snapshot",
    "encode_snapshot",
    "snapshot_length",
]

MAGIC = b"GXSN"
VERSION = 1
_HEADER = struct.Struct("<4sBBHIII")
HEADER_SIZE = _HEADER.size


class SnapshotError(ValueError):
    """A snapshot that cannot be restored: corrupt, truncated, or from another env."""


def encode_snapshot(
    backend_id: int, fingerprint: int, payload: bytes, size: int | None = None, layout: int = 0
) -> np.ndarray:
    """Packs ``payload`` into a snapshot array of ``size`` bytes (or the exact size if None).

    ``layout`` is the backend's payload layout revision, checked by :func:`decode_snapshot`.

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
        MAGIC, VERSION, backend_id, layout, fingerprint & 0xFFFFFFFF, len(payload), crc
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
    arr: np.ndarray | bytes,
    backend_id: int | None = None,
    fingerprint: int | None = None,
    layout: int | None = None,
) -> bytes:
    """Validates a snapshot and returns its payload.

    Checks, in this order: dtype (``uint8``), header size, magic bytes, format version,
    backend, payload layout, fingerprint, length, checksum and zero padding. Expectations
    left ``None`` are not checked.

    Raises:
        SnapshotError: anything that is not a valid snapshot, an all-zero array ("no
            snapshot") included, or a snapshot made by another backend / environment than
            the one expected. The message names the reason.

    Examples:
        >>> arr = encode_snapshot(1, 42, b"state", size=64)
        >>> arr[40] = 7  # a byte in the padding
        >>> try:
        ...     decode_snapshot(arr)
        ... except SnapshotError as err:
        ...     print(err)
        snapshot corrupt: non-zero bytes after the payload
    """
    buf = _as_bytes(arr)
    if len(buf) < HEADER_SIZE:
        raise SnapshotError(f"snapshot truncated: {len(buf)} bytes, header needs {HEADER_SIZE}")
    magic, version, backend, found_layout, fp, length, crc = _HEADER.unpack_from(buf)
    if magic != MAGIC:
        if _is_zero(buf[:HEADER_SIZE]):
            raise SnapshotError(
                "not a snapshot: the header is all zeros but bytes follow it (an all-zero "
                "entry means no snapshot)"
                if not _is_zero(buf)
                else "no snapshot (all zeros)"
            )
        raise SnapshotError("not a snapshot (bad magic bytes): was it written by this library?")
    if version != VERSION:
        raise SnapshotError(f"snapshot format version {version}, this library reads {VERSION}")
    if backend_id is not None and backend != backend_id:
        raise SnapshotError(
            f"snapshot made by backend {_backend_name(backend)!r}, "
            f"this env uses {_backend_name(backend_id)!r}"
        )
    if layout is not None and found_layout != layout:
        raise SnapshotError(
            f"snapshot payload layout {found_layout}, this backend reads layout {layout}: "
            "take the snapshot again with this version of the library"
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
    if not _is_zero(buf[HEADER_SIZE + length :]):
        raise SnapshotError("snapshot corrupt: non-zero bytes after the payload")
    return bytes(payload)


def _backend_name(backend_id: int) -> str | int:
    """The name of the backend with ``backend_id`` (the id itself for an unknown one)."""
    names = {b.backend_id: b.name for b in SnapshotBackend.__subclasses__()}
    return names.get(backend_id, backend_id)


def _is_zero(buf: bytes) -> bool:
    return buf.count(0) == len(buf)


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

    Subclasses set ``backend_id`` (the byte stored in the header), ``name`` and ``layout``
    (the revision of their payload layout, stored in the header and checked on load), and
    implement the abstract methods below.
    """

    backend_id: int = 0
    name: str = "base"
    layout: int = 0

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

    def default_size(self, env: Any) -> int:
        """A fixed snapshot size (bytes) that holds any snapshot of ``env``."""
        return 16384

    def restore_starts_episode(self, env: Any) -> bool:
        """Whether a restore alone puts ``env`` where a reset and then the restore would,
        with no random stream left where the reset would have left it: then a caller that
        restores right after a reset may skip the reset. ``False`` unless a backend knows."""
        return False

    def snapshot(self, env: Any, size: int | None = None) -> np.ndarray:
        """Clones ``env`` into a snapshot array (see :func:`encode_snapshot`)."""
        return encode_snapshot(
            self.backend_id, self.fingerprint(env), self.clone(env), size, self.layout
        )

    def decode(self, env: Any, snapshot: np.ndarray | bytes) -> bytes:
        """Validates ``snapshot`` for ``env`` (see :func:`decode_snapshot`); returns the payload."""
        return decode_snapshot(snapshot, self.backend_id, self.fingerprint(env), self.layout)

    def load(self, env: Any, snapshot: np.ndarray | bytes) -> Any:
        """Validates ``snapshot`` for ``env``, restores it and returns the observation."""
        return self.restore(env, self.decode(env, snapshot))
