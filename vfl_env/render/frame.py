"""The renderer: one frame of a :class:`vfl_env.sim.World` env as an RGB array.

Left, the top-down world view, centred on the formation: robots as arrowheads on two wheels (the
leader red, with its two ground markers; followers in their own colours, with the camera as a black
dot ``delta`` ahead of the axle), trails (the leader's path is the red one), each follower's target
pose on its slot as a hollow ghost, the r_min / r_max rings (ground radius ``zeta * r``) around each
follower's camera, a line of sight from each camera to the robot it follows (dashed while that
robot's markers drop out), a dot at every 1 m grid crossing, a scale bar and the time.  Right, the
panel: the chosen follower's raw panoramic image (:class:`~vfl_env.render.views.InsetView`), a
legend and the formation error of every follower.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from vfl_env.render import style
from vfl_env.render.draw import Canvas, blend
from vfl_env.render.panel import draw_panel
from vfl_env.render.views import InsetView, WorldView, base_scale, inset_extent, make_layout, slot_poses
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.kinematics import camera_position

__all__ = ["Renderer"]


class _Trail:
    """Bounded pose history of one env, reset when that env's episode changes."""

    def __init__(self, maxlen: int):
        self.poses: deque[np.ndarray] = deque(maxlen=maxlen)
        self.step = -1
        self.key = None


