"""Videos of closed-loop runs: poses recorded during a rollout, rendered afterwards.

Two passes, so that the camera can frame the whole motion before the first frame is drawn.
Each frame shows the robot, a translucent ghost of it at the target pose, the path so far
and a caption with the controller, the time and the error measures.
"""

from __future__ import annotations

import functools
import os
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import mediapy
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from nsa.benchmark.sensing import Sensing
from nsa.control import Controller
from nsa.core import gl
from nsa.run.rollout import rollout
from nsa.systems import OneData, System

mujoco = gl.import_mujoco()  # through the guard, which keeps why OpenGL did not load

GHOST_RGBA = (0.1, 0.75, 0.3, 0.35)  # one colour for the whole ghost: it reads as "target"
TRAIL_RGBA = np.array([0.85, 0.1, 0.1, 1.0], dtype=np.float32)
LINE_RGBA = np.array([0.12, 0.47, 0.71, 0.8], dtype=np.float32)  # as in the trajectory plots
ARROW_RGBA = np.array([0.3, 0.75, 0.95, 1.0], dtype=np.float32)  # video_arrows; opaque: cheap
TRAIL_POINTS = 300  # at most this many vertices per path, so long runs stay cheap


class GLError(RuntimeError):
    """No OpenGL context could be started; the message says which back ends to try."""


@dataclass
class Recording:
    """One run, sampled at the video's frame times."""

    label: str  # shown in the caption
    times: np.ndarray  # (F,) s
    qpos: np.ndarray  # (F, nq): the pose is all that a frame needs
    measures: np.ndarray  # (F, M) error measures, in their units
    diverged: bool
    final_error: np.ndarray  # (M,) at the end of the horizon, as a sweep records it
    x0: np.ndarray | None = None  # the initial condition, internal units (for video_arrows)


def record(
    system: System,
    controller: Controller,
    x0: np.ndarray,
    target: np.ndarray,
    horizon: float,
    tolerance: np.ndarray,
    fps: float,
    sensing: Sensing = Sensing(),
    label: str | None = None,
    limiting: str = "scale",
) -> Recording:
    """Run `controller` from x0 (n,), internal units, keeping the pose every 1/fps s."""
    dt = system.dt
    times, qpos, measures = [], [], []

    def observer(k, batch, diverged):
        # frame i at the step nearest to i / fps; none once the run has diverged (MuJoCo
        # has then reset it to the model's default pose), but always the initial pose
        if (k == 0 or not diverged[0]) and k >= round(len(times) / (fps * dt)):
            times.append(k * dt)
            qpos.append(system.render_qpos(batch)[0])  # a copy: the next step overwrites
            e = system.error(target, system.observe(batch).x)
            measures.append(system.measure(e)[0])

    r = rollout(
        system,
        controller,
        x0[None],
        target,
        horizon,
        tolerance,
        sensing=sensing,
        limiting=limiting,
        progress=False,
        observer=observer,
    )
    return Recording(
        label or controller.name,
        np.array(times),
        np.array(qpos),
        np.array(measures),
        bool(r.records["diverged"][0]),
        r.records["final_error"][0],
        np.array(x0, dtype=float),
    )


