"""Videos of a follower driving (``opencsi follow --video``): one MP4 per line, headless.

Two renderers:

- ``"raster"`` (the default): a top-down view cut from the floor's reflectance raster (what the ground
  sensors see, tape and floor as they are rendered), turned with the robot, the body outline, the sensor
  patches and the trail drawn over it. About half a millisecond a frame.
- ``"tinyrenderer"``: PyBullet's TinyRenderer camera over the textured floor (``camera = "top"`` above the
  robot, or ``"chase"`` behind it): the 3-D scene with the URDF body. About 10-30 ms a frame at 320 x 240.

Time and cross-track error are written on every frame. Encoded with imageio-ffmpeg (H.264, yuv420p).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import ConfigError, DependencyNotInstalled
from opencsi.parts.rig import Rig

RENDERERS = ("raster", "tinyrenderer")
CAMERAS = ("top", "chase")
#: the Thymio's footprint (docs/reference.md, "Thymio II": 112 x 117 mm), drawn as its outline
BODY_LENGTH_M, BODY_WIDTH_M = 0.112, 0.117


def _writer(path: Path, width: int, height: int, fps: float):
    try:
        import imageio_ffmpeg
    except ImportError:
        raise DependencyNotInstalled(
            "--video needs imageio-ffmpeg: pip install 'opencsi-twin[gym]' (or pip install imageio-ffmpeg)"
        ) from None
    gen = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=8,
        output_params=["-preset", "ultrafast"],
    )
    gen.send(None)
    return _Background(gen)


class _Background:
    """A frame writer fed from a thread: the encoder (another process) takes frames at its own pace while
    the simulation runs on, instead of the run waiting on the pipe at every frame (up to ``depth`` frames
    queued, a few MB at 320 x 240)."""

    def __init__(self, gen, depth: int = 64) -> None:
        import queue
        import threading

        self.gen = gen
        self.q: queue.Queue = queue.Queue(maxsize=depth)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="video-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            frame = self.q.get()
            if frame is None:
                return
            if self.error is None:
                try:
                    self.gen.send(frame)
                except BaseException as exc:  # raised in the run's thread at the next frame or close
                    self.error = exc

    def send(self, frame: np.ndarray) -> None:
        if self.error is not None:
            raise self.error
        self.q.put(frame)

    def close(self) -> None:
        self.q.put(None)
        self.thread.join()
        try:
            self.gen.close()
        finally:
            if self.error is not None:
                raise self.error


class VideoRecorder:
    """An ``on_step`` hook for :func:`opencsi.workbench.drive.drive_line` that films each line.

    Args:
        out_dir: where ``PREFIX_LINE.mp4`` go.
        prefix: the file names' first part (follower and floor).
        width, height: frame size in pixels (multiples of 8).
        fps: frames per simulated second (also the file's frame rate: the video plays in real time).
        camera: ``top`` or ``chase`` (TinyRenderer only).
        renderer: ``raster`` or ``tinyrenderer``.
        view_m: the floor width a frame shows.
        line_names: the floor's line names (file names; default: the line's index).
    """

    def __init__(
        self,
        out_dir: Path | str,
        prefix: str,
        width: int = 320,
        height: int = 240,
        fps: float = 10.0,
        camera: str = "top",
        renderer: str = "raster",
        view_m: float = 0.4,
        line_names: list[str] | None = None,
    ) -> None:
        if renderer not in RENDERERS or camera not in CAMERAS:
            raise ConfigError(
                f"--video: renderer {renderer!r} / camera {camera!r}; known: {RENDERERS}, {CAMERAS}"
            )
        if width % 8 or height % 8 or width <= 0 or height <= 0:
            raise ConfigError(f"--video-size: {width}x{height}: both must be positive multiples of 8")
        self.out_dir = Path(out_dir)
        self.prefix, self.width, self.height, self.fps = prefix, width, height, float(fps)
        self.camera, self.renderer, self.view_m = camera, renderer, view_m
        self.line_names = list(line_names or [])
        self.files: list[Path] = []
        self._line: int | None = None
        self._gen = None
        self._next_t = 0.0
        self._trail: list[tuple[float, float]] = []
        self._floor_img: np.ndarray | None = None

    def __call__(self, rig: Rig, index: int, row: tuple[float, ...]) -> None:
        if index != self._line:
            self._open(rig, index)
        t = row[0]
        if t + 1e-9 < self._next_t:
            return
        self._next_t += 1.0 / self.fps
        x, y, yaw = row[1], row[2], row[3]
        if not math.isfinite(x):
            return
        self._trail.append((x, y))
        frame = (
            self._tiny(rig, x, y, yaw) if self.renderer == "tinyrenderer" else self._raster(rig, x, y, yaw)
        )
        self._overlay(frame, t, row[12])
        self._gen.send(np.ascontiguousarray(frame))

    def _open(self, rig: Rig, index: int) -> None:
        from opencsi.workbench.drive import safe_name

        self._close_writer()
        world = rig.world
        if world is None or not hasattr(world, "floor"):
            raise ConfigError(
                "--video needs a twin (robot url sim:// or sim://ideal): a real floor has no camera"
            )
        if self.renderer == "tinyrenderer":
            if not hasattr(world, "p"):
                raise ConfigError("--video-renderer tinyrenderer needs the PyBullet twin (robot url sim://)")
            if getattr(world, "texture_path", None) is None:
                world.add_floor_texture(max_px=2048)
        self._line = index
        self._next_t = 0.0
        self._trail = []
        self.out_dir.mkdir(parents=True, exist_ok=True)
        names = self.line_names
        line = names[index] if index < len(names) and names[index] else str(index)
        path = self.out_dir / f"{self.prefix}_{safe_name(line)}.mp4"
        self._gen = _writer(path, self.width, self.height, self.fps)
        self.files.append(path)

    # ------------------------------------------------------------------------------------ renderers

    def frame(self, rig: Rig, x: float, y: float, yaw: float) -> np.ndarray:
        """A raster-renderer frame ``[height, width, 3]`` uint8 RGB with the robot at ``(x, y, yaw)``."""
        return self._raster(rig, x, y, yaw)

    def _raster(self, rig: Rig, x: float, y: float, yaw: float) -> np.ndarray:
        import cv2

        floor = rig.world.floor
        if self._floor_img is None:
            self._floor_img = floor.raster  # rows along +y
        px_m = floor.resolution_m
        scale = self.width / self.view_m  # frame pixels per metre
        # frame pixel (u, v) -> floor raster (col, row): the robot's heading points up the frame
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = (x - floor.origin_m[0]) / px_m, (y - floor.origin_m[1]) / px_m
        k = 1.0 / (scale * px_m)  # raster pixels per frame pixel
        # forward = up (-v), left = -u
        m = np.array([[k * s, -k * c, 0.0], [-k * c, -k * s, 0.0]])
        m[:, 2] = [cx, cy] - m[:, :2] @ [self.width / 2, self.height * 0.6]
        img = cv2.warpAffine(
            self._floor_img,
            m,
            (self.width, self.height),
            flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR,
            borderValue=255,
        )
        frame = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)

        def to_px(wx: float, wy: float) -> tuple[int, int]:
            dx, dy = wx - x, wy - y
            fwd, left = dx * c + dy * s, -dx * s + dy * c
            return int(round(self.width / 2 - left * scale)), int(round(self.height * 0.6 - fwd * scale))

        if len(self._trail) > 1:
            d = np.asarray(self._trail[-600:]) - (x, y)
            fwd, left = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
            pts = np.stack(
                [np.rint(self.width / 2 - left * scale), np.rint(self.height * 0.6 - fwd * scale)], axis=1
            ).astype(np.int32)
            cv2.polylines(frame, [pts], False, (40, 110, 220), 1, cv2.LINE_AA)
        corners = [(-0.03, 0.5), (0.082, 0.5), (0.082, -0.5), (-0.03, -0.5)]
        poly = [to_px(x + f * c - w * BODY_WIDTH_M * s, y + f * s + w * BODY_WIDTH_M * c) for f, w in corners]
        cv2.polylines(frame, [np.array(poly, dtype=np.int32)], True, (230, 120, 30), 1, cv2.LINE_AA)
        gp = rig.robot.body.ground_params if hasattr(rig.robot, "body") else None
        sx, sy = (gp.x_m, gp.y_m) if gp else (0.072, 0.0115)
        for side in (1, -1):
            q = to_px(x + sx * c - side * sy * s, y + sx * s + side * sy * c)
            cv2.circle(frame, q, max(int(0.004 * scale), 2), (220, 30, 30), 1, cv2.LINE_AA)
        return frame

    def _tiny(self, rig: Rig, x: float, y: float, yaw: float) -> np.ndarray:
        p = rig.world.p
        c, s = math.cos(yaw), math.sin(yaw)
        if self.camera == "top":
            h = 0.5 * self.view_m / math.tan(math.radians(20))
            eye, target, up = [x + 0.05 * c, y + 0.05 * s, h], [x + 0.05 * c, y + 0.05 * s, 0], [c, s, 0]
        else:
            eye, target, up = [x - 0.25 * c, y - 0.25 * s, 0.22], [x + 0.12 * c, y + 0.12 * s, 0], [0, 0, 1]
        view = p.computeViewMatrix(eye, target, up)
        proj = p.computeProjectionMatrixFOV(40, self.width / self.height, 0.05, 3.0)
        _, _, rgba, _, _ = p.getCameraImage(
            self.width, self.height, view, proj, renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()

    def _overlay(self, frame: np.ndarray, t_s: float, cross_m: float) -> None:
        """The line's time and cross-track error, dark on an opaque white box with a dark border (readable
        over tape), its size following the frame's width (0.5 at 320 pixels)."""
        import cv2

        ct = "-" if not math.isfinite(cross_m) else f"{1000 * cross_m:+.1f} mm"
        text = f"t {t_s:6.2f} s  cross-track {ct}"
        font, size = cv2.FONT_HERSHEY_SIMPLEX, max(0.5 * frame.shape[1] / 320, 0.4)
        thick = max(int(round(size * 2)), 1)
        (w, h), base = cv2.getTextSize(text, font, size, thick)
        pad = max(int(round(4 * size)), 3)
        cv2.rectangle(frame, (0, 0), (2 * pad + w, 2 * pad + h + base), (255, 255, 255), -1)
        cv2.rectangle(frame, (0, 0), (2 * pad + w, 2 * pad + h + base), (40, 40, 40), 1)
        cv2.putText(frame, text, (pad, pad + h), font, size, (10, 10, 10), thick, cv2.LINE_AA)

    def _close_writer(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None

    def close(self) -> list[Path]:
        """Finish the last video; returns every file written."""
        self._close_writer()
        return self.files


def decode_frames(path: Path | str) -> tuple[int, tuple[int, int], Any]:
    """Decode a video (a check that it plays): ``(frames, (width, height), first frame)``."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    w, h = meta["size"]
    n, first = 0, None
    for raw in gen:
        if first is None:
            first = np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)
        n += 1
    return n, (w, h), first
