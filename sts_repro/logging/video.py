"""Off-screen rendered videos of a rollout, encoded as H.264 MP4.

Frames are rendered with MuJoCo's OpenGL renderer in an off-screen buffer (EGL, or
OSMesa when EGL does not work), annotated with OpenCV and encoded with PyAV's libx264
in ``yuv420p`` without B-frames. H.264 is one of the codecs the rerun viewer plays
(OpenCV's own ``mp4v`` output is refused by rerun, and OpenCV-headless has no H.264
encoder); without B-frames every frame's presentation time equals its decode time, so
the frame timestamps read back from the file map one to one onto the rendered frames.

The GL backend is probed once per process in a fresh interpreter, because PyOpenGL
binds its platform (EGL or OSMesa) on first import and cannot switch afterwards: a
failed EGL attempt in this process would rule out the OSMesa fallback.
"""

from __future__ import annotations

import copy
import functools
import importlib
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import av
import cv2
import mujoco
import numpy as np

from sts_repro.artifacts import atomic_path
from sts_repro.reference.trajectory import PHASES

if TYPE_CHECKING:
    from sts_repro.evaluation.rollout import Rollout

GL_BACKENDS: tuple[str, ...] = ("egl", "osmesa")

OverlayFn = Callable[[int], Sequence[str]]


class RenderBackendError(RuntimeError):
    """No MuJoCo off-screen OpenGL backend works in this environment."""


class VideoInputError(ValueError):
    """The arrays or settings given to the renderer are inconsistent."""


@dataclass(frozen=True)
class Video:
    """An encoded video and where its frames sit in simulation time.

    Attributes
    ----------
    path : the MP4 file.
    frame_count : number of encoded frames.
    frame_times_s : (frame_count,) simulation time in s of the state shown by each frame.
    sample_indices : (frame_count,) index of each frame's state in the rollout arrays.
    fps : frame rate of the file in frames per s.
    width, height : frame size in pixels.
    backend : the GL backend that rendered the frames (``egl`` or ``osmesa``).
    render_s, encode_s : wall time in s spent rendering (incl. overlay) and encoding.
    """

    path: Path
    frame_count: int
    frame_times_s: np.ndarray
    sample_indices: np.ndarray
    fps: float
    width: int
    height: int
    backend: str
    render_s: float
    encode_s: float


def frame_indices(times_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of the samples nearest to a uniform grid at ``rate_hz`` over ``times_s``.

    The grid is :math:`t_j = t_0 + j / f` for :math:`j = 0 \\dots \\lfloor (t_{K-1} - t_0) f
    \\rfloor`, so a 10 s rollout at 30 fps gives 301 frames, the first at :math:`t_0`.

    Parameters
    ----------
    times_s : (K,) increasing sample times in s (e.g. the 1 kHz rollout clock).
    rate_hz : output rate in Hz; must not exceed the sample rate.
    """
    times_s = np.asarray(times_s, dtype=float)
    if times_s.ndim != 1 or times_s.size == 0:
        raise VideoInputError(f"times_s must be a non-empty 1-D array, got shape {times_s.shape}")
    if not rate_hz > 0:
        raise VideoInputError(f"rate must be positive, got {rate_hz!r} Hz")
    if times_s.size > 1 and np.any(np.diff(times_s) <= 0):
        raise VideoInputError("times_s must be strictly increasing")
    duration_s = times_s[-1] - times_s[0]
    # A small tolerance keeps the last grid point when the duration is an exact multiple
    # of the frame period but accumulated float error puts it a hair short.
    n = int(np.floor(duration_s * rate_hz + 1e-6)) + 1
    grid = times_s[0] + np.arange(n) / rate_hz
    right = np.clip(np.searchsorted(times_s, grid), 1, max(times_s.size - 1, 1))
    left = right - 1
    if times_s.size == 1:
        return np.zeros(n, dtype=np.int64)
    nearer_left = (grid - times_s[left]) <= (times_s[right] - grid)
    return np.where(nearer_left, left, right).astype(np.int64)


def hold_last_finite(qpos: np.ndarray) -> np.ndarray:
    """``qpos`` with each row holding a non-finite value replaced by the last finite row.

    A diverged rollout can end on NaN; MuJoCo cannot pose (or draw) such a state, so the
    video and the scene freeze on the last valid one instead. Rows before the first
    finite row take that row.
    """
    qpos = np.asarray(qpos, dtype=float)
    finite = np.isfinite(qpos).all(axis=1)
    if finite.all():
        return qpos
    if not finite.any():
        raise VideoInputError("qpos has no finite row to draw")
    source = np.where(finite, np.arange(finite.size), -1)
    source = np.maximum.accumulate(source)
    source[source < 0] = np.flatnonzero(finite)[0]
    return qpos[source]


_PROBE = """
import mujoco
from mujoco.{backend} import GLContext
ctx = GLContext(16, 16)
ctx.make_current()
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='.1'/></worldbody></mujoco>")
gpu = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, gpu)
gpu.free()
ctx.free()
"""


def _probe(backend: str) -> str | None:
    """Try ``backend`` in a fresh interpreter; None if it works, else the reason (one line)."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE.format(backend=backend)],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    except subprocess.TimeoutExpired:
        return "probe timed out"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


