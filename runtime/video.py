"""Offscreen videos of a run: ``lexstack run ... --video out.mp4|out.gif``.

:class:`VideoRecorder` renders a :class:`~lexstack.runtime.loop.Simulation`'s MuJoCo world
without a window (EGL or OSMesa, chosen by ``MUJOCO_GL``; see :func:`open_gl_context`) every
few control ticks and writes the frames to an MP4 (imageio + imageio-ffmpeg, the
``lexstack[video]`` extra) or a GIF (Pillow).

What a frame shows, and how it leaves the simulation untouched:

* The robot. Its collision geoms are transparent in the model (alpha 0) because MuJoCo's
  rangefinders ignore transparent geoms — that is how the skin does not see the robot
  (:mod:`lexstack.runtime.world`) — and :func:`mujoco.mjv_updateScene` skips them too. The
  recorder makes them opaque for the one ``mjv_updateScene`` call that copies the model into
  the render scene and restores ``model.geom_rgba`` right after it, between two physics
  steps: no ray cast ever sees an opaque robot (tested: a run's readings are identical with
  and without ``--video``).
* The skin: per ray a line from its site along the ray, as long as the measured distance
  (or the sensor range when it sees nothing within range), green when nothing is seen,
  yellow to red as the reading falls from the range towards 0, with a dot where it hits.
* The obstacles, and a floor: the world's own in torque mode, otherwise one drawn in the
  render scene only (a floor in the model would be seen by the rays).
* Balance runs (floating base, torque mode): the support polygon (convex hull of the soles'
  bottom corners, on the floor), the capture point ξ = c_xy + ċ_xy/ω, ω = sqrt(g / c_z)
  (simulator state, true model, as ``cp_true`` in the run's log; green inside the polygon,
  red outside) and the CoM's ground projection.

The recorder only reads ``MjData``; it is fed by the simulation's progress callback, which
the loop calls after each tick's physics step.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lexstack.compiler.records import convex_hull
from lexstack.runtime.usage import UsageError

#: offscreen backends tried, in order, when MUJOCO_GL is unset
AUTO_BACKENDS = ("egl", "osmesa")
#: MUJOCO_GL values MuJoCo's Python bindings accept on Linux (anything else fails ``import mujoco``)
VALID_MUJOCO_GL = ("egl", "osmesa", "glx", "glfw", "enable", "enabled", "on", "true", "1",
                   "disable", "disabled", "off", "false", "0")
INSTALL_HINT = ("install EGL (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or OSMesa "
                "(apt-get install libosmesa6), or run on a machine with a display and MUJOCO_GL=glfw")
VIDEO_FORMATS = (".mp4", ".gif")
DEFAULT_SIZE = (480, 360)           # px
DEFAULT_FPS = 25.0                  # frames per second of simulated time


class VideoError(UsageError):
    """A video cannot be made here: no offscreen OpenGL backend, no encoder, a bad option (exit code 2)."""


# -------------------------------------------------------------------------------------------
# backends
# -------------------------------------------------------------------------------------------

#: the backend chosen by the first successful :func:`open_gl_context` of this process
_chosen_backend: str | None = None

_PROBE = """
import sys
import mujoco
if sys.argv[1] == "egl":
    from mujoco.egl import GLContext
else:
    from mujoco.osmesa import GLContext