def check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    """ValueError unless frames of this size can be rendered and encoded for any player."""
    limit = model.vis.global_.offwidth, model.vis.global_.offheight
    if not (16 <= width <= limit[0] and 16 <= height <= limit[1]):
        raise ValueError(
            f"frame size must be 16x16 to {limit[0]}x{limit[1]} (the model's "
            f"offscreen buffer), got {width}x{height}"
        )
    if width % 2 or height % 2:  # H.264 in yuv420p, what players expect, needs even sizes
        raise ValueError(f"frame width and height must be even, got {width}x{height}")


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A renderer; GLError says why OpenGL did not start and which back ends to try."""
    reason = gl.failure()
    if reason is not None:
        raise GLError(f"cannot render: {reason}; {gl.advice()}")
    with warnings.catch_warnings(record=True) as caught:  # glfw warns why, then fails
        warnings.simplefilter("always")
        try:
            renderer = mujoco.Renderer(model, height=height, width=width, max_geom=2000)
        except Exception as err:  # each back end fails its own way (FatalError, ...)
            why = f" ({caught[0].message})" if caught else ""
            reason = (
                f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} did not start{why}: "
                f"{type(err).__name__}: {err}"
            )
            raise GLError(f"cannot render: {' '.join(reason.split())}; {gl.advice()}") from None
    # Software GL (Mesa on a CPU) spends most of a frame on shadows and reflections; a view
    # from above needs neither. Without them frames render about 4x faster there.
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
        renderer.scene.flags[flag] = False
    return renderer


def framing_camera(
    model: mujoco.MjModel,
    points: np.ndarray,
    aspect: float,
    elevation: float = -70.0,
    margin: float = 1.2,
) -> mujoco.MjvCamera:
    """A free camera looking down on `points` (P, 3), with room for the robot around them."""
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 2.0 * model.geom_rbound[model.geom_bodyid > 0].max()  # the robot's own size
    half = (hi - lo) / 2 + pad
    cam.lookat[:] = (lo + hi) / 2
    cam.azimuth, cam.elevation = 90.0, elevation  # screen right is +x, screen up about +y
    tan_v = np.tan(np.deg2rad(model.vis.global_.fovy) / 2)
    cam.distance = margin * max(half[0] / (tan_v * aspect), half[1] / tan_v)
    return cam


def _ghost(system: System, target: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(system.model)
    system.set_state(OneData(data), np.asarray(target, dtype=float)[None])
    mujoco.mj_forward(system.model, data)
    return data


def _path(model: mujoco.MjModel, qpos: np.ndarray, body: int) -> np.ndarray:
    """The position (F, 3) of `body` in every recorded pose."""
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[i] = data.xpos[body]
    return out


def _add_ghost(scene: mujoco.MjvScene, model, ghost: mujoco.MjData, option) -> None:
    first = scene.ngeom
    mujoco.mjv_addGeoms(
        model, ghost, option, mujoco.MjvPerturb(), mujoco.mjtCatBit.mjCAT_DYNAMIC, scene
    )
    for i in range(first, scene.ngeom):
        scene.geoms[i].rgba[:] = GHOST_RGBA
        scene.geoms[i].transparent = 1


def _add_connectors(
    scene: mujoco.MjvScene, segments, kind: int, width: float, rgba: np.ndarray
) -> None:
    """One `kind` geom (a line, an arrow) per segment (start, end), while the scene has room."""
    for a, b in segments:
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(g, kind, width, a, b)
        scene.ngeom += 1


def _add_polyline(
    scene: mujoco.MjvScene, points: np.ndarray, width: float, rgba: np.ndarray
) -> None:
    _add_connectors(scene, zip(points[:-1], points[1:]), mujoco.mjtGeom.mjGEOM_LINE, width, rgba)


def _add_arrows(scene: mujoco.MjvScene, arrows: np.ndarray, width: float) -> None:
    """Arrows (A, 2, 3) from tail to head, their shaft `width` (m) thick."""
    _add_connectors(scene, arrows, mujoco.mjtGeom.mjGEOM_ARROW, width, ARROW_RGBA)


def _thin(points: np.ndarray) -> np.ndarray:
    keep = np.linspace(0, len(points) - 1, min(len(points), TRAIL_POINTS)).round()
    return points[np.unique(keep).astype(int)]


def _null_line(system: System, target: np.ndarray, height: float, span: float) -> np.ndarray | None:
    """The ends (2, 3) of the system's null-space line through the target, if it has one,
    at the height of the trail. The line lies in the system's plane of state components,
    drawn in the world's x-y plane: it is declared only by systems whose plane is that."""
    line = system.null_space_line(target)
    if line is None:
        return None
    point, direction = line
    ends = point + np.outer([-span, span], direction)
    return np.column_stack([ends, np.full(2, height)])


@functools.lru_cache(maxsize=4)
def _font(size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=size)


