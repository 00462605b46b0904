"""Play FluidRoll by hand: drive the motor from the keyboard and feel where the core tips over the top.

    python -m fluidroll_env.play                          # FluidRoll-v0, 0.24 mN·m per key press
    python -m fluidroll_env.play --torque 0.25 --env FluidRollGoal-v0

Keys (pygame window, ``pip install "fluidroll_env[render]"``):

=====================  ==========================================================
→ or D (held)          drive forward at the chosen torque
← or A (held)          drive backward at the chosen torque
C                      cruise: drive forward without holding a key (C again: off)
↑ / ↓                  raise / lower the chosen torque by 0.01 mN·m (Shift: 0.001)
R                      start a new episode
Esc or Q               quit
=====================  ==========================================================

The bar under the picture shows the chosen torque against the env's ``max_torque`` and, for
the paper's robot, its critical torque (0.2487 mN·m from rest, docs/model.md §10): cruise at
0.24 mN·m and the core swings in the lower half of the pipe and rolls the carrier about 5.9 m
in 4 s; at 0.25 mN·m it goes over the top and the carrier rolls about 3.5 m. Each finished
episode's distance and passes over the top are listed under the bar. Episodes start from the
paper's rest state unless ``--noise`` is given.

`Player` is the loop (one `Player.tick` per control step, pygame events in, a frame out);
`play` runs it until the window closes and returns the finished episodes.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from fluidroll_env.envs.registry import fluidroll_spec
from fluidroll_env.envs.render import HEIGHT, PALETTE, WIDTH
from fluidroll_env.physics.params import FluidRollParams

__all__ = ["Player", "KeyboardTorque", "Episode", "play", "main", "CRITICAL_TORQUE_MNM", "PANEL_HEIGHT"]

CRITICAL_TORQUE_MNM = 0.2487
"""The paper's robot's critical torque from rest (mN·m, docs/model.md §10): the core swings below it."""
PANEL_HEIGHT = 96
"""Pixels under the picture for the torque bar, the keys and the finished episodes."""
STEP_MNM, FINE_STEP_MNM = 0.01, 0.001


@dataclass
class Episode:
    """A finished episode: how far the carrier rolled (m), the passes over the top, its length (s)."""

    distance: float
    passes: int
    seconds: float

    def describe(self) -> str:
        pattern = "swing" if self.passes == 0 else f"{self.passes} pass{'es' if self.passes > 1 else ''} over the top"
        return f"{self.distance:.2f} m in {self.seconds:.1f} s, {pattern}"


@dataclass
class KeyboardTorque:
    """The torque the keys ask for: a chosen level (mN·m), the drive keys held, and cruise.

    ``level_mNm`` stays within (0, ``max_mNm``]; `torque_mNm` is +level while forward is held
    or cruise is on, −level while backward is held, 0 otherwise (forward wins over backward).
    """

    level_mNm: float
    max_mNm: float
    forward: bool = False
    backward: bool = False
    cruise: bool = False

    def __post_init__(self):
        if not 0.0 < self.level_mNm <= self.max_mNm:
            raise ValueError(f"torque must lie in (0, {self.max_mNm:g}] mN·m (the env's max_torque), "
                             f"got {self.level_mNm:g}")

    def adjust(self, by_mNm: float) -> None:
        """Change the level by ``by_mNm``, kept within (0, max]."""
        self.level_mNm = float(np.clip(round(self.level_mNm + by_mNm, 6), FINE_STEP_MNM, self.max_mNm))

    @property
    def torque_mNm(self) -> float:
        if self.forward or self.cruise:
            return self.level_mNm
        return -self.level_mNm if self.backward else 0.0

    def action(self) -> np.ndarray:
        """The env's action for this torque (fraction of ``max_torque``, shape (1,), float32)."""
        return np.array([self.torque_mNm / self.max_mNm], dtype=np.float32)


