"""pygame top-down renderer for the E-DSAC highway envs (works offscreen, also under ``SDL_VIDEODRIVER=dummy``).

The view is centred on the ego and rotated so the road runs left to right at the ego (heading-up along the road).
Drawn: road surface, lane lines (dashed inside, solid edges), traffic (grey; trucks darker), the vehicles currently
observed (the paper's red boxes), the ego (blue), and the sensor ranges (lidar circle, camera wedge).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from edsac_envs.core.geometry import box_corners


class Renderer:
    """Draws a :class:`~edsac_envs.core.task.DrivingTask` scene.

    :param config: env config (``screen_width``, ``screen_height`` px, ``scaling`` px/m, ``centering_position``,
        ``show_sensors``)
    :param human: open a window (``render_mode="human"``) instead of drawing offscreen
    """

    def __init__(self, config: dict, human: bool = False) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        # Function level: only rendering needs pygame, and its support banner is silenced by the variable set first.
        import pygame

        self.pg = pygame
        pygame.display.init() if human else None
        self.w, self.h = int(config["screen_width"]), int(config["screen_height"])
        self.scale = float(config["scaling"])
        self.center = (float(config["centering_position"][0]) * self.w, float(config["centering_position"][1]) * self.h)
        self.show_sensors = bool(config["show_sensors"])
        self.human = human
        self.window = pygame.display.set_mode((self.w, self.h)) if human else None
        self.surface = pygame.Surface((self.w, self.h))

    def _tf(self, xy: np.ndarray, ox: float, oy: float, rot: float) -> np.ndarray:
        """World points -> screen pixels (..., 2): centred on ``(ox, oy)``, rotated by ``-rot``, scaled.

        :param xy: world points (..., 2) (m)
        :param ox: view centre x (m)
        :param oy: view centre y (m)
        :param rot: view rotation (rad): the road heading at the ego
        """
        c, s = math.cos(-rot), math.sin(-rot)
        dx, dy = xy[..., 0] - ox, xy[..., 1] - oy
        u = (dx * c - dy * s) * self.scale + self.center[0]
        v = self.center[1] - (dx * s + dy * c) * self.scale
        return np.stack([u, v], axis=-1)

    def draw(self, task: Any) -> np.ndarray:
        """Render one frame; returns it as an (H, W, 3) uint8 array.

        :param task: the task core whose road, traffic, ego and sensors to draw
        """
        pg, surf, road, e = self.pg, self.surface, task.road, task.ego
        rot = float(task.road_heading)
        ox, oy = e.x, e.y
        surf.fill((100, 160, 90))
        span = (self.w / self.scale) * 1.2
        s = np.linspace(task.s - span, task.s + span, 80)
        hw = road.half_width
        left = np.stack(road.to_world(s, hw)[:2], axis=-1)
        right = np.stack(road.to_world(s, -hw)[:2], axis=-1)
        poly = np.concatenate([self._tf(left, ox, oy, rot), self._tf(right[::-1], ox, oy, rot)])
        pg.draw.polygon(surf, (90, 90, 90), poly.tolist())
        for k in range(road.n_lanes + 1):
            d = -hw + k * road.lane_width
            line = self._tf(np.stack(road.to_world(s, d)[:2], axis=-1), ox, oy, rot)
            if k in (0, road.n_lanes):
                pg.draw.lines(surf, (240, 240, 240), False, line.tolist(), 2)
            else:
                for i in range(0, len(line) - 1, 2):
                    pg.draw.line(surf, (230, 230, 230), line[i].tolist(), line[i + 1].tolist(), 1)
        if self.show_sensors:
            cfg = task.sensors.config
            sx, sy = task.sensors.origin(e.x, e.y, e.phi)
            cx, cy = self._tf(np.array([sx, sy]), ox, oy, rot)
            overlay = pg.Surface((self.w, self.h), pg.SRCALPHA)
            pg.draw.circle(overlay, (255, 255, 0, 40), (cx, cy), cfg.lidar_range * self.scale)
            half = math.radians(cfg.camera_fov_deg) / 2
            ang = e.phi + np.linspace(-half, half, 12)
            arc = np.stack([sx + cfg.camera_range * np.cos(ang), sy + cfg.camera_range * np.sin(ang)], axis=-1)
            wedge = np.concatenate([np.array([[cx, cy]]), self._tf(arc, ox, oy, rot)])
            pg.draw.polygon(overlay, (0, 200, 255, 50), wedge.tolist())
            surf.blit(overlay, (0, 0))
        t = task.traffic
        if len(t):
            corners = self._tf(box_corners(t.x, t.y, t.heading, t.length, t.width), ox, oy, rot)
            observed = np.zeros(len(t), dtype=bool)
            observed[task.observed] = True
            visible = np.all((corners > -50) & (corners < np.array([self.w + 50, self.h + 50])), axis=(1, 2))
            for j in np.flatnonzero(visible):  # rendering only, not the step hot path
                color = (60, 60, 60) if t.kind[j] == 3 else (200, 200, 200)
                pg.draw.polygon(surf, color, corners[j].tolist())
                if observed[j]:
                    pg.draw.polygon(surf, (230, 30, 30), corners[j].tolist(), 2)
        ego = self._tf(task.ego_corners(), ox, oy, rot)
        pg.draw.polygon(surf, (40, 90, 230), ego.tolist())
        if self.human and self.window is not None:
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
        return np.transpose(pg.surfarray.array3d(surf), (1, 0, 2)).copy()

    def close(self) -> None:
        """Close the window (human mode)."""
        if self.human:
            self.pg.display.quit()
