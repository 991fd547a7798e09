"""The ``"human"`` render mode: frames shown in a pygame (SDL) window."""

from __future__ import annotations

import os

import numpy as np
from gymnasium.error import DependencyNotInstalled

__all__ = ["Window"]


class Window:
    """A pygame window that shows RGB frames, paced at ``fps`` frames per second.

    Opened on the first :meth:`show`; closing it by hand just closes it (the next frame reopens it).
    Headless machines and tests can set ``SDL_VIDEODRIVER=dummy``.
    """

    def __init__(self, fps: float = 20.0, title: str = "vfl-env"):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:
            raise DependencyNotInstalled(
                'pygame is needed for render_mode="human" (a dependency of vfl-env); run pip install pygame'
            ) from exc
        self._pg = pygame
        self.fps = float(fps)
        self.title = title
        self.screen = None
        self.clock = pygame.time.Clock()

    def show(self, frame: np.ndarray) -> None:
        pg = self._pg
        h, w = frame.shape[:2]
        if self.screen is None or self.screen.get_size() != (w, h):
            pg.display.init()
            self.screen = pg.display.set_mode((w, h))
            pg.display.set_caption(self.title)
        surface = pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self.screen.blit(surface, (0, 0))
        if any(event.type == pg.QUIT for event in pg.event.get()):
            self.close()
            return
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        if self.screen is not None:
            self._pg.display.quit()
            self.screen = None
