"""Drawing one world of a softbody scene with pygame: a window, ``rgb_array`` frames or
a GIF.

The renderer only reads state. `SceneView` carries what stays fixed for an episode
(the box of the world shown, every body's outline loop and spring pairs, which body
is the env's squishy) and `FrameView` one world at one instant (point positions,
static colliders, the action's force). World units are metres with y up; pixels have
x right and y down.

pygame is imported only when a `Renderer` is built (Pillow only when a GIF is
written), so importing this module works without them installed (install the
``render`` extra to draw).
"""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only, never imported at runtime
    import pygame

    from squishy_env.physics.model import Model

RENDER_MODES = ("human", "rgb_array")

MARGIN = 0.025
"""Room kept around the box a scene shows, as a fraction of its longer side, so the
floor, ceiling and walls show as bands (0.25 m for the 10 m x 7.5 m arena)."""
ARROW_METRES = 1.0
"""m of arrow per unit of force on an axis (a full force (1, 0) draws a 1 m arrow)."""
MIN_FORCE = 1e-3
"""Below this force magnitude (non-dimensional) no arrow is drawn."""
FULL_STRAIN = 0.3
"""Relative spring stretch at which the body is drawn fully red."""
_PIXEL_LIMIT = 1e5
"""px: coordinates are clipped to +-this before drawing, so a blown-up world cannot
overflow pygame's integer coordinates."""

Color = tuple[int, int, int]

SKY_TOP: Color = (241, 245, 250)
SKY_BOTTOM: Color = (216, 226, 238)
GRID: Color = (226, 233, 242)
SLATE: Color = (52, 63, 82)
SLATE_EDGE: Color = (92, 106, 130)
PAD: Color = (30, 168, 150)
PAD_EDGE: Color = (128, 226, 206)
PEG: Color = (104, 96, 200)
PEG_EDGE: Color = (168, 162, 240)
BODY: Color = (255, 146, 136)
BODY_STRAINED: Color = (228, 44, 52)
OTHER_BODIES: tuple[Color, ...] = (
    (112, 156, 212),  # steel blue
    (232, 186, 92),  # sand
    (128, 184, 126),  # sage
    (150, 166, 184),  # grey blue
    (210, 154, 112),  # tan
    (98, 184, 200),  # sky
    (186, 186, 96),  # olive
    (176, 152, 200),  # heather
)
"""Fill colours of the bodies other than the squishy, in turn: muted, and apart from the
squishy's coral and reds, the pad's teal and the pegs' violet."""
SHADOW: Color = (30, 40, 60)
ARROW: Color = (34, 48, 84)

_ARENA_NAMES = frozenset({"floor", "ceiling", "left_wall", "right_wall"})


@dataclass(frozen=True)
class BodyView:
    """How one body is joined: what its drawing connects."""

    outline: np.ndarray
    """(k,) int: indices into `FrameView.positions` of its boundary loop,
    counter-clockwise."""
    springs: np.ndarray
    """(s, 2) int: index pairs into `FrameView.positions`."""
    balloon: bool = False
    """Held out by gas pressure: drawn as a balloon (a highlight and a knot)."""


@dataclass(frozen=True)
class SceneView:
    """What does not change during an episode."""

    bounds: tuple[float, float, float, float]
    """(xmin, ymin, xmax, ymax) m of the world box the frame shows, y up: an arena's
    [0, w] x [0, h]."""
    bodies: tuple[BodyView, ...]
    """Every body of the scene, drawn in this order, but the squishy last (on top)."""
    squishy: int | None = None
    """Index into `bodies` of the env's squishy, drawn in its strain colour with the
    force arrow and a shadow; None: every body gets a colour of `OTHER_BODIES`."""
    floor: float | None = None
    """m: height of the ground the squishy's shadow falls on; None: no shadow."""