class Player:
    """The play loop on one env: keys in, one control step per `tick`, the picture and panel out.

    Args:
        env_id: a registered FluidRoll env id.
        torque_mNm: the drive keys' torque at the start (mN·m).
        seed: seed of the first episode (None: random); later episodes continue the env's generator.
        fps: frames (control steps) per second; default the env's own rate, real time.
        noise: start each episode with the env's start noise; by default every episode starts
            from the paper's rest state, so that the boundary between swing and circulation is
            exactly the critical torque.

    Attributes: ``keys`` (the `KeyboardTorque`), ``episodes`` (the finished `Episode` list),
    ``info`` (the env's latest info), ``over`` (the episode has ended), ``running``.
    """

    def __init__(self, env_id: str = "FluidRoll-v0", torque_mNm: float = 0.24, seed: int | None = None,
                 fps: float | None = None, noise: bool = False):
        fluidroll_spec(env_id)  # a clear error for an unknown id
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            raise ValueError('playing needs pygame: pip install "fluidroll_env[render]"') from None
        self.pygame = pygame
        self.env_id = env_id
        self.env = gym.make(env_id, render_mode="rgb_array", **({} if noise else {"reset_noise_scale": 0.0}))
        base = self.env.unwrapped
        try:
            self.keys = KeyboardTorque(float(torque_mNm), base.max_torque * 1e3)
        except ValueError:
            self.env.close()
            raise
        self.show_critical = base.params == FluidRollParams()
        self.episodes: list[Episode] = []
        pygame.display.init()
        pygame.font.init()
        self.window = pygame.display.set_mode((WIDTH, HEIGHT + PANEL_HEIGHT))
        pygame.display.set_caption(f"FluidRoll: {env_id} by hand")
        self.font = pygame.font.Font(None, 20)
        self.small_font = pygame.font.Font(None, 18)
        self.clock = pygame.time.Clock()
        self.fps = fps or self.env.metadata["render_fps"]
        self.running = True
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode."""
        self.obs, self.info = self.env.reset(seed=seed)
        self.over = False

    def handle(self, event) -> None:
        """Apply one pygame event to the keys, the episode or the loop."""
        pg = self.pygame
        if event.type == pg.QUIT:
            self.running = False
        elif event.type in (pg.KEYDOWN, pg.KEYUP):
            down = event.type == pg.KEYDOWN
            if event.key in (pg.K_RIGHT, pg.K_d):
                self.keys.forward = down
            elif event.key in (pg.K_LEFT, pg.K_a):
                self.keys.backward = down
            elif down and event.key in (pg.K_UP, pg.K_DOWN):
                step = FINE_STEP_MNM if event.mod & pg.KMOD_SHIFT else STEP_MNM
                self.keys.adjust(step if event.key == pg.K_UP else -step)
            elif down and event.key == pg.K_c:
                self.keys.cruise = not self.keys.cruise
            elif down and event.key == pg.K_r:
                self.reset()
            elif down and event.key in (pg.K_ESCAPE, pg.K_q):
                self.running = False

    def tick(self) -> None:
        """Handle the pending events, advance one control step (unless the episode is over) and draw."""
        for event in self.pygame.event.get():
            self.handle(event)
        if not self.running:
            return
        if not self.over:
            self.obs, _, terminated, truncated, self.info = self.env.step(self.keys.action())
            if terminated or truncated:
                self.over = True
                self.episodes.append(Episode(float(self.info["x"]), int(self.info["circulations"]),
                                             float(self.info["time"])))
        self.draw()
        self.clock.tick(self.fps)

    def draw(self) -> None:
        pg, font = self.pygame, self.font
        frame = self.env.render()
        self.window.blit(pg.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), (0, 0))
        pg.draw.rect(self.window, (236, 238, 242), (0, HEIGHT, WIDTH, PANEL_HEIGHT))
        top = HEIGHT + 8
        cruise = ", cruise on" if self.keys.cruise else ""
        self.window.blit(font.render(f"torque per key {self.keys.level_mNm:.3f} mN·m{cruise}", True,
                                     PALETTE["text"]), (12, top))
        # The chosen level on a 0 … max_torque bar, with the critical torque of the paper's robot.
        bx, by, bw, bh = 12, top + 18, WIDTH - 24, 10
        pg.draw.rect(self.window, PALETTE["gauge"], (bx, by, bw, bh))
        pg.draw.rect(self.window, PALETTE["positive"], (bx, by, bw * self.keys.level_mNm / self.keys.max_mNm, bh))
        if self.show_critical and CRITICAL_TORQUE_MNM < self.keys.max_mNm:
            cx = bx + bw * CRITICAL_TORQUE_MNM / self.keys.max_mNm
            pg.draw.line(self.window, PALETTE["circulation"], (cx, by - 4), (cx, by + bh + 4), 3)
            label = font.render(f"critical torque {CRITICAL_TORQUE_MNM} mN·m", True, PALETTE["circulation"])
            self.window.blit(label, (WIDTH - 12 - label.get_width(), top))
        keys = "Right/D forward, Left/A back, C cruise, Up/Down torque (Shift: finer), R restart, Esc quit"
        self.window.blit(self.small_font.render(keys, True, PALETTE["text"]), (12, by + bh + 8))
        done = self.episodes[-3:]
        if self.over:
            text = f"episode over: {done[-1].describe()}. R: again"
        else:
            first = len(self.episodes) - len(done) + 1
            text = "  |  ".join(f"#{first + k}: {e.describe()}" for k, e in enumerate(done))
        self.window.blit(font.render(text, True, PALETTE["text"]), (12, by + bh + 26))
        pg.display.flip()

    def close(self) -> None:
        self.env.close()
        self.pygame.display.quit()


def play(env_id: str = "FluidRoll-v0", *, torque_mNm: float = 0.24, seed: int | None = None,
         fps: float | None = None, noise: bool = False, max_steps: int | None = None) -> list[Episode]:
    """Play until the window closes (or for ``max_steps`` ticks); returns the finished episodes (see `Player`)."""
    player = Player(env_id, torque_mNm, seed, fps, noise)
    try:
        ticks = 0
        while player.running and (max_steps is None or ticks < max_steps):
            player.tick()
            ticks += 1
        return player.episodes
    finally:
        player.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fluidroll_env.play",
                                description="Drive a FluidRoll robot with the keyboard (arrows, C, R, Esc).")
    p.add_argument("--env", default="FluidRoll-v0", help="registered FluidRoll env id")
    p.add_argument("--torque", type=float, default=0.24, help="torque of the drive keys at the start, mN·m")
    p.add_argument("--seed", type=int, default=None, help="seed of the first episode")
    p.add_argument("--fps", type=float, default=None, help="control steps per second (default: real time)")
    p.add_argument("--noise", action="store_true", help="start episodes with the env's start noise, not at rest")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many control steps")
    args = p.parse_args(argv)
    try:
        episodes = play(args.env, torque_mNm=args.torque, seed=args.seed, fps=args.fps, noise=args.noise,
                        max_steps=args.max_steps)
    except ValueError as exc:
        print(f"play: error: {exc}", file=sys.stderr)
        return 2
    for k, episode in enumerate(episodes, 1):
        print(f"episode {k}: {episode.describe()}")
    return 0