@functools.cache
def gl_backend() -> str:
    """The off-screen GL backend this process renders with (``egl`` or ``osmesa``).

    Preference: ``MUJOCO_GL`` if it names one of :data:`GL_BACKENDS`, then EGL, then
    OSMesa. If PyOpenGL is already loaded, its platform is the only one usable here.

    Raises
    ------
    RenderBackendError
        One line naming each backend tried and why it failed.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = [requested] if requested in GL_BACKENDS else []
    order += [b for b in GL_BACKENDS if b not in order]
    locked = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower() if _opengl_loaded() else ""

    failures: dict[str, str] = {}
    for backend in order:
        reason = _probe(backend)
        if reason is None:
            if locked and locked != backend:
                raise RenderBackendError(
                    f"MuJoCo off-screen rendering: PyOpenGL is already loaded with platform "
                    f"{locked!r} ({failures.get(locked, 'not usable')}); {backend} works: "
                    f"run with MUJOCO_GL={backend} PYOPENGL_PLATFORM={backend}"
                )
            return backend
        failures[backend] = reason
    tried = "; ".join(f"MUJOCO_GL={b}: {r}" for b, r in failures.items())
    raise RenderBackendError(f"no MuJoCo off-screen GL backend works here ({tried})")


def _opengl_loaded() -> bool:
    return "OpenGL.platform" in sys.modules


def _gl_context_class(backend: str) -> type:
    if not _opengl_loaded():
        # PyOpenGL reads this on first import; the Makefile may have set it to another
        # platform that the probe just found not to work.
        os.environ["PYOPENGL_PLATFORM"] = backend
    return importlib.import_module(f"mujoco.{backend}").GLContext


class OffscreenRenderer:
    """RGB frames of a MuJoCo model from a named camera, in an off-screen GL buffer.

    Equivalent to ``mujoco.Renderer`` for RGB images, but the GL context comes from the
    backend chosen by :func:`gl_backend` rather than from ``MUJOCO_GL`` as it was when
    ``mujoco`` was first imported (the plant imports ``mujoco`` long before any video is
    rendered). Shadows, reflections and multisample anti-aliasing are off by default:
    with Mesa on the CPU each costs several times the frame time (measured per 640x480
    frame of the plant: 4x multisampling 18-20 ms against 5 ms without; shadows about
    60 ms against 10 ms on a small chain).

    Poses are computed from ``qpos`` with ``mj_kinematics``, ``mj_comPos`` and
    ``mj_camlight`` (enough for fixed and tracking cameras; no dynamics).
    """

    def __init__(
        self,
        model: Any,
        *,
        width: int,
        height: int,
        camera: str,
        shadows: bool = False,
        reflections: bool = False,
        multisamples: int = 0,
    ) -> None:
        self.backend = gl_backend()
        self.width, self.height = int(width), int(height)
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id < 0:
            names = [
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)
            ]
            listed = ", ".join(map(str, names)) or "none"
            raise VideoInputError(f"model has no camera named {camera!r} (cameras: {listed})")
        # A private copy: the off-screen buffer size is read from the model when the GL
        # context is made, and the caller's model must not change.
        self._model = copy.copy(model)
        glob = self._model.vis.global_
        glob.offwidth = max(glob.offwidth, self.width)
        glob.offheight = max(glob.offheight, self.height)
        self._model.vis.quality.offsamples = int(multisamples)
        self._data = mujoco.MjData(self._model)

        self._gl = None
        self._gpu = None
        try:
            self._gl = _gl_context_class(self.backend)(self.width, self.height)
            self._gl.make_current()
            self._gpu = mujoco.MjrContext(self._model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._gpu)
        except Exception as err:  # GL errors come as many types; report them in one line
            self.close()
            reason = f"{type(err).__name__}: {err}".splitlines()[0]
            raise RenderBackendError(
                f"MuJoCo off-screen rendering with {self.backend} failed: {reason}"
            ) from err

        self._scene = mujoco.MjvScene(self._model, maxgeom=max(1000, 4 * self._model.ngeom))
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = camera_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def render(self, qpos: np.ndarray) -> np.ndarray:
        """(height, width, 3) uint8 RGB image of the model at ``qpos`` (a new array)."""
        mj, m, d = mujoco, self._model, self._data
        d.qpos[:] = qpos
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_camlight(m, d)
        self._gl.make_current()
        mj.mjv_updateScene(
            m, d, self._option, None, self._camera, mj.mjtCatBit.mjCAT_ALL.value, self._scene
        )
        mj.mjr_render(self._rect, self._scene, self._gpu)
        mj.mjr_readPixels(self._rgb, None, self._rect, self._gpu)
        # OpenGL's origin is bottom-left; the copy is contiguous, as OpenCV needs.
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        if self._gpu is not None:
            self._gl.make_current()
            self._gpu.free()
            self._gpu = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def draw_overlay(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """Write ``lines`` top-left on ``image`` (in place) as white text with a dark outline."""
    height = image.shape[0]
    scale = max(0.4, height / 720.0)
    thickness = max(1, round(2 * scale))
    step = int(round(34 * scale))
    for i, text in enumerate(lines):
        origin = (int(12 * scale), int(12 * scale) + step * (i + 1) - int(8 * scale))
        cv2.putText(
            image,
            text,
            origin,
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            (0, 0, 0),
            thickness + 2,
            cv2.LINE_AA,
        )
        cv2.putText(
            image,
            text,
            origin,
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            (255, 255, 255),
            thickness,
            cv2.LINE_AA,
        )
    return image


def render_video(
    model: Any,
    qpos: np.ndarray,
    times_s: np.ndarray,
    path: str | os.PathLike[str],
    *,
    overlay: OverlayFn | None = None,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    camera: str = "side",
    shadows: bool = False,
    multisamples: int = 0,
    crf: int = 23,
    preset: str = "veryfast",
) -> Video:
    """Render the motion ``qpos(t)`` from ``camera`` to an H.264 MP4 at ``fps``.

    Frame :math:`j` shows the sample nearest to :math:`t_0 + j / \\mathrm{fps}` (see
    :func:`frame_indices`) and is stamped :math:`j / \\mathrm{fps}` in the file. The file
    is written to a temporary name beside ``path`` and renamed when complete.

    Parameters
    ----------
    model : mujoco.MjModel of the plant (not modified).
    qpos : (K, nq) generalized positions, one row per sample.
    times_s : (K,) sample times in s.
    path : output ``.mp4``; parent directories are created.
    overlay : maps a sample index ``k`` to the text lines drawn on its frame.
    fps, width, height, camera : frame rate (Hz), even frame size (pixels), camera name.
    shadows : render shadows (several times slower with a CPU GL).
    multisamples : multisample anti-aliasing samples (MuJoCo's default is 4; about 4x
        the frame time with a CPU GL).
    crf, preset : libx264 quality (lower is better) and speed preset.
    """
    qpos = np.asarray(qpos, dtype=float)
    times_s = np.asarray(times_s, dtype=float)
    _check_video_input(model, qpos, times_s, width, height, fps)
    indices = frame_indices(times_s, fps)
    qpos = hold_last_finite(qpos)

    path = Path(path)
    with atomic_path(path) as tmp:
        with (
            OffscreenRenderer(
                model,
                width=width,
                height=height,
                camera=camera,
                shadows=shadows,
                multisamples=multisamples,
            ) as renderer,
            av.open(str(tmp), mode="w", format="mp4") as container,
        ):
            stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            stream.options = {"crf": str(int(crf)), "preset": preset, "bf": "0"}
            render_s, encode_s = _encode_frames(renderer, container, stream, qpos, indices, overlay)
            t1 = time.perf_counter()
            container.mux(stream.encode(None))
        encode_s += time.perf_counter() - t1
    return Video(
        path=path,
        frame_count=int(indices.size),
        frame_times_s=times_s[indices],
        sample_indices=indices,
        fps=float(fps),
        width=int(width),
        height=int(height),
        backend=renderer.backend,
        render_s=render_s,
        encode_s=encode_s,
    )


def _check_video_input(
    model: Any, qpos: np.ndarray, times_s: np.ndarray, width: int, height: int, fps: float
) -> None:
    """:class:`VideoInputError` for samples that do not fit ``model`` or a bad video size
    or frame rate."""
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise VideoInputError(f"qpos has shape {qpos.shape}, expected (K, nq={model.nq})")
    if times_s.shape != (qpos.shape[0],):
        raise VideoInputError(f"times_s has shape {times_s.shape}, expected ({qpos.shape[0]},)")
    if width % 2 or height % 2 or width <= 0 or height <= 0:
        raise VideoInputError(f"video size {width}x{height} must be positive and even (yuv420p)")
    if not 0 < fps <= 240:
        raise VideoInputError(f"fps must be in (0, 240], got {fps!r}")


def _encode_frames(
    renderer: OffscreenRenderer,
    container: Any,
    stream: Any,
    qpos: np.ndarray,
    indices: np.ndarray,
    overlay: OverlayFn | None,
) -> tuple[float, float]:
    """Render frame ``j`` at sample ``indices[j]``, stamp it ``j`` and mux it; returns the
    seconds spent rendering and encoding."""
    render_s = encode_s = 0.0
    for j, k in enumerate(indices):
        t0 = time.perf_counter()
        image = renderer.render(qpos[k])
        if overlay is not None:
            draw_overlay(image, overlay(int(k)))
        t1 = time.perf_counter()
        frame = av.VideoFrame.from_ndarray(image, format="rgb24")
        frame.pts = j
        container.mux(stream.encode(frame))
        encode_s += time.perf_counter() - t1
        render_s += t1 - t0
    return render_s, encode_s


def rollout_overlay(rollout: Rollout) -> OverlayFn:
    """Overlay lines for a rollout: simulation time, STS phase and run name.

    After a divergence the frame also says so, with the time it was detected.
    """
    t, phase = np.asarray(rollout.t), np.asarray(rollout.phase)
    diverged_at = rollout.diverged_time_s

    def lines(k: int) -> list[str]:
        p = int(phase[k])
        out = [
            f"t = {t[k]:6.3f} s",
            f"phase: {PHASES[p] if 0 <= p < len(PHASES) else p}",
            f"controller: {rollout.run_name}",
        ]
        if diverged_at is not None and t[k] >= diverged_at:
            out.append(f"diverged at {diverged_at:.3f} s")
        return out

    return lines


def render_rollout_video(
    model: Any, rollout: Rollout, path: str | os.PathLike[str], **settings: Any
) -> Video:
    """:func:`render_video` of a closed-loop rollout with :func:`rollout_overlay`;
    ``settings`` are :func:`render_video`'s keywords."""
    return render_video(
        model, rollout.qpos, rollout.t, path, overlay=rollout_overlay(rollout), **settings
    )