gl = GLContext(16, 16)
gl.make_current()
ctx = mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"), mujoco.mjtFontScale.mjFONTSCALE_100)
ctx.free()
gl.free()
"""


#: the shared library each offscreen backend loads, and the Debian package that has it
BACKEND_LIBRARIES = {"egl": ("EGL", "libegl1 libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}


def _missing_library(name: str) -> str | None:
    """Why backend ``name`` cannot load (its shared library is not installed), or None."""
    import ctypes.util
    lib, package = BACKEND_LIBRARIES.get(name, (None, None))
    if lib is None or ctypes.util.find_library(lib) is not None:
        return None
    return f"lib{lib} is not installed (Debian/Ubuntu: apt-get install {package})"


def check_mujoco_gl() -> None:
    """Raise :class:`VideoError` when ``MUJOCO_GL`` holds a value with which ``import mujoco`` fails: a
    name MuJoCo does not know, or a backend whose library is missing (MuJoCo's bindings load the
    backend named there when they are imported). Call it before MuJoCo is first imported."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not value:
        return
    if value not in VALID_MUJOCO_GL:
        raise VideoError(f"MUJOCO_GL={value!r} is not a MuJoCo rendering backend (tried: MUJOCO_GL={value}); "
                         f"set MUJOCO_GL=egl or MUJOCO_GL=osmesa for offscreen rendering, or unset it to try "
                         f"{' then '.join(AUTO_BACKENDS)}")
    missing = _missing_library(value) if "mujoco" not in sys.modules else None
    if missing:
        raise VideoError(f"MUJOCO_GL={value}, but {missing}, and MuJoCo cannot be imported without it "
                         f"(tried: MUJOCO_GL={value}); install it, set another backend, or unset MUJOCO_GL to try "
                         f"{' then '.join(AUTO_BACKENDS)}")


def _context_class(name: str):
    """MuJoCo's GLContext class for backend ``name`` (importing it may fail: missing libraries)."""
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


def _probe(name: str, timeout: float = 60.0) -> str | None:
    """Try backend ``name`` in a fresh Python (a failed backend can leave PyOpenGL bound to its platform,
    and a broken driver can crash the process); None when it works, else why not."""
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = name
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, name], env=env, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"no answer within {timeout:g} s"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def open_gl_context(width: int, height: int):
    """An offscreen OpenGL context made current, and the backend's name.

    With ``MUJOCO_GL`` set (egl, osmesa, glfw/glx) that backend is used; unset, egl then
    osmesa are tried, each first in a subprocess. When none works: :class:`VideoError`
    naming the MUJOCO_GL values tried, why each failed and what to install."""
    global _chosen_backend
    check_mujoco_gl()
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested in ("disable", "disabled", "off", "false", "0"):
        raise VideoError(f"MUJOCO_GL={requested} disables MuJoCo's rendering (tried: MUJOCO_GL={requested}); "
                         f"set MUJOCO_GL=egl or MUJOCO_GL=osmesa, or unset it to try {' then '.join(AUTO_BACKENDS)}")
    if requested:
        name = {"glx": "glfw"}.get(requested, requested)
        name = name if name in ("egl", "osmesa") else "glfw"
        try:
            gl = _context_class(name)(width, height)
            gl.make_current()
        except Exception as exc:       # ImportError, OSError, RuntimeError, GLError, EGLError...
            raise VideoError(f"offscreen rendering failed with MUJOCO_GL={requested} (tried: MUJOCO_GL={requested}; "
                             f"{_short(exc)}); {INSTALL_HINT}") from None
        return gl, requested
    candidates = [_chosen_backend] if _chosen_backend else list(AUTO_BACKENDS)
    bound = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    why: dict[str, str] = {}
    for name in candidates:
        if bound and bound != name:
            why[name] = f"PyOpenGL is bound to PYOPENGL_PLATFORM={bound}"
            continue
        if _chosen_backend != name:
            err = _missing_library(name) or _probe(name)
            if err is not None:
                why[name] = err
                continue
        try:
            gl = _context_class(name)(width, height)
            gl.make_current()
        except Exception as exc:
            why[name] = _short(exc)
            continue
        _chosen_backend = name
        return gl, name
    tried = "; ".join(f"MUJOCO_GL={n}: {w}" for n, w in why.items())
    raise VideoError(f"no offscreen OpenGL backend works on this machine (tried {tried}); {INSTALL_HINT}")


# -------------------------------------------------------------------------------------------
# writers
# -------------------------------------------------------------------------------------------