def _caption(system: System, rec: Recording, j: int) -> str:
    errors = ", ".join(
        f"{m.name} {v:.3g} {m.unit}" for m, v in zip(system.measures, rec.measures[j])
    )
    end = "  DIVERGED" if rec.diverged and j == len(rec.times) - 1 else ""
    return f"{rec.label}  t = {rec.times[j]:.2f} s{end}\n{errors}"


def _overlay(image: np.ndarray, text: str) -> np.ndarray:
    """`text` on a dark band at the top left, sized to the frame."""
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img, "RGBA")
    font = _font(max(7, image.shape[0] // 32))
    box = draw.multiline_textbbox((4, 3), text, font=font, spacing=2)
    draw.rectangle((0, 0, box[2] + 4, box[3] + 3), fill=(0, 0, 0, 140))
    draw.multiline_text((4, 3), text, font=font, fill=(255, 255, 255), spacing=2)
    return np.asarray(img)


def frames(
    recordings: list[Recording],
    system: System,
    target: np.ndarray,
    renderer: mujoco.Renderer,
    camera: str | None = None,
) -> Iterator[np.ndarray]:
    """The video's frames: the recordings side by side, each in a panel of the renderer's
    size. Shorter recordings (a diverged run) hold their last frame. `camera` names one of
    the model's cameras; None frames every path and the target from above. Where the
    system has a null-space line at the target (where IKC stalls), it is drawn in blue;
    what the system adds (System.video_arrows, e.g. a current) is drawn behind the paths."""
    model = system.model
    data, ghost, option = mujoco.MjData(model), _ghost(system, target), mujoco.MjvOption()
    body = model.body(system.drawing.trail_body).id
    paths = [_path(model, r.qpos, body) for r in recordings]
    seen = np.concatenate(paths + [ghost.xpos[body][None]])
    view = (
        camera
        if camera is not None
        else framing_camera(model, seen, renderer.width / renderer.height)
    )
    null_line = _null_line(
        system, target, ghost.xpos[body, 2], 2 * np.ptp(seen, axis=0).max() + 1.0
    )
    width = max(1.0, renderer.height / 160)  # line width is in pixels
    lo, hi = seen.min(axis=0), seen.max(axis=0)
    arrows = [None if r.x0 is None else system.video_arrows(r.x0, lo, hi) for r in recordings]
    shaft = 0.01 * max(float(np.ptp(seen[:, :2], axis=0).max()), 1.0)  # m, to the view
    for i in range(max(len(r.times) for r in recordings)):
        panels = []
        for rec, path, arrow in zip(recordings, paths, arrows):
            j = min(i, len(rec.times) - 1)
            data.qpos[:] = rec.qpos[j]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, view, option)
            _add_ghost(renderer.scene, model, ghost, option)
            if arrow is not None:
                _add_arrows(renderer.scene, arrow, shaft)
            if null_line is not None:
                _add_polyline(renderer.scene, null_line, width, LINE_RGBA)
            _add_polyline(renderer.scene, _thin(path[: j + 1]), width, TRAIL_RGBA)
            panels.append(_overlay(renderer.render(), _caption(system, rec, j)))
        yield np.hstack(panels)


def use_bundled_ffmpeg() -> None:
    """Point mediapy at imageio-ffmpeg's binary: no system ffmpeg is needed."""
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


def write(path: Path, images: Iterable[np.ndarray], fps: float) -> int:
    """Encode `images` as H.264 into `path`; the number of frames written."""
    use_bundled_ffmpeg()
    count = 0

    def counted():
        nonlocal count
        for image in images:
            count += 1
            yield image

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(path, counted(), fps=fps)
    return count


def read(path: Path) -> np.ndarray:
    """Decode a video into its frames (F, H, W, 3) uint8.

    Not mediapy.read_video: mediapy 1.2.7 passes ffmpeg `-vsync`, which the ffmpeg 9 binary
    of imageio-ffmpeg 0.8 no longer accepts; imageio-ffmpeg's own reader works with it.
    """
    stream = imageio_ffmpeg.read_frames(str(path))
    width, height = next(stream)["size"]
    return np.array([np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in stream])
