"""Movies of runs (the paper's Movies S1 to S3, S5, S6): the loaded sheet as a
shaded height map, every vehicle with its recent trail, a time stamp.

MP4 through matplotlib's :class:`~matplotlib.animation.FFMpegWriter` with
the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships (no system ffmpeg
needed); GIF through Pillow, which is also the fallback when no ffmpeg can
be found. Both files carry the citation (MP4 ``comment`` metadata, GIF
comment). docs/movies.md.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import matplotlib
import matplotlib.animation
import matplotlib.ticker
import numpy as np

from ..io.citation import CITATION
from ..io.files import atomic_path
from . import plt

MAX_LOADED = 64
"""Up to this many vehicles the height map is the sheet loaded by all of
them, each drawn as its disc with a trail; more (a swarm) are drawn as dots
over the bare sheet."""
SUFFIXES = (".mp4", ".gif")
DEFAULT_MOVIE_SECONDS = 20.0
FIGURE_INCHES = (6.4, 5.5)   # the frame at any --size: the layout scales with it (dpi = size / 6.4)
MIN_FONT_PX = 10.0
"""The smallest text of a frame, in pixels: a GIF of 320 px (dpi 50) stays
readable. Text is drawn at its size for a 640 px movie or larger, where that
is below this, at this."""
TEXT_POINTS = dict(title=9.0, stamp=9.0, names=7.0, axes=10.0, ticks=9.0)
"""Font sizes (pt) at 640 px (dpi 100), before :data:`MIN_FONT_PX`."""


def vehicles_of(ds, membrane=None, masses=None, radii=None):
    """The membrane and the vehicles' masses and radii (kg, m) of a trajectory:
    those given, else rebuilt from the scenario text in ``ds.attrs["scenario"]``
    (:func:`rubbersheet.io.trajectory.to_dataset` stores it)."""
    n = ds.sizes["vehicle"]
    if membrane is None or masses is None or radii is None:
        text = ds.attrs.get("scenario", "")
        if not text:
            raise ValueError("the trajectory has no 'scenario' attribute (not written by rubbersheet simulate): "
                             "give the membrane, masses and radii")
        from ..io.scenario import parse

        scenario = parse(text, "<the trajectory's scenario>")
        if len(scenario.vehicles) != n:
            raise ValueError(f"the trajectory's scenario has {len(scenario.vehicles)} vehicles, the trajectory {n}")
        membrane = membrane or scenario.membrane
        masses = [v.vehicle.mass for v in scenario.vehicles] if masses is None else masses
        radii = [v.vehicle.radius for v in scenario.vehicles] if radii is None else radii
    masses = np.broadcast_to(np.asarray(masses, float), (n,)).copy()
    radii = np.broadcast_to(np.asarray(radii, float), (n,)).copy()
    return membrane, masses, radii


def frame_times(times, fps: float = 20.0, speed=None, frames=None) -> np.ndarray:
    """Simulated times (s) of the movie's frames, evenly spaced over the run.

    ``frames`` fixes their number; else ``speed`` (simulated seconds per
    movie second) with ``fps`` frames per second; by default the speed that
    makes the movie last at most 20 s (real time for shorter runs).
    """
    _positive("fps", fps)
    t0, t1 = float(times[0]), float(times[-1])
    if frames is not None:
        if int(frames) != frames or frames < 2:
            raise ValueError(f"frames = {frames!r} is not allowed: an integer >= 2")
        return np.linspace(t0, t1, int(frames))
    if speed is None:
        speed = max(1.0, (t1 - t0) / DEFAULT_MOVIE_SECONDS)
    _positive("speed", speed)
    n = int(math.floor((t1 - t0) / speed * fps + 1e-9)) + 1
    return t0 + np.arange(max(n, 2)) * (t1 - t0) / max(n - 1, 1)


def _positive(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r} is not allowed: a number > 0")


def _last_finite_time(ds) -> float:
    alive = np.isfinite(ds["x"].values).any(axis=1)
    return float(ds["time"].values[np.flatnonzero(alive)[-1]]) if alive.any() else float(ds["time"].values[-1])


class SheetMovie:
    """The figure of a movie and how to draw frame ``k`` (used by :func:`animate`).

    Parameters: see :func:`animate`.
    """

    def __init__(self, ds, membrane, masses, radii, times, *, size=640, trail=5.0, follow=None,
                 follow_width=0.3, resolution=161, title=""):
        names = [str(v) for v in ds.vehicle.values]
        if follow is not None and follow not in names:
            raise ValueError(f"follow = {follow!r} is not allowed: a vehicle of the run ({', '.join(names[:10])}"
                             + (", ..." if len(names) > 10 else "") + ")")
        _positive("size", size)
        _positive("follow_width", follow_width)
        if not (isinstance(trail, (int, float)) and trail >= 0):
            raise ValueError(f"trail = {trail!r} is not allowed: a number >= 0 (s)")
        self.ds, self.membrane, self.masses, self.radii = ds, membrane, masses, radii
        self.times, self.trail, self.resolution = np.asarray(times, float), float(trail), int(resolution)
        self.sample_times = ds["time"].values.astype(float)
        self.x, self.y = ds["x"].values.astype(float), ds["y"].values.astype(float)
        self.follow = None if follow is None else names.index(follow)
        self.follow_width = float(follow_width)
        self.loaded = len(names) <= MAX_LOADED
        self._bare = None
        self.dpi = size / FIGURE_INCHES[0]
        self.fig = plt.figure(figsize=FIGURE_INCHES, dpi=self.dpi, layout="compressed")
        self.ax = self.fig.add_subplot()
        self._draw_sheet(title)
        self._draw_vehicles(names)
        # the layout for these font sizes, solved once and then kept: the frames do not move
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")

    def font_points(self, kind: str) -> float:
        """The font size (pt) of a kind of text (:data:`TEXT_POINTS`), at
        least :data:`MIN_FONT_PX` pixels at this movie's dpi."""
        return max(TEXT_POINTS[kind], MIN_FONT_PX * 72.0 / self.dpi)

    def _draw_sheet(self, title):
        """The colour bar, the (empty) height map, the frame, the time stamp."""
        self.cmap = plt.get_cmap("viridis")
        self.norm = self._norm()
        axes_pt, ticks_pt = self.font_points("axes"), self.font_points("ticks")
        bar = self.fig.colorbar(matplotlib.cm.ScalarMappable(norm=self.norm, cmap=self.cmap), ax=self.ax,
                                fraction=0.05, pad=0.03)
        bar.set_label("height Z (cm)", fontsize=axes_pt)
        bar.ax.tick_params(labelsize=ticks_pt)
        bar.ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(5))
        self.image = self.ax.imshow(np.zeros((2, 2, 4)), origin="lower", interpolation="bilinear")
        R = self.membrane.radius
        self.ax.add_patch(plt.Circle((0, 0), R, fill=False, color="black", lw=1))
        self.ax.set_aspect("equal")
        self.ax.set_xlabel("x (m)", fontsize=axes_pt)
        self.ax.set_ylabel("y (m)", fontsize=axes_pt)
        self.ax.tick_params(labelsize=ticks_pt)
        for axis in (self.ax.xaxis, self.ax.yaxis):  # fewer ticks where the text is large
            axis.set_major_locator(matplotlib.ticker.MaxNLocator(5 if ticks_pt <= TEXT_POINTS["ticks"] else 4))
        if self.follow is None:
            self.ax.set(xlim=(-R, R), ylim=(-R, R))
        self.ax.set_title(title, fontsize=self.font_points("title"))
        self.stamp = self.ax.text(0.02, 0.97, "t = 0000.00 s", transform=self.ax.transAxes, va="top",
                                  fontsize=self.font_points("stamp"), bbox=dict(facecolor="white", alpha=0.75, lw=0))

    def _draw_vehicles(self, names):
        """Discs, trails and names (up to 10) of a few vehicles, or dots for a swarm."""
        if not self.loaded:
            self.dots = self.ax.scatter(self.x[0], self.y[0], s=1.0, color="white")
            return
        colors = [f"C{k % 10}" for k in range(len(names))]
        self.discs = [self.ax.add_patch(plt.Circle((0, 0), a, color="white", ec=c, lw=1.5))
                      for a, c in zip(self.radii, colors)]
        self.trails = [self.ax.plot([], [], color=c, lw=1.2)[0] for c in colors]
        self.labels = [self.ax.text(0, 0, n, fontsize=self.font_points("names"), color="white", ha="left",
                                    va="bottom")
                       for n in names] if len(names) <= 10 else []

    def _norm(self):
        """Fixed colour scale: the bare sheet and the first frame's loaded sheet."""
        R = self.membrane.radius
        r = np.linspace(self.membrane.cap_radius, R, 200)
        z = list(self.membrane.bare_height(r, 0 * r))
        if self.loaded:
            pos, m, a = self._alive(0)
            if len(pos):
                z += list(self.membrane.vehicle_heights(pos, m, a))
        lo, hi = 100 * min(z), 100 * max(z)
        return matplotlib.colors.Normalize(lo - 0.05 * (hi - lo), hi)

    def _sample(self, t) -> int:
        return int(np.clip(np.searchsorted(self.sample_times, t - 1e-9), 0, len(self.sample_times) - 1))

    def _alive(self, k):
        i = self._sample(self.times[k])
        ok = np.isfinite(self.x[i]) & np.isfinite(self.y[i])
        return np.column_stack([self.x[i, ok], self.y[i, ok]]), self.masses[ok], self.radii[ok]

    def _window(self, k):
        R = self.membrane.radius
        if self.follow is None:
            return -R, R, -R, R
        i = self._sample(self.times[k])
        cx, cy = self.x[i, self.follow], self.y[i, self.follow]
        if not (np.isfinite(cx) and np.isfinite(cy)):  # its run ended: stay where it was last seen
            seen = np.flatnonzero(np.isfinite(self.x[:i + 1, self.follow]))
            cx, cy = self.x[seen[-1], self.follow], self.y[seen[-1], self.follow]
        w = self.follow_width
        return cx - w, cx + w, cy - w, cy + w

    def _heights(self, k, window):
        """Z (m) on the window's grid; NaN outside the frame."""
        x0, x1, y0, y1 = window
        if not self.loaded and self.follow is None and self._bare is not None:
            return self._bare
        gx, gy = np.meshgrid(np.linspace(x0, x1, self.resolution), np.linspace(y0, y1, self.resolution))
        inside = np.hypot(gx, gy) <= self.membrane.radius
        z = np.full(gx.shape, np.nan)
        points = np.column_stack([gx[inside], gy[inside]])
        if self.loaded:
            pos, m, a = self._alive(k)
            z[inside] = self._loaded_heights(points, pos, m, a)
        else:
            z[inside] = self.membrane.height(points)
            self._bare = z if self.follow is None else None
        return z

    def _loaded_heights(self, points, pos, m, a):
        try:
            return self.membrane.height(points, pos, m, a)
        except ValueError:  # touching cars (contact, cohesion) overlap by rounding: skip the checks
            from ..physics import greens

            z = np.full(len(points), -self.membrane.depression)
            ok = np.hypot(points[:, 0], points[:, 1]) >= self.membrane.cap_radius
            z[ok] = greens.field_heights(points[ok], pos, m, a, self.membrane.sheet)
            return z

    def _shaded(self, z):
        from matplotlib.colors import LightSource

        filled = np.where(np.isfinite(z), 100 * z, self.norm.vmax)
        rgb = LightSource(azdeg=315, altdeg=45).shade(filled, cmap=self.cmap, norm=self.norm, vert_exag=4.0,
                                                      blend_mode="soft")
        rgb[..., 3] = np.isfinite(z)
        return rgb

    def draw(self, k):
        """Draw frame ``k`` (the simulated time ``times[k]``)."""
        t = self.times[k]
        window = self._window(k)
        self.image.set_data(self._shaded(self._heights(k, window)))
        self.image.set_extent(window)
        if self.follow is not None:
            self.ax.set(xlim=window[:2], ylim=window[2:])
        i = self._sample(t)
        if self.loaded:
            j = self._sample(t - self.trail)
            for v, (disc, line) in enumerate(zip(self.discs, self.trails)):
                ok = np.isfinite(self.x[i, v])
                disc.set_visible(bool(ok))
                if ok:
                    disc.center = (self.x[i, v], self.y[i, v])
                line.set_data(self.x[j:i + 1, v], self.y[j:i + 1, v])
            for v, label in enumerate(self.labels):
                label.set_visible(bool(np.isfinite(self.x[i, v])))
                if np.isfinite(self.x[i, v]):
                    label.set_position((self.x[i, v] + self.radii[v], self.y[i, v] + self.radii[v]))
        else:
            self.dots.set_offsets(np.column_stack([self.x[i], self.y[i]]))
        self.stamp.set_text(f"t = {t:6.2f} s")


