"""Pygame drawing of an episode: scene, margins, movers, robot and trail, lidar rays and the planner's path."""

from __future__ import annotations

import math
import os

import numpy as np

SIZE = 600


class Renderer:
    def __init__(self, scene, mode: str, fps: int):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled('pygame is not installed: pip install "sweeper-env[render]"') from None

        self.pg = pygame
        self.scene = scene
        self.mode = mode
        self.fps = fps
        x0, y0, x1, y1 = scene.bounds
        self.scale = SIZE / max(x1 - x0, y1 - y0)
        self.origin = (x0, y0)
        if mode == "human":
            pygame.display.init()  # the display only: pygame.init() would also open audio (ALSA noise headless)
            self.screen = pygame.display.set_mode((SIZE, SIZE))
            self.clock = pygame.time.Clock()
        else:
            self.screen = None
        self.canvas = pygame.Surface((SIZE, SIZE))
        self.background = self._background()

    def show(self, scene) -> None:
        """Draw ``scene`` from now on (a scene distribution's env draws a new one per episode)."""
        if scene is not self.scene:
            self.scene = scene
            self.background = self._background()

    def _xy(self, p):
        return (int(round((p[0] - self.origin[0]) * self.scale)), int(round(SIZE - (p[1] - self.origin[1]) * self.scale)))

    def _background(self):
        pg = self.pg
        surf = pg.Surface((SIZE, SIZE))
        surf.fill((255, 255, 255))
        for o in self.scene.obstacles:
            pg.draw.polygon(surf, (243, 217, 217), [self._xy(p) for p in o.outline(self.scene.clearance)])
        for o in self.scene.obstacles:
            pg.draw.polygon(surf, (85, 85, 85), [self._xy(p) for p in o.outline()])
        return surf

    def draw(self, env):
        """Draw ``env`` (a SweeperEnv after reset) through its public views: pose, trail, episode, lidar."""
        pg = self.pg
        c = self.canvas
        c.blit(self.background, (0, 0))
        episode = env.episode
        pts = [self._xy(p) for p in episode.shortest.sample(4.0)]
        if len(pts) > 1:
            pg.draw.lines(c, (80, 140, 230), False, pts, 1)
        for t in episode.targets:
            pg.draw.circle(c, (40, 160, 60), self._xy(t), 4)
        now = env.state.time
        for m in episode.movers:  # each mover's trajectory, faint, and its shape now with its 10-unit margin
            track = [self._xy(p) for p in m.trajectory_points(6.0)]
            if len(track) > 2:
                pg.draw.lines(c, (190, 200, 235), True, track, 1)
            centre = m.position(now)
            pg.draw.circle(c, (215, 222, 250), self._xy(centre), max(1, int(round((m.radius + self.scene.clearance) * self.scale))))
            pg.draw.polygon(c, (60, 80, 190), [self._xy(p) for p in m.outline(now)])
        trail = env.trail
        if len(trail) > 1:
            pg.draw.lines(c, (230, 120, 30), False, [self._xy(p) for p in trail], 2)
        x, y, h = env.pose
        offsets, _ = env.lidar_geometry
        if len(offsets):
            for r, a in zip(env.lidar_ranges(), h + offsets):
                pg.draw.line(c, (200, 200, 120), self._xy((x, y)), self._xy((x + r * math.cos(a), y + r * math.sin(a))), 1)
        pg.draw.circle(c, (200, 40, 40), self._xy((x, y)), 5)
        nose = (x + 12 * math.cos(h), y + 12 * math.sin(h))
        pg.draw.line(c, (200, 40, 40), self._xy((x, y)), self._xy(nose), 2)
        if self.mode == "human":
            self.screen.blit(c, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(c)), axes=(1, 0, 2)).copy()

    def close(self):
        if self.mode == "human":
            self.pg.display.quit()
