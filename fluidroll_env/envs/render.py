"""Drawing of a FluidRoll robot with pygame (imported only when rendering).

A picture shows the ground with distance ticks (the camera follows the carrier), the
carrier with a spoke that makes its rotation visible, the pipe, the core (blue while it
swings, orange once it has passed over the top), the motor torque as a bar, and time,
distance, pattern and passes as text. On a terrain other than flat the ground is its
profile under and around the carrier, with ticks of the horizontal position X. What is
drawn is a `RobotView`: plain values, taken from a live robot of a `FluidRollCore`
(`RobotView.of_robot`) or from a recorded trajectory, so the same picture serves the envs'
``render()``, videos and the race of several controllers (`Lane`: a label and a shared distance track).

The layout scales with the picture's height; 600 × 400 pixels is the envs' size.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..physics.dynamics import GAMMA, HORIZONTAL_POSITION, THETA
from ..physics.params import FluidRollParams
from ..physics.settings import EnvSettings

__all__ = ["Renderer", "RobotView", "Lane", "PALETTE", "WIDTH", "HEIGHT"]

WIDTH, HEIGHT = 600, 400
PIXELS_PER_METRE = 700.0  # at HEIGHT pixels and the paper's R = 0.145 m
TICK_SPACING = 0.1  # m between ground ticks
LABEL_EVERY = 5  # label every fifth tick (0.5 m)
TRACK_ROOM = 9  # pixels at the bottom kept free of ground labels: a race track's strip and its marker

PALETTE = {
    "sky": (246, 248, 252),
    "earth": (225, 220, 210),
    "ground": (120, 110, 100),
    "shell": (60, 60, 70),
    "pipe": (150, 190, 220),
    "fluid": (222, 236, 248),
    "swing": (40, 90, 200),
    "circulation": (230, 120, 20),
    "text": (20, 20, 20),
    "positive": (40, 160, 70),
    "negative": (200, 50, 50),
    "gauge": (210, 210, 210),
}
"""The colours of every picture (RGB); the replay page draws with the same ones."""

_PAPER = FluidRollParams()


@dataclass(frozen=True)
class RobotView:
    """One picture's worth of a robot, as plain values.

    Attributes:
        theta: carrier rotation θ (rad); the spoke is drawn at this angle.
        phi: the core's absolute angle φ = θ + γ (rad, 0 at the bottom of the pipe).
        motor_torque: the motor torque T_m held over the last step (N·m).
        time: time since the episode started (s).
        x: carrier displacement R θ (m); the camera and the distance ticks follow it.
        circulations: passes of the core over the top since the episode started.
        max_torque: the torque of a full gauge (N·m).
        body_radius, pipe_radius, core_diameter: the robot's R, r and D_c (m).
        terrain: the robot's `Terrain` (None: flat ground).
        horizontal_position: the centre's horizontal position X on the terrain (m).
        ended: how the episode ended if it ended early (e.g. ``"ended at 4.12 s: escaped the pit"``): the
            picture is greyed and says so; empty while it runs.
    """

    theta: float
    phi: float
    motor_torque: float
    time: float
    x: float
    circulations: int = 0
    max_torque: float = EnvSettings().max_torque
    body_radius: float = _PAPER.body_radius
    pipe_radius: float = _PAPER.pipe_radius
    core_diameter: float = _PAPER.core_diameter
    terrain: object = None
    horizontal_position: float = 0.0
    ended: str = ""

    @property
    def pattern(self) -> str:
        """``"swing"`` until the core's first pass over the top, ``"circulation"`` from then on."""
        return "circulation" if self.circulations > 0 else "swing"

    @classmethod
    def of_robot(cls, core, row: int) -> RobotView:
        """The view of robot ``row`` of a `FluidRollCore` as it is now."""
        sim = core.sim
        p = sim.row_params[row]
        theta = float(sim.states[row, THETA])
        return cls(theta=theta, phi=theta + float(sim.states[row, GAMMA]), motor_torque=float(sim.motor_torque[row]),
                   time=float(sim.time[row]), x=p.body_radius * theta, circulations=int(sim.circulations[row]),
                   max_torque=sim.settings.max_torque, body_radius=p.body_radius, pipe_radius=p.pipe_radius,
                   core_diameter=p.core_diameter, terrain=sim.row_terrains[row],
                   horizontal_position=float(sim.states[row, HORIZONTAL_POSITION]))