def check_output(path: str | Path) -> Path:
    """The output path when its format is known and its encoder is installed, else :class:`VideoError`."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise VideoError(f"--video {path}: unknown video format '{path.suffix}'; use .mp4 or .gif")
    if suffix == ".mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            raise VideoError(f"--video {path}: MP4 needs imageio and imageio-ffmpeg ({exc}); "
                             "pip install 'lexstack[video]', or write a .gif") from None
    else:
        try:
            import PIL  # noqa: F401
        except ImportError:
            raise VideoError(f"--video {path}: GIF needs Pillow: pip install pillow") from None
    if not path.parent.exists():
        raise VideoError(f"--video {path}: folder {path.parent} does not exist")
    return path


class _Mp4Writer:
    """H.264 (yuv420p) through imageio-ffmpeg's bundled ffmpeg; frames are streamed, not kept."""

    def __init__(self, path: Path, fps: float):
        import imageio.v2 as iio
        self._w = iio.get_writer(str(path), format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                 pixelformat="yuv420p", macro_block_size=2, quality=7,
                                 ffmpeg_log_level="error")

    def add(self, rgb: np.ndarray) -> None:
        self._w.append_data(rgb)

    def close(self) -> None:
        self._w.close()


class _GifWriter:
    """A GIF with one palette for all frames (the first frame's colours plus the overlays'), so an
    unchanged pixel keeps its index and Pillow stores only each frame's changed rectangle."""

    def __init__(self, path: Path, fps: float, swatches: list[tuple[int, int, int]]):
        self.path, self.fps, self.swatches = path, fps, swatches
        self.frames: list = []
        self._palette = None

    def add(self, rgb: np.ndarray) -> None:
        from PIL import Image
        img = Image.fromarray(rgb)
        if self._palette is None:
            # the overlay colours as blocks large enough for the median cut to keep them
            h, w = rgb.shape[:2]
            block = max(8, w // max(len(self.swatches), 1) // 2)
            strip = np.zeros((block, block * len(self.swatches), 3), dtype=np.uint8)
            for i, c in enumerate(self.swatches):
                strip[:, i * block:(i + 1) * block] = c
            src = np.concatenate([rgb, np.resize(strip, (block, w, 3))], axis=0) if self.swatches else rgb
            self._palette = Image.fromarray(src).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        self.frames.append(img.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        if not self.frames:
            return
        duration = max(20, int(round(1000.0 / self.fps / 10.0)) * 10)    # GIF delays are in 10 ms steps
        self.frames[0].save(self.path, save_all=True, append_images=self.frames[1:], duration=duration, loop=0,
                            optimize=False, disposal=1)
        self.frames = []


# -------------------------------------------------------------------------------------------
# the recorder
# -------------------------------------------------------------------------------------------

#: overlay colours (RGBA, 0-1): skin ray seeing nothing, seeing something near (red) / at range (yellow)
RAY_CLEAR = (0.2, 0.85, 0.35, 1.0)
RAY_NEAR, RAY_FAR = np.array([1.0, 0.1, 0.1, 1.0]), np.array([1.0, 0.85, 0.1, 1.0])
POLYGON = (0.15, 0.35, 1.0, 1.0)
CP_INSIDE, CP_OUTSIDE = (0.1, 0.8, 0.2, 1.0), (0.95, 0.1, 0.1, 1.0)
COM = (0.1, 0.1, 0.1, 1.0)
FLOOR = (0.72, 0.73, 0.75, 1.0)
GRID_RGBA = (0.55, 0.56, 0.6, 1.0)
GRID = 0.25                         # m, floor grid of fixed-base robots
INSET = (0.98, 0.98, 0.98)          # balance inset background
BACKGROUND = (235, 238, 243)        # where nothing is drawn (RGB, 0-255)


def _ray_colour(fraction: float) -> np.ndarray:
    """Colour of a ray reading ``fraction`` = distance / range in [0, 1]: red near, yellow at range."""
    f = float(np.clip(fraction, 0.0, 1.0))
    return (1 - f) * RAY_NEAR + f * RAY_FAR


def _inside(poly: np.ndarray, p: np.ndarray) -> bool:
    """Whether p lies in the counter-clockwise convex polygon poly (k, 2)."""
    if len(poly) < 3:
        return False
    edges = np.roll(poly, -1, axis=0) - poly
    rel = p - poly
    return bool(np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0))


class VideoRecorder:
    """Renders a simulation's world offscreen every ``stride`` control ticks and writes a video.

    ``sim``: a :class:`~lexstack.runtime.loop.Simulation` (its ``world``, ``compiled.dt``, ``robot``).
    ``path``: the output, ``.mp4`` or ``.gif``. ``width`` × ``height``: frame size [px].
    ``fps``: frames per second of simulated time; a frame is taken every
    ``stride = max(1, round(1 / (fps · dt)))`` ticks, so the video's rate is :attr:`fps` =
    1 / (stride · dt) (25 fps: every 4th tick at dt = 10 ms, every 20th at 2 ms) and plays in
    real time. A run of n ticks gives ``n // stride`` frames, the first after ``stride`` ticks.

    Use :meth:`on_tick` as (or inside) the ``progress`` callback of ``Simulation.run``, then
    :meth:`close`; :meth:`render` returns the current frame, (height, width, 3) uint8 RGB,
    row 0 at the top.
    """

    def __init__(self, sim, path: str | Path, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1],
                 fps: float = DEFAULT_FPS):
        import mujoco
        self.path, width, height, fps = check_request(path, f"{width}x{height}", fps)
        if self.path.suffix.lower() == ".mp4":
            width, height = width + width % 2, height + height % 2      # H.264 in yuv420p wants even sizes
        self.sim, self.world = sim, sim.world
        self.width, self.height = int(width), int(height)
        dt = sim.compiled.dt
        self.stride = max(1, int(round(1.0 / (fps * dt))))
        self.fps = 1.0 / (self.stride * dt)
        self.frames = 0
        m = self.world.model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, self.height)
        self._gl, self.backend = open_gl_context(self.width, self.height)
        try:
            self._ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        except Exception as exc:
            self._gl.free()
            raise VideoError(f"offscreen rendering with MUJOCO_GL={self.backend} failed ({_short(exc)}); "
                             f"{INSTALL_HINT}") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        self._depth = np.zeros((self.height, self.width), dtype=np.float32)
        self._index_overlays()
        self._scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 3 * self._rays + 256)
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 1                                       # robot geoms are in group 3
        self._opt.sitegroup[:] = 0                                       # the skin is drawn as rays instead
        self._opt.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        self._camera = None
        self._writer = (_Mp4Writer(self.path, self.fps) if self.path.suffix.lower() == ".mp4" else
                        _GifWriter(self.path, self.fps, self._swatches()))

    # -- what is drawn ------------------------------------------------------------------------
    def _index_overlays(self) -> None:
        """The number of skin rays drawn; the robot geoms to make opaque; the soles."""
        w, m = self.world, self.world.model
        self._rays = w.skin.ray_count()
        # the world makes every robot geom (soles included) and nothing else transparent
        self._opaque = np.flatnonzero(m.geom_rgba[:, 3] == 0)
        self._balance = self.sim.torque and w.floating and w.sole_geoms.size > 0

    def _swatches(self) -> list[tuple[int, int, int]]:
        cols = [RAY_CLEAR, POLYGON, CP_INSIDE, CP_OUTSIDE, COM, FLOOR, GRID_RGBA, INSET] + \
            [_ray_colour(f) for f in np.linspace(0, 1, 6)]
        return [tuple(int(round(255 * c)) for c in col[:3]) for col in cols] + [BACKGROUND]

    def _fit_camera(self) -> None:
        """A free camera framing the robot and the obstacles as they are now (at the first frame)."""
        import mujoco
        w, m, d = self.world, self.world.model, self.world.data
        geoms = np.concatenate([w.robot_geoms, w.obstacle_geoms]).astype(int)
        lo = (d.geom_xpos[geoms] - m.geom_rbound[geoms, None] * 0.5).min(axis=0)
        hi = (d.geom_xpos[geoms] + m.geom_rbound[geoms, None] * 0.5).max(axis=0)
        lo[2] = min(lo[2], 0.0)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (lo + hi) / 2
        radius = 0.5 * float(np.linalg.norm(hi - lo))
        cam.distance = 1.0 * radius / math.tan(math.radians(m.vis.global_.fovy) / 2)
        # floating (humanoid): from the front left and above, to see the feet; fixed (arm): from its right
        # side (-y, looking along +y), square to the x-z plane where arms usually reach out
        cam.azimuth, cam.elevation = (125.0, -22.0) if w.floating else (100.0, -20.0)
        self._camera = cam
        self._floor_half = GRID * math.ceil(2.5 * radius / GRID)

    def _add(self, kind, size, pos, rgba, mat=None):
        import mujoco
        scn = self._scene
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                            np.eye(3).ravel() if mat is None else mat, np.asarray(rgba, np.float32))
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        scn.ngeom += 1
        return g

    def _line(self, a, b, rgba, width: float) -> None:
        import mujoco
        g = self._add(mujoco.mjtGeom.mjGEOM_LINE, [0, 0, 0], [0, 0, 0], rgba)
        if g is not None:
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float), np.asarray(b, float))
            g.emission = 1.0

    def _dot(self, p, radius: float, rgba) -> None:
        import mujoco
        g = self._add(mujoco.mjtGeom.mjGEOM_SPHERE, [radius] * 3, p, rgba)
        if g is not None:
            g.emission = 0.6

    def _draw_floor(self) -> None:
        """Fixed-base robots have no floor in the model (the rays would see it): one in the render scene,
        a square of ``FLOOR_HALF`` around the robot with a grid every ``GRID`` metres."""
        import mujoco
        if self.world.floor_geom >= 0:
            return
        c = np.round(np.array(self._camera.lookat[:2]) / GRID) * GRID
        half = self._floor_half
        g = self._add(mujoco.mjtGeom.mjGEOM_BOX, [half, half, 0.001], [c[0], c[1], -0.0011], FLOOR)
        if g is None:
            return
        g.category = mujoco.mjtCatBit.mjCAT_STATIC
        for x in np.arange(-half, half + 1e-9, GRID):
            self._line([c[0] + x, c[1] - half, 0.0], [c[0] + x, c[1] + half, 0.0], GRID_RGBA, 1.0)
            self._line([c[0] - half, c[1] + x, 0.0], [c[0] + half, c[1] + x, 0.0], GRID_RGBA, 1.0)

    def _draw_skin(self) -> None:
        skin, d = self.world.skin, self.world.data
        for name, group in skin.groups.items():
            skin.read(d, name)
            origins, directions, distances = skin.last[name]
            for c, p in enumerate(origins):
                cutoff = float(group.ranges[c])
                for r in range(int(group.rays[c])):
                    axis, hit = directions[c, r], float(distances[c, r])
                    if 0 <= hit < cutoff:
                        end = p + hit * axis
                        rgba = _ray_colour(hit / cutoff if cutoff > 0 else 0.0)
                        self._line(p, end, rgba, 2.5)
                        self._dot(end, 0.006, rgba)
                    else:
                        self._line(p, p + cutoff * axis, RAY_CLEAR, 1.5)

    def _draw_balance(self) -> None:
        """Support polygon, capture point and CoM projection (world xy, on the floor)."""
        import pinocchio as pin
        from lexstack.runtime.loop import capture_point      # (imports MuJoCo: not at module load)
        w, m, d = self.world, self.world.model, self.world.data
        corners = []
        for g in w.sole_geoms:
            R = d.geom_xmat[g].reshape(3, 3)
            sx, sy, sz = m.geom_size[g]
            for ex, ey in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
                corners.append(d.geom_xpos[g] + R @ np.array([ex * sx, ey * sy, -sz]))
        corners = np.array(corners)
        z = float(corners[:, 2].min()) if corners.size else 0.0
        hull = convex_hull(corners[:, :2])
        lift = z + 0.003
        for a, b in zip(hull, np.roll(hull, -1, axis=0)):
            self._line([a[0], a[1], lift], [b[0], b[1], lift], POLYGON, 3.0)
        q, v = w.state()
        robot = self.sim.robot
        if not hasattr(self, "_pin_data"):
            self._pin_data = robot.model.createData()
        pin.centerOfMass(robot.model, self._pin_data, q, v)
        c, vc = np.array(self._pin_data.com[0]), np.array(self._pin_data.vcom[0])
        cp = capture_point(c, vc, z)
        inside = _inside(hull, cp)
        self._dot([c[0], c[1], lift], 0.012, COM)
        self._dot([cp[0], cp[1], lift], 0.02, CP_INSIDE if inside else CP_OUTSIDE)
        self._top_view = (hull, cp, c[:2], inside)

    # -- frames --------------------------------------------------------------------------------
    def render(self) -> np.ndarray:
        """The world as it is now: (height, width, 3) uint8 RGB, row 0 at the top."""
        import mujoco
        w, m = self.world, self.world.model
        if self._camera is None:
            self._fit_camera()
        self._gl.make_current()
        saved = m.geom_rgba[self._opaque, 3].copy()
        m.geom_rgba[self._opaque, 3] = 1.0       # visible for this copy into the scene only
        try:
            mujoco.mjv_updateScene(m, w.data, self._opt, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        finally:
            m.geom_rgba[self._opaque, 3] = saved
        self._draw_floor()
        self._draw_skin()
        if self._balance:
            self._draw_balance()
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._ctx)
        rgb = np.flipud(self._rgb)
        empty = np.flipud(self._depth) >= 1.0
        out = rgb.copy()
        out[empty] = BACKGROUND
        if self._balance:
            self._draw_inset(out)
        return out

    def _draw_inset(self, img: np.ndarray) -> None:
        """A top view of the support polygon, the capture point and the CoM in the frame's top left
        corner (never hidden by the legs), turned like the camera: its forward direction points up."""
        from PIL import Image, ImageDraw
        hull, cp, com, inside = self._top_view
        if len(hull) < 3:
            return
        size = max(60, min(self.width, self.height) // 3)
        az = math.radians(self._camera.azimuth)
        fwd, right = np.array([math.cos(az), math.sin(az)]), np.array([math.sin(az), -math.cos(az)])
        centre = hull.mean(axis=0)

        def uv(p):
            return np.array([(p - centre) @ right, (p - centre) @ fwd])
        poly = np.array([uv(p) for p in hull])
        span = 1.25 * float(np.abs(poly).max())
        scale = (size / 2 - 4) / span

        def px(p):
            u, v = np.clip(uv(p), -span, span)
            return (size / 2 + u * scale, size / 2 - v * scale)
        inset = Image.new("RGB", (size, size), tuple(int(255 * x) for x in INSET))
        draw = ImageDraw.Draw(inset)
        blue = tuple(int(255 * x) for x in POLYGON[:3])
        draw.polygon([px(p) for p in hull], outline=blue, width=2)
        r = max(2, size // 40)
        cx, cy = px(com)
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=tuple(int(255 * x) for x in COM[:3]))
        col = tuple(int(255 * x) for x in (CP_INSIDE if inside else CP_OUTSIDE)[:3])
        x, y = px(cp)
        draw.ellipse([x - 2 * r, y - 2 * r, x + 2 * r, y + 2 * r], fill=col)
        draw.rectangle([0, 0, size - 1, size - 1], outline=(90, 90, 90))
        img[4:4 + size, 4:4 + size] = np.asarray(inset)

    def on_tick(self, k: int, n: int | None = None) -> None:
        """After tick k (k ticks done): a frame every ``stride`` ticks. Fits ``Simulation.run``'s progress."""
        if k % self.stride == 0:
            self._writer.add(self.render())
            self.frames += 1

    def close(self) -> Path:
        """Write (or finish) the video and free the OpenGL context; returns the path."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
        if getattr(self, "_ctx", None) is not None:
            self._ctx.free()
            self._ctx = None
        if getattr(self, "_gl", None) is not None:
            self._gl.free()
            self._gl = None
        return self.path

    def __enter__(self) -> "VideoRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_request(path: str | Path, size: str = "480x360", fps: float = DEFAULT_FPS) -> tuple[Path, int, int, float]:
    """Check ``--video PATH --video-size WxH --video-fps FPS`` before any work is done: (path, width [px],
    height [px], fps) or :class:`VideoError` (bad size or rate, unknown format, missing encoder)."""
    try:
        width, height = (int(x) for x in size.lower().split("x"))
    except ValueError:
        raise VideoError(f"--video-size {size!r}: expected WIDTHxHEIGHT in pixels, e.g. 480x360") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise VideoError(f"--video-size {size}: width and height must be 16 to 4096 px")
    if not (fps > 0 and math.isfinite(fps)):
        raise VideoError(f"--video-fps {fps:g}: must be a positive number of frames per second")
    return check_output(path), width, height, float(fps)
