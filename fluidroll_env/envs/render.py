"""Drawing of a FluidRoll robot with pygame (imported only when rendering).

The picture shows the ground with distance ticks (the camera follows the
carrier; on a terrain, the ground's profile under and around it), the carrier
with a spoke that makes its rotation visible, the pipe,
the core (blue while it swings, orange once it has circulated over the top),
the motor torque as a bar, and time and distance as text.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..physics.dynamics import GAMMA, HORIZONTAL_POSITION, THETA

WIDTH, HEIGHT = 600, 400
PIXELS_PER_METRE = 700.0
GROUND_Y = 330  # screen row of the ground line
TICK_SPACING = 0.1  # m between ground ticks
LABEL_EVERY = 5  # label every fifth tick (0.5 m)

SKY = (246, 248, 252)
GROUND = (120, 110, 100)
SHELL = (60, 60, 70)
PIPE = (150, 190, 220)
FLUID = (222, 236, 248)
SWING = (40, 90, 200)
CIRCULATION = (230, 120, 20)
TEXT = (20, 20, 20)
POSITIVE = (40, 160, 70)
NEGATIVE = (200, 50, 50)


class Renderer:
    """Draws one robot of a simulator; ``mode`` is ``"rgb_array"`` or ``"human"``."""

    def __init__(self, mode: str, fps: float):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                'rendering needs pygame: pip install "fluidroll_env[render]"'
            ) from exc
        self.pygame = pygame
        self.mode = mode
        self.fps = fps

        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode((WIDTH, HEIGHT))
            pygame.display.set_caption("FluidRoll")
            self.clock = pygame.time.Clock()
        else:
            self.window = None
            self.clock = None
        self.surface = pygame.Surface((WIDTH, HEIGHT))
        pygame.font.init()
        self.font = pygame.font.Font(None, 22)

    def draw(self, core, row: int):
        """Draw robot ``row`` of a `FluidRollCore`; returns an (H, W, 3) uint8 frame in ``"rgb_array"`` mode."""
        pg = self.pygame
        sim = core.sim
        surf = self.surface
        p = sim.row_params[row]
        big_r, r, d_core = p.body_radius, p.pipe_radius, p.core_diameter
        theta = float(sim.states[row, THETA])
        phi = theta + float(sim.states[row, GAMMA])
        x = big_r * theta
        scale = PIXELS_PER_METRE * 0.145 / big_r  # keep the carrier the same size on screen
        cx = WIDTH // 2
        cy = GROUND_Y - big_r * scale

        surf.fill(SKY)
        # Ground and distance ticks; the camera follows the carrier.
        pg.draw.rect(surf, (225, 220, 210), (0, GROUND_Y, WIDTH, HEIGHT - GROUND_Y))
        pg.draw.line(surf, GROUND, (0, GROUND_Y), (WIDTH, GROUND_Y), 3)
        half_width_m = WIDTH / 2 / scale
        first = math.floor((x - half_width_m) / TICK_SPACING)
        last = math.ceil((x + half_width_m) / TICK_SPACING)
        for k in range(first, last + 1):
            sx = cx + (k * TICK_SPACING - x) * scale
            major = k % LABEL_EVERY == 0
            pg.draw.line(surf, GROUND, (sx, GROUND_Y), (sx, GROUND_Y + (14 if major else 7)), 2)
            if major:
                label = self.font.render(f"{k * TICK_SPACING:.1f} m", True, TEXT)
                surf.blit(label, (sx - label.get_width() / 2, GROUND_Y + 18))
        self._draw_terrain(core, row, scale, cx, cy)

        # Carrier, fluid-filled pipe and a spoke turning with θ (clockwise = forward).
        pipe_width = max(2, int((big_r - r) * scale * 2))
        pg.draw.circle(surf, FLUID, (cx, cy), r * scale + pipe_width / 2)
        pg.draw.circle(surf, PIPE, (cx, cy), r * scale + pipe_width / 2, 2)
        pg.draw.circle(surf, PIPE, (cx, cy), max(1, r * scale - pipe_width / 2), 2)
        pg.draw.circle(surf, SKY, (cx, cy), max(1, r * scale - pipe_width / 2 - 2))
        pg.draw.circle(surf, SHELL, (cx, cy), big_r * scale + 2, 4)
        spoke_end = (cx + big_r * scale * math.sin(theta), cy - big_r * scale * math.cos(theta))
        pg.draw.line(surf, SHELL, (cx, cy), spoke_end, 3)
        pg.draw.circle(surf, SHELL, spoke_end, 5)
        pg.draw.circle(surf, SHELL, (cx, cy), 4)

        # Core at absolute angle φ: offset (−r sin φ, −r cos φ) from the centre (forward, up).
        core = (cx - r * scale * math.sin(phi), cy + r * scale * math.cos(phi))
        circulating = sim.circulations[row] > 0
        pg.draw.circle(surf, CIRCULATION if circulating else SWING, core, max(4, d_core * scale / 2))

        # Motor torque bar, from the middle of the gauge; right = positive (forward drive).
        frac = float(np.clip(sim.motor_torque[row] / sim.settings.max_torque, -1.0, 1.0))
        gx, gy, gw, gh = 20, 40, 160, 14
        pg.draw.rect(surf, (210, 210, 210), (gx, gy, gw, gh))
        half = gw / 2
        if frac >= 0:
            pg.draw.rect(surf, POSITIVE, (gx + half, gy, half * frac, gh))
        else:
            pg.draw.rect(surf, NEGATIVE, (gx + half + half * frac, gy, -half * frac, gh))
        pg.draw.line(surf, TEXT, (gx + half, gy - 3), (gx + half, gy + gh + 3), 1)
        texts = [
            (f"motor torque {sim.motor_torque[row] * 1e3:+.3f} mN·m", (gx, gy - 20)),
            (f"t = {sim.time[row]:.2f} s", (WIDTH - 150, 12)),
            (f"x = {x:.3f} m", (WIDTH - 150, 32)),
            ("circulating" if circulating else "swinging", (WIDTH - 150, 52)),
        ]
        for text, pos in texts:
            surf.blit(self.font.render(text, True, TEXT), pos)

        if self.mode == "human":
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), (1, 0, 2)).copy()

    def _draw_terrain(self, core, row: int, scale: float, cx: float, cy: float) -> None:
        """On a terrain other than flat, redraw the background: the ground under the centre path, with ticks at
        every 0.1 m of horizontal position X and the carrier's X and height; the carrier's centre stays at (cx, cy)."""
        terrain = core.sim.row_terrains[row]
        if terrain.is_flat:
            return
        pg = self.pygame
        surf = self.surface
        p = core.sim.row_params[row]
        x_now = float(core.sim.states[row, HORIZONTAL_POSITION])
        h_now = float(terrain.height(x_now))
        half = WIDTH / 2 / scale + p.body_radius
        centre_x = np.linspace(x_now - half, x_now + half, 241)
        ground_x, ground_y = terrain.ground(centre_x, p.body_radius)
        points = [(cx + (gx - x_now) * scale, cy - (gy - h_now) * scale) for gx, gy in zip(ground_x, ground_y)]
        surf.fill(SKY)
        pg.draw.polygon(surf, (225, 220, 210), points + [(points[-1][0], HEIGHT), (points[0][0], HEIGHT)])
        pg.draw.lines(surf, GROUND, False, points, 3)
        first = math.ceil((x_now - half) / TICK_SPACING)
        last = math.floor((x_now + half) / TICK_SPACING)
        ticks = np.arange(first, last + 1)
        tick_y = np.interp(ticks * TICK_SPACING, ground_x, ground_y)
        for k, gx, gy in zip(ticks, ticks * TICK_SPACING, tick_y):
            sx, sy = cx + (gx - x_now) * scale, cy - (gy - h_now) * scale
            major = k % LABEL_EVERY == 0
            pg.draw.line(surf, GROUND, (sx, sy), (sx, sy + (14 if major else 7)), 2)
            if major:
                label = self.font.render(f"{gx:.1f} m", True, TEXT)
                surf.blit(label, (sx - label.get_width() / 2, sy + 18))
        surf.blit(self.font.render(f"X = {x_now:.3f} m, h = {h_now:+.3f} m", True, TEXT), (WIDTH - 220, 72))

    def close(self):
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None
