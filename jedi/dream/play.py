"""`jedi dream --interactive`: play in the world model (DIAMOND's `play`): the keys choose each step's action, the
world model answers with the next frame (decoded by the probe for a latent plugin), R with reward and termination."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from jedi.dream.contexts import Contexts
from jedi.dream.probe import Probe, frames_to_uint8

KEY_PARTS = {"up": "UP", "down": "DOWN", "left": "LEFT", "right": "RIGHT", "space": "FIRE"}


def action_for(held: set[str], meanings: list[str]) -> int:
    """The action whose ALE name is the held keys' (`UP` `RIGHT` `FIRE` -> `UPRIGHTFIRE`); NOOP (0) if none is."""
    parts = [KEY_PARTS[k] for k in ("up", "down", "right", "left", "space") if k in held]
    name = "".join(parts) or "NOOP"
    return meanings.index(name) if name in meanings else 0


@dataclass
class WorldModelGame:
    """One imagined episode from a real context, stepped one action at a time."""

    world_model: Any
    probe: Probe
    contexts: Contexts  # one context (K = 1)
    generator: torch.Generator

    def __post_init__(self) -> None:
        self.reset()

    @torch.no_grad()
    def reset(self) -> np.ndarray:
        """Back to the context; returns its last real frame (H, W, 3) uint8."""
        reward_end = self.world_model.reward_end
        self.states = self.world_model.encode(self.contexts.obs)  # (1, n, *S)
        self.history = self.contexts.action  # (1, n - 1)
        nxt = self.states[:, 1:] if reward_end.pair else None
        _, _, self.r_state = reward_end(self.states[:, :-1], self.history, nxt)
        self.steps = 0
        return self.contexts.obs[0, -1].permute(1, 2, 0).numpy()

    @torch.no_grad()
    def step(self, action: int) -> tuple[np.ndarray, float, float]:
        """Take `action`: the imagined frame (H, W, 3) uint8, R's expected reward and termination probability."""
        n = self.world_model.dynamics.num_conditioning
        acts = torch.cat([self.history, torch.tensor([[action]])], dim=1)[:, -n:]  # (1, n)
        z_next, reward_logits, end_logits, self.r_state = self.world_model.step(self.states, acts, self.r_state,
                                                                                self.generator)  # (1, *S)
        p = reward_logits[0].softmax(-1)  # (3,)
        self.states = torch.cat([self.states, z_next[:, None]], dim=1)[:, -n:]
        self.history = acts[:, 1:]
        self.steps += 1
        frame = frames_to_uint8(self.probe(z_next))[0].numpy()  # (H, W, 3)
        return frame, float(p[2] - p[0]), float(end_logits[0].softmax(-1)[1])


def play(game: WorldModelGame, meanings: list[str], scale: int = 8, fps: int = 5,
         events: Callable[[], Iterable[Any]] | None = None, max_steps: int | None = None) -> list[int]:
    """Open a pygame window and play until Escape or the window closes (or `max_steps`); returns the actions taken.

    Arrow keys and space (FIRE) held at a tick choose that tick's action; R to restart from the context. `events`
    replaces `pygame.event.get` (a scripted key sequence in tests, under SDL's dummy video driver).
    """
    import pygame

    pygame.init()
    try:
        frame = game.reset()
        size = (frame.shape[1] * scale, frame.shape[0] * scale + 24)
        screen = pygame.display.set_mode(size)
        pygame.display.set_caption("jedi dream: arrows/space act, R restarts, Esc quits")
        font = pygame.font.Font(None, 20)
        clock = pygame.time.Clock()
        names = {pygame.K_UP: "up", pygame.K_DOWN: "down", pygame.K_LEFT: "left", pygame.K_RIGHT: "right",
                 pygame.K_SPACE: "space"}
        held: set[str] = set()
        taken: list[int] = []
        caption = "context"
        get = events or pygame.event.get
        while max_steps is None or len(taken) < max_steps:
            for event in get():
                if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                    return taken
                if event.type == pygame.KEYDOWN and event.key == pygame.K_r:
                    frame, caption = game.reset(), "context"
                elif event.type == pygame.KEYDOWN and event.key in names:
                    held.add(names[event.key])
                elif event.type == pygame.KEYUP and event.key in names:
                    held.discard(names[event.key])
            action = action_for(held, meanings)
            frame, reward, end = game.step(action)
            taken.append(action)
            caption = f"step {game.steps} {meanings[action]} r={reward:+.2f} end={end:.2f}"
            big = frame.repeat(scale, axis=0).repeat(scale, axis=1)  # (sH, sW, 3)
            screen.fill((20, 20, 20))
            screen.blit(pygame.surfarray.make_surface(big.swapaxes(0, 1)), (0, 0))
            screen.blit(font.render(caption, True, (230, 230, 230)), (4, big.shape[0] + 4))
            pygame.display.flip()
            clock.tick(fps)
        return taken
    finally:
        pygame.quit()