@dataclass(frozen=True)
class FrameView:
    """One world at one instant."""

    positions: np.ndarray
    """(n, 2) float m: every point of the world."""
    statics: tuple[np.ndarray, ...]
    """Static collider polygons of this world, each (k, 2) m, counter-clockwise."""
    static_names: tuple[str, ...]
    """Same order as `statics`: "floor", "ceiling", "left_wall", "right_wall", "pad",
    "peg0", ..."""
    force: np.ndarray | tuple[float, float] = (0.0, 0.0)
    """(2,) the current action's net force on the squishy, each component in [-1, 1]
    (full force = 1 per axis)."""
    strain: float = 0.0
    """The squishy's peak relative spring stretch (non-dimensional, >= 0); tints the body."""


def _mix(a: Color, b: Color, t: float) -> Color:
    """The colour a fraction `t` in [0, 1] of the way from `a` to `b`."""
    return (
        round(a[0] + (b[0] - a[0]) * t),
        round(a[1] + (b[1] - a[1]) * t),
        round(a[2] + (b[2] - a[2]) * t),
    )


def _lighter(c: Color, t: float) -> Color:
    return _mix(c, (255, 255, 255), t)


def _darker(c: Color, t: float) -> Color:
    return _mix(c, (0, 0, 0), t)


def body_colour(strain: float) -> Color:
    """Fill colour of the squishy at peak relative stretch `strain` (non-dimensional):
    the base coral at 0, fully red at `FULL_STRAIN` and beyond."""
    s = float(strain)
    t = min(max(s / FULL_STRAIN, 0.0), 1.0) if np.isfinite(s) else 0.0
    return _mix(BODY, BODY_STRAINED, t)