@dataclass(frozen=True)
class Lane:
    """What a robot's lane in a race adds to its picture.

    Attributes:
        label: the controller's name, written at the top left.
        color: its colour (RGB), a swatch beside the label and its marker on the track.
        positions: every robot's x (m) at this instant, this lane's included (empty: no track).
        index: which of ``positions`` is this lane's robot.
        track_length: the distance (m) at the track's right end.
        track_start: the distance (m) at its left end (negative when a robot rolls backwards).
    """

    label: str
    color: tuple[int, int, int]
    positions: tuple[float, ...] = ()
    index: int = 0
    track_length: float = 1.0
    track_start: float = 0.0


class Renderer:
    """Draws robots with pygame; ``mode`` is ``"rgb_array"`` (frames) or ``"human"`` (a window).

    ``width`` and ``height`` are the picture's size in pixels (default 600 × 400).
    """

    def __init__(self, mode: str, fps: float, width: int = WIDTH, height: int = HEIGHT):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                'rendering needs pygame: pip install "fluidroll_env[render]"'
            ) from exc
        if width < 160 or height < 80:
            raise ValueError(f"a picture needs at least 160 × 80 pixels, got {width} × {height}")
        self.pygame = pygame
        self.mode = mode
        self.fps = fps
        self.width, self.height = int(width), int(height)
        self.layout = self.height / HEIGHT

        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode((self.width, self.height))
            pygame.display.set_caption("FluidRoll")
            self.clock = pygame.time.Clock()
        else:
            self.window = None
            self.clock = None
        self.surface = pygame.Surface((self.width, self.height))
        pygame.font.init()
        self.font = pygame.font.Font(None, max(15, round(22 * self.layout)))
        self.ground_y = round(self.height * 0.825)  # screen row of the ground line

    def draw(self, core, row: int):
        """Draw robot ``row`` of a `FluidRollCore`; returns an (H, W, 3) uint8 frame in ``"rgb_array"`` mode."""
        return self.draw_view(RobotView.of_robot(core, row))

    def draw_view(self, view: RobotView, lane: Lane | None = None):
        """Draw ``view`` (with a race ``lane``'s label and track); an (H, W, 3) uint8 frame in ``"rgb_array"`` mode."""
        pg = self.pygame
        surf = self.surface
        scale = PIXELS_PER_METRE * self.layout * _PAPER.body_radius / view.body_radius  # same size on screen
        cx = self.width // 2
        cy = self.ground_y - view.body_radius * scale

        surf.fill(PALETTE["sky"])
        if view.terrain is None or view.terrain.is_flat:
            self.draw_ground(view.x, scale)
        else:
            self._draw_terrain(view, scale, cx, cy)
        self._draw_robot(view, scale, cx, cy)
        self._draw_readout(view, lane)
        if lane is not None and lane.positions:
            self._draw_track(lane)
        if view.ended:
            self._draw_ended(view.ended)

        if self.mode == "human":
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), (1, 0, 2)).copy()

    def _label_top(self, top: float, height: int) -> float:
        """``top`` moved up so that a label ``height`` pixels high stays above the picture's bottom edge and the
        race track's strip (`TRACK_ROOM` pixels)."""
        return min(top, self.height - TRACK_ROOM - height)

    def draw_ground(self, x: float, scale: float) -> None:
        """The ground under a carrier at displacement ``x`` (m), with distance ticks (``scale``: pixels per metre)."""
        pg, surf, gy = self.pygame, self.surface, self.ground_y
        pg.draw.rect(surf, PALETTE["earth"], (0, gy, self.width, self.height - gy))
        pg.draw.line(surf, PALETTE["ground"], (0, gy), (self.width, gy), 3)
        half_width_m = self.width / 2 / scale
        minor, major = max(4, round(7 * self.layout)), max(6, round(14 * self.layout))
        for k in range(math.floor((x - half_width_m) / TICK_SPACING), math.ceil((x + half_width_m) / TICK_SPACING) + 1):
            sx = self.width // 2 + (k * TICK_SPACING - x) * scale
            labelled = k % LABEL_EVERY == 0
            if labelled:
                label = self.font.render(f"{k * TICK_SPACING:.1f} m", True, PALETTE["text"])
                if not 0 <= sx - label.get_width() / 2 <= self.width - label.get_width():
                    label = None  # it would be cut at the picture's edge
                top = self._label_top(gy + major + 2, label.get_height() if label else 0)
                pg.draw.line(surf, PALETTE["ground"], (sx, gy), (sx, max(gy, min(gy + major, top - 1))), 2)
                if label:
                    surf.blit(label, (sx - label.get_width() / 2, top))
            else:
                pg.draw.line(surf, PALETTE["ground"], (sx, gy), (sx, gy + minor), 2)

    def _draw_robot(self, view: RobotView, scale: float, cx: float, cy: float) -> None:
        pg, surf = self.pygame, self.surface
        big_r, r = view.body_radius, view.pipe_radius
        # Carrier, fluid-filled pipe and a spoke turning with θ (clockwise = forward).
        pipe_width = max(2, int((big_r - r) * scale * 2))
        pg.draw.circle(surf, PALETTE["fluid"], (cx, cy), r * scale + pipe_width / 2)
        pg.draw.circle(surf, PALETTE["pipe"], (cx, cy), r * scale + pipe_width / 2, 2)
        pg.draw.circle(surf, PALETTE["pipe"], (cx, cy), max(1, r * scale - pipe_width / 2), 2)
        pg.draw.circle(surf, PALETTE["sky"], (cx, cy), max(1, r * scale - pipe_width / 2 - 2))
        pg.draw.circle(surf, PALETTE["shell"], (cx, cy), big_r * scale + 2, max(2, round(4 * self.layout)))
        spoke_end = (cx + big_r * scale * math.sin(view.theta), cy - big_r * scale * math.cos(view.theta))
        pg.draw.line(surf, PALETTE["shell"], (cx, cy), spoke_end, max(2, round(3 * self.layout)))
        pg.draw.circle(surf, PALETTE["shell"], spoke_end, max(2, round(5 * self.layout)))
        pg.draw.circle(surf, PALETTE["shell"], (cx, cy), max(2, round(4 * self.layout)))
        # Core at absolute angle φ: offset (−r sin φ, −r cos φ) from the centre (forward, up).
        core = (cx - r * scale * math.sin(view.phi), cy + r * scale * math.cos(view.phi))
        pg.draw.circle(surf, PALETTE[view.pattern], core, max(3, view.core_diameter * scale / 2))

    def _draw_readout(self, view: RobotView, lane: Lane | None) -> None:
        """Torque gauge and text: the label and torque on the left, time, distance and pattern on the right."""
        pg, surf, font = self.pygame, self.surface, self.font
        margin, line = round(12 * self.layout) + 2, font.get_linesize() + round(4 * self.layout)
        left, top = margin + 6, margin
        if lane is not None:
            swatch = font.get_height() - 4
            pg.draw.rect(surf, lane.color, (left, top + 1, swatch, swatch))
            surf.blit(font.render(lane.label, True, PALETTE["text"]), (left + swatch + 6, top))
            top += line
        surf.blit(font.render(f"motor torque {view.motor_torque * 1e3:+.3f} mN·m", True, PALETTE["text"]), (left, top))
        # Bar from the middle of the gauge; right = positive (forward drive).
        frac = float(np.clip(view.motor_torque / view.max_torque, -1.0, 1.0))
        gx, gy = left, top + line
        gw, gh = max(100, round(160 * self.layout)), max(6, round(14 * self.layout))
        half = gw / 2
        pg.draw.rect(surf, PALETTE["gauge"], (gx, gy, gw, gh))
        if frac >= 0:
            pg.draw.rect(surf, PALETTE["positive"], (gx + half, gy, half * frac, gh))
        else:
            pg.draw.rect(surf, PALETTE["negative"], (gx + half + half * frac, gy, -half * frac, gh))
        pg.draw.line(surf, PALETTE["text"], (gx + half, gy - 3), (gx + half, gy + gh + 3), 1)

        passes = "" if view.circulations == 0 else f", {view.circulations} pass{'es' if view.circulations > 1 else ''}"
        texts = [f"t = {view.time:.2f} s", f"x = {view.x:.3f} m",
                 ("swinging" if view.pattern == "swing" else "circulating") + passes]
        if view.terrain is not None and not view.terrain.is_flat:
            h_now = float(view.terrain.height(view.horizontal_position))
            texts.append(f"X = {view.horizontal_position:.3f} m, h = {h_now:+.3f} m")
        width = max(font.size(t)[0] for t in texts)
        for i, text in enumerate(texts):
            surf.blit(font.render(text, True, PALETTE["text"]), (self.width - margin - width, margin + i * line))

    def _draw_track(self, lane: Lane) -> None:
        """A strip along the bottom: every robot's distance on one scale (``track_start`` to ``track_length``), this
        lane's robot in its colour, filled from x = 0 (a tick) to its distance."""
        pg, surf = self.pygame, self.surface
        y, h = self.height - 5, 4
        span = max(lane.track_length - lane.track_start, 1e-9)

        def column(x: float) -> float:
            return float(np.clip((x - lane.track_start) / span, 0.0, 1.0)) * (self.width - 6)

        mine, zero = column(lane.positions[lane.index]), column(0.0)
        pg.draw.rect(surf, PALETTE["gauge"], (0, y, self.width, h))
        pg.draw.rect(surf, lane.color, (min(zero, mine), y, abs(mine - zero), h))
        if lane.track_start < 0:
            pg.draw.rect(surf, PALETTE["text"], (zero, y - 2, 1, h + 2))
        for i, x in enumerate(lane.positions):
            if i != lane.index:
                pg.draw.rect(surf, PALETTE["ground"], (column(x), y, 2, h))
        pg.draw.rect(surf, lane.color, (mine, y - 3, 6, h + 3))

    def _draw_ended(self, text: str) -> None:
        """Grey the picture and say, in its middle, how the episode ended."""
        pg, surf = self.pygame, self.surface
        veil = pg.Surface((self.width, self.height), pg.SRCALPHA)
        veil.fill((255, 255, 255, 150))
        surf.blit(veil, (0, 0))
        label = self.font.render(text, True, PALETTE["text"])
        box = label.get_rect(center=(self.width // 2, self.height // 2))
        pg.draw.rect(surf, PALETTE["sky"], box.inflate(10, 6))
        pg.draw.rect(surf, PALETTE["ground"], box.inflate(10, 6), 1)
        surf.blit(label, box)

    def _draw_terrain(self, view: RobotView, scale: float, cx: float, cy: float) -> None:
        """The ground of ``view.terrain`` under the centre path, with ticks at every 0.1 m of horizontal position X
        and the carrier's X and height; the carrier's centre stays at (cx, cy)."""
        pg, surf, terrain = self.pygame, self.surface, view.terrain
        x_now = view.horizontal_position
        h_now = float(terrain.height(x_now))
        half = self.width / 2 / scale + view.body_radius
        centre_x = np.linspace(x_now - half, x_now + half, 241)
        ground_x, ground_y = terrain.ground(centre_x, view.body_radius)
        points = [(cx + (gx - x_now) * scale, cy - (gy - h_now) * scale) for gx, gy in zip(ground_x, ground_y)]
        pg.draw.polygon(surf, PALETTE["earth"], points + [(points[-1][0], self.height), (points[0][0], self.height)])
        pg.draw.lines(surf, PALETTE["ground"], False, points, 3)
        minor, major = max(4, round(7 * self.layout)), max(6, round(14 * self.layout))
        ticks = np.arange(math.ceil((x_now - half) / TICK_SPACING), math.floor((x_now + half) / TICK_SPACING) + 1)
        tick_y = np.interp(ticks * TICK_SPACING, ground_x, ground_y)
        for k, gx, gy in zip(ticks, ticks * TICK_SPACING, tick_y):
            sx, sy = cx + (gx - x_now) * scale, cy - (gy - h_now) * scale
            labelled = k % LABEL_EVERY == 0
            if labelled:
                label = self.font.render(f"X {gx:.1f} m", True, PALETTE["text"])
                if not 0 <= sx - label.get_width() / 2 <= self.width - label.get_width():
                    label = None  # it would be cut at the picture's edge
                top = self._label_top(sy + major + 2, label.get_height() if label else 0)
                pg.draw.line(surf, PALETTE["ground"], (sx, sy), (sx, max(sy, min(sy + major, top - 1))), 2)
                if label:
                    surf.blit(label, (sx - label.get_width() / 2, top))
            else:
                pg.draw.line(surf, PALETTE["ground"], (sx, sy), (sx, sy + minor), 2)

    def close(self):
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None