class _CitedPillowWriter(matplotlib.animation.PillowWriter):
    """Pillow's GIF writer, with the citation as the GIF comment and an
    adaptive palette of ``colors`` entries per frame (no dithering)."""

    def __init__(self, fps, colors=255):
        super().__init__(fps=fps)
        self.colors = colors

    def finish(self):
        from PIL import Image

        frames = [f.convert("RGB").quantize(colors=self.colors, dither=Image.Dither.NONE) for f in self._frames]
        frames[0].save(self.outfile, save_all=True, append_images=frames[1:], duration=int(1000 / self.fps),
                       loop=0, comment=f"Cite: {CITATION}")


def ffmpeg_executable():
    """The ffmpeg binary of the ``imageio-ffmpeg`` wheel, or None."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return None


def _writer(path: Path, fps: float, colors: int = 255):
    """(writer, path, rc settings): MP4 by ffmpeg if there is one, else GIF."""
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"output = {str(path)!r} is not allowed: the movie's name must end in .mp4 or .gif")
    if path.suffix.lower() == ".mp4":
        exe = ffmpeg_executable()
        if exe is not None:
            writer = matplotlib.animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-f", "mp4"],
                                                       metadata=dict(comment=f"Cite: {CITATION}"))
            return writer, path, {"animation.ffmpeg_path": exe}
        gif = path.with_suffix(".gif")
        warnings.warn(f"no ffmpeg (pip install imageio-ffmpeg): writing the GIF {gif} instead of {path}",
                      stacklevel=3)
        path = gif
    if not (isinstance(colors, int) and 2 <= colors <= 256):
        raise ValueError(f"colors = {colors!r} is not allowed: an integer from 2 to 256 (GIF palette)")
    return _CitedPillowWriter(fps=fps, colors=colors), path, {}


def animate(ds, path, *, membrane=None, masses=None, radii=None, fps: float = 20.0, speed=None, frames=None,
            size: int = 640, trail: float = 5.0, follow=None, follow_width: float = 0.3,
            resolution: int = 161, title: str = "", colors: int = 255, progress=None) -> Path:
    """Write a movie of a trajectory: the loaded sheet as a shaded height map,
    the vehicles as their discs with the last ``trail`` seconds of their
    paths, and the time.

    Parameters
    ----------
    ds : xarray.Dataset
        A trajectory (:mod:`rubbersheet.io.trajectory`).
    path : str or Path
        ``.mp4`` (ffmpeg from imageio-ffmpeg; without it a ``.gif`` beside,
        with a warning) or ``.gif`` (Pillow). Written whole or not at all.
    membrane, masses, radii : optional
        Default: rebuilt from the scenario stored in ``ds`` (:func:`vehicles_of`).
    fps : float
        Frames per second of the movie.
    speed, frames : optional
        Simulated seconds per movie second, or the number of frames
        (:func:`frame_times`); default: at most 20 s of movie.
    size : int
        Width in pixels (the height is 0.86 of it).
    trail : float
        Length of the trails (s of simulated time); 0: none.
    follow : str, optional
        A vehicle's name: the view follows it, ``follow_width`` (m) on each side.
    resolution : int
        Grid points across the view for the height map.
    title : str
        Above the map.
    colors : int
        GIF only: palette entries per frame (fewer: a smaller file).
    progress : callable, optional
        ``progress(fraction)`` after each frame.

    Returns the path written.
    """
    _positive("fps", fps)
    writer, path, rc = _writer(Path(path), fps, colors)
    membrane, masses, radii = vehicles_of(ds, membrane, masses, radii)
    times = frame_times(np.array([float(ds["time"].values[0]), _last_finite_time(ds)]), fps, speed, frames)
    movie = SheetMovie(ds, membrane, masses, radii, times, size=size, trail=trail, follow=follow,
                       follow_width=follow_width, resolution=resolution, title=title)
    try:
        with matplotlib.rc_context(rc), atomic_path(path, suffix=".part" + path.suffix) as tmp:
            with writer.saving(movie.fig, str(tmp), dpi=movie.dpi):
                for k in range(len(times)):
                    movie.draw(k)
                    writer.grab_frame()
                    if progress is not None:
                        progress((k + 1) / len(times))
    finally:
        plt.close(movie.fig)
    return path
