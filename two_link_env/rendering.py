"""Drawing the arm with pygame (imported lazily; install the ``render`` extra)."""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

from two_link_env.kinematics import elbow_position, tip_position
from two_link_env.params import ArmParams

SIZE = 500


def _import_pygame():
    try:
        import pygame
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "rendering needs pygame; install it with `pip install two-link-arm[render]`"
        ) from exc
    return pygame


class ArmRenderer:
    """Draws the arm (blue), the target pose (grey, dashed look) and torque arcs (red/green)."""

    def __init__(self, mode: str, fps: int) -> None:
        """Open a window (``"human"``) or an off-screen surface (``"rgb_array"``)."""
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        self._pg = _import_pygame()
        self._mode = mode
        self._fps = fps
        self._pg.display.init()  # not pygame.init(): no audio device is needed
        if mode == "human":
            self._screen = self._pg.display.set_mode((SIZE, SIZE))
            self._clock = self._pg.time.Clock()
        else:
            self._screen = self._pg.Surface((SIZE, SIZE))
            self._clock = None

    def draw(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        tau: NDArray[np.float64],
        max_torque: tuple[float, float],
        params: ArmParams,
        t: float,
    ) -> NDArray[np.uint8] | None:
        """Render one frame; returns an ``(H, W, 3)`` uint8 array in ``rgb_array`` mode."""
        pg = self._pg
        surf = self._screen
        surf.fill((255, 255, 255))
        reach = params.l1 + params.l2
        scale = 0.45 * SIZE / reach
        centre = np.array([SIZE / 2, SIZE / 2])

        def px(p: NDArray[np.float64]) -> tuple[int, int]:
            return int(centre[0] + scale * p[0]), int(centre[1] - scale * p[1])

        origin = px(np.zeros(2))
        for pose, colour, width in ((qd, (170, 170, 170), 3), (q, (40, 90, 200), 8)):
            elbow, tip = px(elbow_position(pose, params)), px(tip_position(pose, params))
            pg.draw.line(surf, colour, origin, elbow, width)
            pg.draw.line(surf, colour, elbow, tip, width)
            pg.draw.circle(surf, colour, elbow, width + 2)
            pg.draw.circle(surf, colour, tip, width + 2)
        joints = (origin, px(elbow_position(q, params)))
        for j in range(2):
            frac = float(np.clip(tau[j] / max_torque[j], -1.0, 1.0))
            if abs(frac) < 1e-3:
                continue
            radius = 18 + 6 * j
            colour = (200, 40, 40) if frac > 0 else (40, 160, 60)
            rect = pg.Rect(joints[j][0] - radius, joints[j][1] - radius, 2 * radius, 2 * radius)
            start, stop = (np.pi / 2, np.pi / 2 + 2 * np.pi * abs(frac))
            pg.draw.arc(surf, colour, rect, start, stop, 4)
        pg.draw.circle(surf, (0, 0, 0), origin, 5)
        if self._mode == "human":
            pg.event.pump()
            pg.display.flip()
            self._clock.tick(self._fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        """Release pygame's display."""
        self._pg.display.quit()