def polygon_centroid(loop: np.ndarray) -> np.ndarray:
    """Area centroid of a closed loop (k, 2) m; the vertex mean if its area is ~0."""
    x, y = loop[:, 0], loop[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if abs(area) < 1e-12:
        return loop.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def body_views(model: Model) -> tuple[BodyView, ...]:
    """Every body of a physics `Model`, in its order: its outline loop, the springs
    whose first point is its, and whether gas pressure holds it out."""
    first = model.spring_points[:, 0]
    views = []
    for body, ((start, stop), (loop_start, loop_stop)) in enumerate(
        zip(model.body_point_ranges, model.body_outline_ranges, strict=True)
    ):
        own = (first >= start) & (first < stop)
        views.append(
            BodyView(
                outline=model.outline_points[loop_start:loop_stop].copy(),
                springs=model.spring_points[own].copy(),
                balloon=bool(model.body_gas_constants[body] > 0),
            )
        )
    return tuple(views)


def fitted_bounds(points: np.ndarray) -> tuple[float, float, float, float]:
    """The box (xmin, ymin, xmax, ymax) m around the finite rows of `points` (n, 2) m,
    each side at least a tenth of the longer one (a flat scene still gets a height);
    `ValueError` if they span no box."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    finite = points[np.isfinite(points).all(axis=1)]
    if len(finite) == 0:
        raise ValueError("no finite point to fit a view to")
    low, high = finite.min(axis=0), finite.max(axis=0)
    half = 0.5 * np.maximum(high - low, 0.1 * (high - low).max())
    if not (half > 0).all():
        raise ValueError(f"the points span no box: all at {low.tolist()}")
    centre = 0.5 * (low + high)
    return (*(centre - half).tolist(), *(centre + half).tolist())


@dataclass(frozen=True)
class _Body:
    """A `BodyView` as the renderer draws it."""

    outline: np.ndarray
    """(k,) int64 point indices."""
    springs: np.ndarray
    """(s, 2) int64 point indices."""
    interior: np.ndarray
    """Points joined by springs but not on the outline (e.g. a hub), drawn as rings."""
    points: np.ndarray
    """Every point the drawing reads: it is drawn only if all are finite."""
    balloon: bool
    fill: Color
    """Its fill colour (the squishy's is its strain colour instead)."""


def _body(view: BodyView, fill: Color) -> _Body:
    outline = np.asarray(view.outline, dtype=np.int64).reshape(-1).copy()
    springs = np.asarray(view.springs, dtype=np.int64).reshape(-1, 2).copy()
    return _Body(
        outline=outline,
        springs=springs,
        interior=np.setdiff1d(np.unique(springs), outline),
        points=np.union1d(outline, springs.reshape(-1)),
        balloon=bool(view.balloon),
        fill=fill,
    )


def import_pygame() -> ModuleType:
    """pygame, or an `ImportError` naming the extra that installs it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as error:
        raise ImportError(f"drawing needs pygame-ce ({_INSTALL_RENDER}): {error}") from error
    return pygame


def check_gif_support() -> None:
    """`ImportError` naming what is missing if pygame-ce or Pillow (which writes the
    GIF) is not installed."""
    import_pygame()
    try:
        import PIL.Image  # noqa: F401
    except ImportError as error:
        raise ImportError(f"writing a GIF needs Pillow ({_INSTALL_RENDER}): {error}") from error


_INSTALL_RENDER = "the render extra: pip install 'squishy_env[render]'"


class Renderer:
    """Draws `FrameView`s of one scene, off-screen (``"rgb_array"``) or in a window
    (``"human"``).

    The scene's `bounds` plus a `MARGIN` on every side is fitted into the frame with
    one uniform scale (75 px/m for the 10 m x 7.5 m arena in 800 x 600 px) and centred;
    colliders beyond that are clipped by the frame edge.
    """

    def __init__(
        self, scene: SceneView, mode: str, fps: int, size: tuple[int, int] = (800, 600)
    ) -> None:
        """`scene`: the episode's fixed view; `mode`: ``"human"`` or ``"rgb_array"``;
        `fps`: frames per second the window is paced to (human mode); `size`:
        (width, height) px of the frame."""
        if mode not in RENDER_MODES:
            raise ValueError(f"mode must be one of {list(RENDER_MODES)}, got {mode!r}")
        width, height = int(size[0]), int(size[1])
        if width <= 0 or height <= 0:
            raise ValueError(f"size must be positive (width, height) px, got {size!r}")
        bounds = np.asarray(scene.bounds, dtype=np.float64)
        if not (
            bounds.shape == (4,)
            and np.isfinite(bounds).all()
            and bounds[2] > bounds[0]
            and bounds[3] > bounds[1]
        ):
            raise ValueError(
                "scene.bounds must be a finite (xmin, ymin, xmax, ymax) m with xmax > xmin "
                f"and ymax > ymin, got {scene.bounds}"
            )
        if scene.squishy is not None and not 0 <= scene.squishy < len(scene.bodies):
            raise ValueError(
                f"scene.squishy must index one of its {len(scene.bodies)} bodies, "
                f"got {scene.squishy}"
            )

        self.scene = scene
        self.mode = mode
        self.fps = int(fps)
        self.size = (width, height)
        self._low, self._high = bounds[:2], bounds[2:]
        view_w, view_h = self._high - self._low
        margin = MARGIN * max(view_w, view_h)
        self.scale = min(width / (view_w + 2 * margin), height / (view_h + 2 * margin))
        """px per m."""
        self._origin = np.array(
            [
                0.5 * (width - view_w * self.scale) - self._low[0] * self.scale,
                0.5 * (height + view_h * self.scale) + self._low[1] * self.scale,
            ]
        )
        """Pixel coordinates of the world origin."""

        others = itertools.cycle(OTHER_BODIES)
        bodies = [
            _body(view, BODY if b == scene.squishy else next(others))
            for b, view in enumerate(scene.bodies)
        ]
        self._num_points = int(
            max((b.points.max() + 1 for b in bodies if b.points.size), default=0)
        )
        """The fewest points a frame must have for every body's indices."""
        self._squishy = bodies.pop(scene.squishy) if scene.squishy is not None else None
        self._others = bodies
        self._closed = False

        if mode == "rgb_array" and not _has_display():
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        pygame = import_pygame()

        self._pg = pygame
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        if mode == "human":
            pygame.display.init()
            self._window = pygame.display.set_mode(self.size)
            pygame.display.set_caption("squishy_env")
            self._clock = pygame.time.Clock()
        self._canvas = pygame.Surface(self.size)
        self._background = self._make_background()
        self._shadow = pygame.Surface((1, 1), pygame.SRCALPHA)
        try:  # aaline(width=) is recent in pygame-ce; fall back to plain thick lines
            pygame.draw.aaline(pygame.Surface((2, 2)), (0, 0, 0), (0, 0), (1, 1), 2)
            self._thick_aa = True
        except TypeError:  # pragma: no cover - older pygame-ce
            self._thick_aa = False

    # --- coordinates ---------------------------------------------------------------

    def world_to_pixel(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) m (x right, y up) -> (n, 2) float px (x right, y down) in the frame;
        a single point of shape (2,) gives shape (2,)."""
        p = np.asarray(points, dtype=np.float64)
        out = np.empty(p.shape, dtype=np.float64)
        out[..., 0] = self._origin[0] + self.scale * p[..., 0]
        out[..., 1] = self._origin[1] - self.scale * p[..., 1]
        return out

    def _px(self, points: np.ndarray) -> list[tuple[float, float]]:
        """Pixel coordinates as a list of tuples for pygame, clipped to a safe range."""
        pix = np.clip(self.world_to_pixel(points), -_PIXEL_LIMIT, _PIXEL_LIMIT)
        return [(float(x), float(y)) for x, y in pix]

    # --- cached layers -------------------------------------------------------------

    def _make_background(self) -> pygame.Surface:
        """The sky gradient and a faint grid inside the bounds, 1 m for an arena of up
        to 50 m, a power of ten apart in general (drawn once)."""
        pg = self._pg
        width, height = self.size
        t = np.linspace(0.0, 1.0, height)[None, :, None]
        top, bottom = np.array(SKY_TOP, float), np.array(SKY_BOTTOM, float)
        column = (top + (bottom - top) * t).round().astype(np.uint8)
        surface = pg.Surface(self.size)
        pg.surfarray.blit_array(surface, np.ascontiguousarray(np.repeat(column, width, axis=0)))
        (x0, y0), (x1, y1) = self.world_to_pixel(np.array([self._low, self._high]))
        step = 10.0 ** np.ceil(np.log10(max(self._high - self._low) / 50.0))
        for k in range(int(np.floor(self._low[0] / step)) + 1, int(np.ceil(self._high[0] / step))):
            x = round(self.world_to_pixel(np.array([k * step, 0.0]))[0])
            pg.draw.line(surface, GRID, (x, round(y1)), (x, round(y0)))
        for k in range(int(np.floor(self._low[1] / step)) + 1, int(np.ceil(self._high[1] / step))):
            y = round(self.world_to_pixel(np.array([0.0, k * step]))[1])
            pg.draw.line(surface, GRID, (round(x0), y), (round(x1), y))
        return surface

    # --- drawing -------------------------------------------------------------------

    def render(self, frame: FrameView) -> np.ndarray | None:
        """Draw `frame`. ``"rgb_array"``: returns a C-contiguous uint8 array of shape
        (height, width, 3) px; ``"human"``: shows it in the window (paced to `fps`)
        and returns None. A body with a non-finite point is left out."""
        if self._closed:
            raise RuntimeError("render() called on a closed Renderer")
        pg = self._pg
        canvas = self._canvas
        positions = np.asarray(frame.positions, dtype=np.float64).reshape(-1, 2)
        if len(positions) < self._num_points:
            raise ValueError(
                f"frame.positions has {len(positions)} points; the scene's bodies index "
                f"{self._num_points}"
            )
        canvas.blit(self._background, (0, 0))

        finite = np.isfinite(positions).all(axis=1)
        squishy = self._squishy
        if squishy is not None and not (len(squishy.outline) >= 3 and finite[squishy.points].all()):
            squishy = None
        if squishy is not None and self.scene.floor is not None:
            self._draw_shadow(canvas, positions[squishy.outline])
        for name, polygon in zip(frame.static_names, frame.statics, strict=True):
            self._draw_static(canvas, name, np.asarray(polygon, dtype=np.float64))
        for body in self._others:
            if len(body.outline) >= 3 and finite[body.points].all():
                self._draw_body(canvas, positions, body, body.fill)
        if squishy is not None:
            self._draw_body(canvas, positions, squishy, body_colour(frame.strain))
            centroid = polygon_centroid(positions[squishy.outline])
            self._draw_force(canvas, centroid, np.asarray(frame.force, dtype=np.float64))

        if self.mode == "human":
            pg.event.pump()
            assert self._window is not None and self._clock is not None
            self._window.blit(canvas, (0, 0))
            pg.display.flip()
            self._clock.tick(self.fps)
            return None
        pixels = pg.surfarray.pixels3d(canvas)
        try:
            return np.ascontiguousarray(pixels.transpose(1, 0, 2))
        finally:
            del pixels  # unlock the surface

    def _draw_static(self, canvas: pygame.Surface, name: str, polygon: np.ndarray) -> None:
        """One collider: a filled polygon, lit from above on its upward-facing edges."""
        if polygon.ndim != 2 or len(polygon) < 3 or not np.isfinite(polygon).all():
            return
        pg = self._pg
        if name in _ARENA_NAMES:
            fill, edge = SLATE, SLATE_EDGE
        elif name.startswith("pad"):
            fill, edge = PAD, PAD_EDGE
        else:
            fill, edge = PEG, PEG_EDGE
        points = self._px(polygon)
        pg.draw.polygon(canvas, fill, points)
        pg.draw.aalines(canvas, fill, True, points)
        # Highlight: edges whose outward normal (dy, -dx) of a CCW loop points up-ish.
        nxt = np.roll(polygon, -1, axis=0)
        d = nxt - polygon
        length = np.hypot(d[:, 0], d[:, 1])
        up = -d[:, 0] / np.maximum(length, 1e-12)
        for i in np.flatnonzero((up > 0.35) & (length > 0)):
            a, b = points[i], points[(i + 1) % len(points)]
            inward = (0.0, 1.0)  # one pixel down, into the collider's top face
            pg.draw.aaline(canvas, edge, a, b)
            pg.draw.aaline(
                canvas,
                _mix(edge, fill, 0.45),
                (a[0] + inward[0], a[1] + inward[1]),
                (b[0] + inward[0], b[1] + inward[1]),
            )

    def _draw_shadow(self, canvas: pygame.Surface, loop: np.ndarray) -> None:
        """A soft ellipse on the floor under the squishy, fainter the higher it is."""
        pg = self._pg
        low, high = loop.min(axis=0), loop.max(axis=0)
        floor = float(self.scene.floor)
        view_h = float(self._high[1] - self._low[1])
        fade = 1.0 - min(max((low[1] - floor) / (0.6 * view_h), 0.0), 1.0)
        if fade <= 0.02:
            return
        half_w = 0.5 * (high[0] - low[0]) * (1.15 - 0.35 * fade) * self.scale
        half_h = max(3.0, 0.09 * self.scale)
        cx = self.world_to_pixel(np.array([0.5 * (low[0] + high[0]), floor]))
        w, h = int(2 * half_w) + 2, int(2 * half_h) + 2
        if w <= 2 or w > 4 * self.size[0]:
            return
        if self._shadow.get_size() != (w, h):
            self._shadow = pg.Surface((w, h), pg.SRCALPHA)
        shadow = self._shadow
        shadow.fill((0, 0, 0, 0))
        for k, frac in enumerate((1.0, 0.75, 0.5)):
            alpha = round(60 * fade * (k + 1) / 3)
            rect = pg.Rect(0, 0, max(1, round(w * frac)), max(1, round(h * frac)))
            rect.center = (w // 2, h // 2)
            pg.draw.ellipse(shadow, (*SHADOW, alpha), rect)
        floor_y = round(cx[1])
        canvas.set_clip(pg.Rect(0, 0, self.size[0], floor_y))
        canvas.blit(shadow, (round(cx[0] - w / 2), round(floor_y - h / 2)))
        canvas.set_clip(None)

    def _draw_body(
        self, canvas: pygame.Surface, positions: np.ndarray, body: _Body, fill: Color
    ) -> None:
        """A body: filled outline, springs in a lighter tone, dots on the points; a
        balloon also gets a highlight and a knot."""
        pg = self._pg
        line = _darker(fill, 0.35)
        spring = _lighter(fill, 0.35)
        loop = positions[body.outline]
        outline = self._px(loop)
        pg.draw.polygon(canvas, fill, outline)

        # Springs, shortened a little at both ends so joints read as distinct nodes.
        if len(body.springs):
            pix = np.clip(self.world_to_pixel(positions), -_PIXEL_LIMIT, _PIXEL_LIMIT)
            a, b = pix[body.springs[:, 0]], pix[body.springs[:, 1]]
            d = b - a
            length = np.hypot(d[:, 0], d[:, 1])[:, None]
            gap = np.minimum(4.0, 0.3 * length) / np.maximum(length, 1e-9)
            a2, b2 = a + d * gap, b - d * gap
            for p, q in zip(a2.tolist(), b2.tolist(), strict=True):
                pg.draw.aaline(canvas, spring, p, q)

        if self._thick_aa:
            for i in range(len(outline)):
                pg.draw.aaline(canvas, line, outline[i - 1], outline[i], 3)
            for at in outline:  # round the joints between the thick segments
                self._dot(canvas, line, at, 1.5)
        else:  # pragma: no cover - pygame-ce without aaline(width=)
            pg.draw.lines(canvas, line, True, outline, 3)
            pg.draw.aalines(canvas, line, True, outline)
        bead = _lighter(fill, 0.75)
        for at in outline:
            self._dot(canvas, bead, at, 2.2)
        if len(body.interior):
            for at in self._px(positions[body.interior]):
                self._ring(canvas, line, at, 3.2)
        if body.balloon:
            self._draw_balloon_marks(canvas, loop, fill, line)

    def _draw_balloon_marks(
        self, canvas: pygame.Surface, loop: np.ndarray, fill: Color, line: Color
    ) -> None:
        """A glint up and to the left of the centre (light from the upper left, however
        the balloon turns) and a knot under its lowest point."""
        pg = self._pg
        radius = 0.25 * float(np.ptp(loop, axis=0).sum()) * self.scale  # px
        if not 4.0 <= radius <= self.size[0]:
            return
        centre = self.world_to_pixel(polygon_centroid(loop))
        glint = pg.Rect(0, 0, round(0.42 * radius), round(0.26 * radius))
        glint.center = (round(centre[0] - 0.38 * radius), round(centre[1] - 0.42 * radius))
        pg.draw.ellipse(canvas, _lighter(fill, 0.7), glint)
        x, y = self.world_to_pixel(loop[np.argmin(loop[:, 1])])
        knot = max(3.0, 0.12 * radius)
        pg.draw.polygon(canvas, line, [(x, y - 1.0), (x - knot, y + 1.4 * knot),
                                       (x + knot, y + 1.4 * knot)])  # fmt: skip

    def _dot(
        self, canvas: pygame.Surface, colour: Color, at: tuple[float, float], r: float
    ) -> None:
        draw = self._pg.draw
        if hasattr(draw, "aacircle"):
            draw.aacircle(canvas, colour, at, r)
        else:  # pragma: no cover - pygame-ce < 2.5
            draw.circle(canvas, colour, at, r)

    def _ring(
        self, canvas: pygame.Surface, colour: Color, at: tuple[float, float], r: float
    ) -> None:
        draw = self._pg.draw
        if hasattr(draw, "aacircle"):
            draw.aacircle(canvas, colour, at, r, 2)
        else:  # pragma: no cover - pygame-ce < 2.5
            draw.circle(canvas, colour, at, r, 2)

    def _draw_force(self, canvas: pygame.Surface, centroid: np.ndarray, force: np.ndarray) -> None:
        """An arrow from the body's centroid along `force`, `ARROW_METRES` m per unit;
        it starts just off the centroid so the body's centre stays visible."""
        if force.shape != (2,) or not np.isfinite(force).all():
            return
        magnitude = float(np.hypot(force[0], force[1]))
        if magnitude < MIN_FORCE:
            return
        pg = self._pg
        start = self.world_to_pixel(centroid)
        tip = self.world_to_pixel(centroid + force * ARROW_METRES)
        d = tip - start
        length = float(np.hypot(d[0], d[1]))
        offset = 6.0
        if length <= offset + 2.0:
            return
        u = d / length
        n = np.array([-u[1], u[0]])
        head = min(14.0, 0.5 * (length - offset))
        half_head = 0.55 * head
        half_shaft = 2.0
        base = start + u * offset
        neck = tip - u * head
        shape = [
            base + n * half_shaft,
            neck + n * half_shaft,
            neck + n * half_head,
            tip,
            neck - n * half_head,
            neck - n * half_shaft,
            base - n * half_shaft,
        ]
        points = [(float(p[0]), float(p[1])) for p in np.clip(shape, -_PIXEL_LIMIT, _PIXEL_LIMIT)]
        pg.draw.polygon(canvas, ARROW, points)
        pg.draw.aalines(canvas, ARROW, True, points)

    def close(self) -> None:
        """Release the window (human mode). Safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        if self.mode == "human" and self._window is not None:
            self._pg.display.quit()
            self._window = None
            self._clock = None


GIF_SHORTEST_FRAME = 0.02
"""s: the shortest frame a GIF plays as written. Its delays are whole hundredths of a
second, and browsers play a delay under 2/100 s as 1/10 s."""


def save_gif(
    frames: Iterable[np.ndarray], path: str | Path, frame_seconds: float, scale: float = 0.5
) -> int:
    """Write `frames`, each (H, W, 3) uint8, to `path` as a looping GIF resized by
    `scale`, showing each for `frame_seconds` s (at least `GIF_SHORTEST_FRAME`): the
    delays are whole hundredths, rounded so frame k starts within 5 ms of
    k * frame_seconds. Returns how many frames it wrote (Pillow stores a frame equal
    to the one before as a longer delay of that one). Needs Pillow."""
    if not frame_seconds >= GIF_SHORTEST_FRAME * (1 - 1e-9):  # k steps of dt = 0.02 / k
        raise ValueError(
            f"frame_seconds must be >= {GIF_SHORTEST_FRAME} s, the shortest GIF frame that "
            f"plays as written, got {frame_seconds}"
        )
    from PIL import Image

    images = []
    for frame in frames:
        image = Image.fromarray(frame)
        if scale != 1.0:
            size = (round(image.width * scale), round(image.height * scale))
            image = image.resize(size, Image.Resampling.LANCZOS)
        # 256 colours: with fewer, median cut spends them on the sky's gradient and
        # merges the small bodies' colours (128 moved them by up to 47 per channel).
        images.append(image.quantize(colors=256, method=Image.Quantize.MEDIANCUT))
    if not images:
        raise ValueError("no frames to write")
    starts = np.round(np.arange(len(images) + 1) * frame_seconds * 100.0)  # 1/100 s
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=(np.diff(starts) * 10).astype(int).tolist(),  # ms, whole hundredths
        loop=0,
        optimize=True,
    )
    return len(images)


def _has_display() -> bool:
    """True if a window system looks reachable (always on Windows and macOS)."""
    if not sys.platform.startswith("linux") and "bsd" not in sys.platform:
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


__all__ = [
    "BodyView",
    "FrameView",
    "Renderer",
    "SceneView",
    "body_colour",
    "body_views",
    "check_gif_support",
    "fitted_bounds",
    "import_pygame",
    "polygon_centroid",
    "save_gif",
]
