"""The one renderer of every env kind: a top-down world view and a follower's panoramic image.

Imported by the envs only when ``render()`` is first called.  It draws with Pillow; the ``"human"``
mode shows frames with pygame.  Both are dependencies of vfl-env (a plain install renders both modes).

>>> import vfl_env
>>> from vfl_env.render import configure
>>> env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
>>> renderer = configure(env, 640, 480)          # optional: a size, trail length, ...
>>> _ = env.reset(seed=0)
>>> frame = env.render()
>>> frame.shape, frame.dtype
((480, 640, 3), dtype('uint8'))
>>> col, row = renderer.view.to_pixel(env.world.poses[0, 0, :2])   # where the leader was drawn
>>> bool(0 <= col < renderer.layout.world_box[2] and 0 <= row < 480)
True
"""

from gymnasium.error import DependencyNotInstalled

try:
    import PIL  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised only without pillow
    raise DependencyNotInstalled(
        'pillow is needed to render vfl-env frames (a dependency of vfl-env); run pip install pillow'
    ) from exc

from vfl_env.render.frame import Renderer
from vfl_env.render.glue import agent_index, close_env, configure, render_env
from vfl_env.render.views import InsetView, Layout, WorldView, make_layout

__all__ = ["Renderer", "WorldView", "InsetView", "Layout", "make_layout", "configure", "render_env",
           "close_env", "agent_index"]