class Renderer:
    """Draws frames of a world's envs; keeps each env's trails between calls.

    ``Renderer(config, width=640, height=480)`` then ``render(world, env_index=0, agent=0)`` gives a
    ``(height, width, 3)`` uint8 frame of env ``env_index`` with follower ``agent``'s camera image in
    the inset.  Trails are recorded at each call (up to ``trail_seconds`` of simulated time) and
    restart by themselves when the env is reset (its step counter goes back or its episode key
    changes), or with :meth:`reset`.  After a call, :attr:`view` (world -> pixel) and
    :attr:`inset_view` (raw image -> pixel) tell where things were drawn.  ``supersample`` draws
    that many times larger and shrinks, for smooth edges.  ``caption`` is a line of text under the
    time (e.g. the policy's name); ``fps`` paces the ``"human"`` window (default real time, 1 / dt).
    :attr:`banner`, when set, is a line of text drawn on a band across the top of the world view
    (e.g. ``vfl render`` marks a reset with ``"episode 2: reset after lost_sight"``).
    """

    def __init__(self, config: WorldConfig, width: int = 640, height: int = 480, *,
                 trail_seconds: float = 15.0, supersample: int = 2, fps: float | None = None,
                 caption: str | None = None):
        if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)) or not (
                1 <= supersample <= 4):
            raise ValueError(f"supersample must be an integer in 1..4, got {supersample!r}")
        if not np.isfinite(trail_seconds) or trail_seconds < 0:
            raise ValueError(f"trail_seconds must be a finite number >= 0, got {trail_seconds!r}")
        self.config = config
        self.layout = make_layout(width, height)
        self.supersample = int(supersample)
        self.trail_length = max(2, int(round(trail_seconds / config.dt)) + 1)
        self.base_scale = base_scale(config, self.layout)
        lay = self.layout
        self.inset_view = InsetView(lay.inset_center, lay.inset_radius, inset_extent(config))
        self.view: WorldView | None = None
        self.caption = caption
        self.banner: str | None = None
        self.fps = float(fps) if fps is not None else min(60.0, max(1.0, 1.0 / config.dt))
        self._trails: dict[int, _Trail] = {}
        self._window = None

    # ------------------------------------------------------------------ history
    def reset(self, env_index: int | None = None) -> None:
        """Forget the trails of one env (or of all)."""
        if env_index is None:
            self._trails.clear()
        else:
            self._trails.pop(int(env_index), None)

    def record(self, world, env_index: int = 0) -> None:
        """Add env ``env_index``'s current poses to its trail (once per step)."""
        trail = self._trails.setdefault(env_index, _Trail(self.trail_length))
        step, key = int(world.steps[env_index]), int(world.keys[env_index])
        poses = np.array(world.poses[env_index], dtype=float)
        new_episode = key != trail.key or step < trail.step or (
            step == trail.step and trail.poses and not np.array_equal(trail.poses[-1], poses))
        if new_episode:
            trail.poses.clear()
        if new_episode or step != trail.step:
            trail.poses.append(poses)
        trail.step, trail.key = step, key

    def trail(self, env_index: int = 0) -> np.ndarray:
        """The recorded poses of env ``env_index``, ``(T, N + 1, 3)`` (index 0 the leader)."""
        trail = self._trails.get(int(env_index))
        if trail is None or not trail.poses:
            return np.zeros((0, self.config.n_followers + 1, 3))
        return np.stack(trail.poses)

    # --------------------------------------------------------------------- view
    def view_for(self, poses: np.ndarray, alive: np.ndarray) -> WorldView:
        """A view centred on the leader and the live followers, zoomed out only if they do not fit."""
        pts = poses[np.concatenate([[True], alive]), :2]
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        box = self.layout.world_box
        margin = 1.0
        fit = min((box[2] - box[0]) / (hi[0] - lo[0] + 2 * margin),
                  (box[3] - box[1]) / (hi[1] - lo[1] + 2 * margin))
        return WorldView(box, (float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2),
                         float(min(self.base_scale, fit)))

    # ------------------------------------------------------------------- render
    def render(self, world, env_index: int = 0, agent: int = 0) -> np.ndarray:
        """The frame of env ``env_index`` of ``world``, follower ``agent`` in the inset."""
        n = self.config.n_followers
        if not 0 <= env_index < world.batch:
            raise ValueError(f"env_index must be in 0..{world.batch - 1}, got {env_index!r}")
        if not 0 <= agent < n:
            raise ValueError(f"agent must be a follower index in 0..{n - 1}, got {agent!r}")
        self.record(world, env_index)
        poses = np.array(world.poses[env_index], dtype=float)
        alive = np.array(world.alive[env_index], dtype=bool)
        view = self.view = self.view_for(poses, alive)
        canvas = Canvas((self.layout.width, self.layout.height), style.BACKGROUND, self.supersample,
                        self.layout.unit)
        self._grid(canvas, view)
        self._trails_of(canvas, view, self._trails[env_index])
        self._formation(canvas, view, poses, alive, np.array(world.seen[env_index], dtype=bool))
        self._overlay(canvas, view, float(world.steps[env_index]) * self.config.dt)
        draw_panel(canvas, self, world, env_index, agent)
        return canvas.to_array()

    def _grid(self, canvas: Canvas, view: WorldView) -> None:
        """A dot at every grid crossing (1 m, or 5 m when zoomed far out), on whole frame pixels:
        crisp, and cheap to compress in a GIF although the camera moves."""
        x0, y0, x1, y1 = view.world_bounds()
        step = 1.0 if view.scale >= 18 else 5.0
        xs = np.arange(np.floor(x0 / step), np.ceil(x1 / step) + 1) * step
        ys = np.arange(np.floor(y0 / step), np.ceil(y1 / step) + 1) * step
        d = max(1, int(round(2 * self.layout.unit)))
        for x in xs:
            for y in ys:
                px = np.floor(view.to_pixel(np.array([x, y]))) - (d // 2)
                major = (x % (5 * step) == 0) or (y % (5 * step) == 0)
                canvas.rectangle([px, px + d], fill=style.GRID_MAJOR if major else style.GRID_DOT, exact=True)

    def _trails_of(self, canvas: Canvas, view: WorldView, trail: _Trail) -> None:
        if len(trail.poses) < 2:
            return
        hist = np.stack(trail.poses)  # (T, N + 1, 3)
        for j in range(hist.shape[1] - 1, -1, -1):
            color = style.LEADER if j == 0 else style.follower_color(j - 1)
            canvas.line(view.to_pixel(hist[:, j, :2]), blend(color, style.BACKGROUND, 0.45),
                        2.0 if j == 0 else 1.5)

    def _formation(self, canvas: Canvas, view: WorldView, poses, alive, seen) -> None:
        c = self.config
        cams = camera_position(poses[1:], c.delta)
        targets = slot_poses(c, poses)
        cam_px = view.to_pixel(cams)
        for i in range(c.n_followers):  # rings first: everything else is drawn over them
            if alive[i]:
                canvas.dashed_circle(cam_px[i], c.r_max * c.zeta * view.scale, style.R_MAX, 1.0, 7)
                canvas.dashed_circle(cam_px[i], c.r_min * c.zeta * view.scale, style.R_MIN, 1.2, 4)
        for i in range(c.n_followers):
            if not alive[i]:
                continue
            color = style.follower_color(i)
            ghost = view.to_pixel(style.robot_outline(targets[i]))
            canvas.polygon(ghost, fill=blend(color, style.BACKGROUND, 0.12), outline=color, width=1.2)
            canvas.dashed_line(view.to_pixel(np.stack([poses[i + 1, :2], targets[i, :2]])), color, 1.0, 3)
            parent = view.to_pixel(poses[c.parents[i] + 1, :2])
            if seen[i]:
                canvas.line([cam_px[i], parent], style.SIGHT, 1.0)
            else:
                canvas.dashed_line([cam_px[i], parent], style.SIGHT, 1.0, 4)
        order = [j for j in range(c.n_followers, 0, -1) if not alive[j - 1]]
        order += [j for j in range(c.n_followers, 0, -1) if alive[j - 1]] + [0]
        for j in order:
            self._robot(canvas, view, poses[j], j, alive[j - 1] if j else True)

    def _robot(self, canvas: Canvas, view: WorldView, pose, j: int, alive: bool) -> None:
        c = self.config
        color = style.LEADER if j == 0 else style.follower_color(j - 1)
        if not alive:
            color = style.DEAD
        for wheel in style.wheel_outlines(pose):
            canvas.polygon(view.to_pixel(wheel), fill=style.CAMERA)
        canvas.polygon(view.to_pixel(style.robot_outline(pose)), fill=color,
                       outline=blend(color, (0, 0, 0), 0.6), width=1.0)
        center = view.to_pixel(pose[:2])
        if j == 0:  # the leader's two ground markers: axle and one marker_baseline ahead
            ahead = pose[:2] + c.marker_baseline * np.array([np.cos(pose[2]), np.sin(pose[2])])
            for m in (pose[:2], ahead):
                canvas.circle(view.to_pixel(m), 2.2, fill=style.MARKER, outline=style.CAMERA, width=0.8)
        else:
            canvas.circle(view.to_pixel(camera_position(pose, c.delta)), 2.4, fill=style.CAMERA)
            if not alive:
                d = 5.0 * self.layout.unit
                canvas.line([center - d, center + d], style.TEXT, 1.5)
                canvas.line([center + [d, -d], center + [-d, d]], style.TEXT, 1.5)
        label = "L" if j == 0 else f"F{j - 1}"
        lift = min(max(0.4 * view.scale, 12 * self.layout.unit), 20 * self.layout.unit)
        canvas.text(center + np.array([0.0, -lift]), label, style.TEXT, 11, "md")

    def _overlay(self, canvas: Canvas, view: WorldView, t: float) -> None:
        u = self.layout.unit
        x0, y0, x1, y1 = view.box
        canvas.text((x0 + 10 * u, y0 + 8 * u), f"t = {t:6.2f} s", style.TEXT, 15)
        if self.caption:
            canvas.text((x0 + 10 * u, y0 + 28 * u), self.caption, style.MUTED, 10)
        length = next((m for m in (0.5, 1, 2, 5, 10, 20, 50, 100) if m * view.scale >= 60 * u), 100)
        px = length * view.scale
        left, base = x0 + 12 * u, y1 - 14 * u
        canvas.line([(left, base), (left + px, base)], style.TEXT, 2.0)
        for x in (left, left + px):
            canvas.line([(x, base - 4 * u), (x, base + 1 * u)], style.TEXT, 1.5)
        canvas.text((left + px / 2, base - 5 * u), f"{length:g} m", style.TEXT, 10, "md")
        canvas.text((x1 - 8 * u, y1 - 8 * u), "dots: 1 m grid" if view.scale >= 18 else "dots: 5 m grid",
                    style.MUTED, 9, "rd")
        if self.banner:
            top = y0 + 46 * u
            canvas.rectangle([(x0, top), (x1, top + 24 * u)], fill=style.BANNER)
            canvas.text(((x0 + x1) / 2, top + 12 * u), self.banner, style.BANNER_TEXT, 13, "mm")

    # -------------------------------------------------------------------- human
    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` in a pygame window (opened on first use), paced at :attr:`fps`."""
        if self._window is None:
            from vfl_env.render.window import Window

            self._window = Window(self.fps)
        self._window.show(frame)

    def close(self) -> None:
        """Close the window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None
