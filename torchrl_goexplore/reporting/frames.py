"""Frames of envs and video files: the screens of Atari and MuJoCo envs, a caption band,
and the writer of ``.mp4`` / ``.webm`` / ``.gif`` files that :mod:`~torchrl_goexplore.
reporting.video` builds its videos of runs from."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMATS", "FrameSource", "overlay", "write_video"]

# extension -> (ffmpeg codec, output pixel format); GIF is written by Pillow
FORMATS = {".mp4": ("libx264", "yuv420p"), ".webm": ("libvpx-vp9", "yuv420p"), ".gif": None}


class FrameSource:
    """RGB frames of a gymnasium env's current state, for Atari and MuJoCo envs.

    Atari: the emulator's screen, pixels doubled (210x160 -> 420x320). MuJoCo: an offscreen
    render of ``height`` x ``width`` on a GL context of its own, so that no display is
    needed: EGL unless ``MUJOCO_GL`` names another backend (``osmesa``, ``glfw``).

    Args:
        env: the gymnasium env (wrappers allowed).
        width: MuJoCo frame width.
        height: MuJoCo frame height.
        camera: MuJoCo free-camera settings (``distance``, ``azimuth``, ``elevation``,
            ``lookat``) over MuJoCo's default view of the whole model: the task's
            :attr:`~torchrl_goexplore.tasks.Task.video_camera`.
    """

    def __init__(
        self,
        env: Any,
        width: int = 480,
        height: int = 360,
        camera: dict[str, Any] | None = None,
    ) -> None:
        self.env = env
        self._camera_settings = dict(camera or {})
        u = env.unwrapped
        self._ale = getattr(u, "ale", None)
        self._gl = None
        if self._ale is None:
            if not (hasattr(u, "model") and hasattr(u, "data")):
                raise ValueError(f"no frames for {type(u).__name__}: Atari or MuJoCo envs only")
            self._open_mujoco(u, width, height)

    def _open_mujoco(self, u: Any, width: int, height: int) -> None:
        import importlib

        import mujoco

        backend = os.environ.get("MUJOCO_GL") or ("glfw" if os.environ.get("DISPLAY") else "egl")
        if backend not in ("egl", "osmesa", "glfw"):
            raise ValueError(f"MUJOCO_GL must be egl, osmesa or glfw for videos, got {backend!r}")
        gl = importlib.import_module(f"mujoco.{backend}").GLContext(width, height)
        gl.make_current()
        self._gl, self._size = gl, (width, height)
        model = u.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, self._camera)
        for key, value in self._camera_settings.items():
            if key == "lookat":
                self._camera.lookat[:] = value
            else:
                setattr(self._camera, key, value)
        self._option = mujoco.MjvOption()

    def frame(self) -> np.ndarray:
        """The current state as an ``[H, W, 3]`` uint8 image."""
        if self._ale is not None:
            screen = self._ale.getScreenRGB()
            return np.repeat(np.repeat(screen, 2, axis=0), 2, axis=1)
        import mujoco

        u = self.env.unwrapped
        if hasattr(u, "_render_callback"):
            u._render_callback()  # moves the goal marker to the goal, as the env's own render
        self._gl.make_current()
        width, height = self._size
        mujoco.mjv_updateScene(
            u.model,
            u.data,
            self._option,
            None,
            self._camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self._scene,
        )
        viewport = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(viewport, self._scene, self._context)
        pixels = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(pixels, None, viewport, self._context)
        return np.flipud(pixels).copy()

    def close(self) -> None:
        """Frees the GL context (MuJoCo only)."""
        if self._gl is not None:
            self._context.free()
            self._gl.free()
            self._gl = None


def overlay(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with a black band on top holding ``text`` in white.

    Examples:
        >>> out = overlay(np.zeros((40, 64, 3), dtype=np.uint8), "score 100")
        >>> out.shape, bool(out[:20].max() == 255), bool(out[20:].max() == 0)
        ((60, 64, 3), True, True)
    """
    from PIL import Image, ImageDraw, ImageFont

    band = 20
    h, w = frame.shape[:2]
    image = Image.new("RGB", (w, h + band))
    image.paste(Image.fromarray(np.ascontiguousarray(frame[..., :3])), (0, band))
    draw = ImageDraw.Draw(image)
    draw.text((4, 3), text, fill=(255, 255, 255), font=ImageFont.load_default(size=13))
    return np.asarray(image)


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 30.0) -> int:
    """Writes ``frames`` (``[H, W, 3]`` uint8, all of one size) to ``path``.

    The extension picks the format (:data:`FORMATS`). Returns the number of frames.

    Examples:
        >>> import tempfile
        >>> frames = [np.full((32, 48, 3), 40 * i, dtype=np.uint8) for i in range(5)]
        >>> path = Path(tempfile.mkdtemp()) / "clip.gif"
        >>> write_video(frames, path, fps=10), path.stat().st_size > 0
        (5, True)
    """
    import imageio.v2 as iio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out must end with one of {tuple(FORMATS)}, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        writer = iio.get_writer(path, mode="I", duration=1000 / fps, loop=0)
    else:
        codec, pix_fmt = FORMATS[suffix]
        params = ["-deadline", "realtime", "-cpu-used", "8", "-b:v", "0", "-crf", "34"]
        writer = iio.get_writer(
            path,
            fps=fps,
            codec=codec,
            pixelformat=pix_fmt,
            macro_block_size=2,
            ffmpeg_log_level="error",
            ffmpeg_params=params if suffix == ".webm" else ["-crf", "23"],
        )
    count = 0
    try:
        for frame in frames:
            writer.append_data(frame)
            count += 1
    finally:
        writer.close()
    if count == 0:
        path.unlink(missing_ok=True)
        raise ValueError("no frames to write")
    return count
