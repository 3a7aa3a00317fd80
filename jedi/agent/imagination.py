"""Imagination as DIAMOND runs it: B imagined episodes side by side that persist across actor-critic updates.

DIAMOND's `WorldModelEnv` and `env_loop`: each row of the stream is an imagined episode started from a real
replay segment. Every step the policy samples a_t, D samples the next state, R samples the reward class and the
termination; an episode ends when R says so or after `horizon` steps (a truncation), and that row restarts at
once from a new real segment, with the actor-critic's and R's recurrent states burnt in on it. An update takes
the next `steps` steps of the stream (DIAMOND's `backup_every`): every step counts, and the rows and recurrent
states carry on into the next update (gradients are cut between updates).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch.distributions import Categorical

from jedi.agent.world_model import WorldModel
from jedi.models.actor_critic_net import ActorCriticNet, CellState

Starts = Callable[[int], dict[str, Any]]  # n -> n real segments: obs (n, L, 3, H, W) uint8, action (n, L), mask_obs (n, L)


@dataclass
class Imagined:
    """`steps` imagined steps of the B rows of the stream."""

    logits: torch.Tensor  # (B, T, A) policy logits, with gradient
    actions: torch.Tensor  # (B, T) sampled actions
    values: torch.Tensor  # (B, T) V(s_t), with gradient
    next_values: torch.Tensor  # (B, T) V(s_{t+1}) before any restart of the row, detached: the bootstrap
    reward: torch.Tensor  # (B, T) sampled rewards in {-1, 0, 1}, or R's expected reward in [-1, 1]
    terminated: torch.Tensor  # (B, T) sampled terminations, 0/1
    truncated: torch.Tensor  # (B, T) the episode reached `horizon` steps, 0/1
    step: torch.Tensor  # (B, T) the step's place 1, 2, ..., horizon in its imagined episode
    anchor_logits: torch.Tensor | None = None  # (B, T, A) the anchor policy's logits at the same states, detached
    anchor_next_values: torch.Tensor | None = None  # (B, T) the anchor's V(s_{t+1}), like next_values


def imagined_reward(reward_logits: torch.Tensor, expected: bool) -> torch.Tensor:
    """The reward of one imagined step from R's logits (B, 3) over {-1, 0, +1}: a sampled class (DIAMOND's), or
    with `expected` its mean P(+1) - P(-1), the same in expectation without the sampling noise: (B,)."""
    if expected:
        p = reward_logits.softmax(-1)  # (B, 3)
        return p[:, 2] - p[:, 0]
    return Categorical(logits=reward_logits).sample().float() - 1


def cycling_starts(batch: dict[str, Any]) -> Starts:
    """Starts handed out from the rows of one batch in order, round and round (tests and benchmarks)."""
    position = 0

    def starts(n: int) -> dict[str, Any]:
        nonlocal position
        size = batch["action"].shape[0]
        rows = torch.arange(position, position + n) % size
        position = (position + n) % size
        return {key: batch[key][rows] for key in ("obs", "action", "mask_obs")}

    return starts


def burn_in(net: ActorCriticNet, z: torch.Tensor, hx: CellState, rows: torch.Tensor) -> CellState:
    """The recurrent state hx (B, lstm) with `rows` (B,) bool replaced by `net`'s state burnt in from zero on the
    restarted rows' segments z (n, L, *S), all but the last frame (with gradient unless called under no_grad)."""
    burn = net.initial_state(z.shape[0], z.device)
    for t in range(z.shape[1] - 1):
        _, _, burn = net(z[:, t], burn)
    keep = (~rows).float()[:, None]  # (B, 1)
    return tuple((h * keep).index_put((rows,), new) for h, new in zip(hx, burn, strict=True))


def following_values(values: torch.Tensor, final: torch.Tensor, last: torch.Tensor, ended: torch.Tensor) -> torch.Tensor:
    """V(s_t+1) per step (B, T), the bootstrap: the final state's value `final` (B, T) where the row's episode
    `ended` (B, T) there, else the row's next value in `values` (B, T), `last` (B,) after the last step."""
    following = torch.cat([values[:, 1:], last[:, None]], dim=1)  # (B, T) V of the next row state
    return torch.where(ended, final, following)


class Beside:
    """A network run beside the policy on the same imagined states, without gradient (the anchor): its recurrent
    state follows the rows' restarts as the policy's does, and it records its logits and values per step."""

    def __init__(self, net: ActorCriticNet, hx: CellState) -> None:
        self.net, self.hx = net, hx
        self.logits: list[torch.Tensor] = []
        self.values: list[torch.Tensor] = []
        self.final: list[torch.Tensor] = []

    @torch.no_grad()
    def see(self, z_t: torch.Tensor) -> None:
        """One step at the rows' current states z_t (B, *S)."""
        logits, value, self.hx = self.net(z_t, self.hx)  # (B, A), (B,)
        self.logits.append(logits)
        self.values.append(value)

    @torch.no_grad()
    def end(self, z_next: torch.Tensor, dead: torch.Tensor, z_new: torch.Tensor | None) -> None:
        """The net's V of the final states z_next (B, *S) of the `dead` (B,) rows, and its state burnt in on their
        new segments z_new (n, L, *S) (None when no row ended)."""
        final = torch.zeros_like(self.values[-1])  # (B,)
        if z_new is not None:
            _, final[dead], _ = self.net(z_next[dead], (self.hx[0][dead], self.hx[1][dead]))
            self.hx = burn_in(self.net, z_new, self.hx, dead)
        self.final.append(final)

    @torch.no_grad()
    def finish(self, z_last: torch.Tensor, ended: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The recorded logits (B, T, A) and the bootstraps V(s_t+1) (B, T), given the rows' last states z_last
        (B, *S) and where their episodes `ended` (B, T)."""
        _, last, _ = self.net(z_last, self.hx)  # (B,)
        values, final = torch.stack(self.values, dim=1), torch.stack(self.final, dim=1)  # (B, T), (B, T)
        return torch.stack(self.logits, dim=1), following_values(values, final, last, ended)


class ImaginationStream:
    """The persistent imagined batch: histories of `num_conditioning` states and actions, LSTM states, episode lengths."""

    def __init__(self, batch_size: int, horizon: int, expected_reward: bool = False) -> None:
        if horizon < 1:
            raise ValueError(f"the imagination horizon must be >= 1, got {horizon}")
        self.batch_size = batch_size
        self.horizon = horizon
        self.expected_reward = expected_reward  # True: R's P(+1) - P(-1) instead of a sampled class
        self.state: dict[str, Any] | None = None  # None until the first rollout starts the rows

    def _begin(self, world_model: WorldModel, starts: Starts, n: int) -> tuple[torch.Tensor, torch.Tensor, Any]:
        """n new rows: their state and action histories (n, k, *S), (n, k) and R's state burnt in on them."""
        segments = starts(n)
        dynamics, reward_end = world_model.dynamics, world_model.reward_end
        k = dynamics.num_conditioning
        actions = segments["action"]  # (n, L)
        if actions.shape[1] < k:
            raise ValueError(f"imagination starts need at least {k} frames (num_conditioning), got {actions.shape[1]}")
        with torch.no_grad():
            z = world_model.encode(segments["obs"], segments["mask_obs"])  # (n, L, *S)
            nxt = z[:, 1:] if reward_end.pair else None
            _, _, r_state = reward_end(z[:, :-1], actions[:, :-1], nxt)  # R burnt in on the L - 1 first steps
        return z, actions, r_state

    def _start(self, world_model: WorldModel, actor_critic: ActorCriticNet, starts: Starts) -> None:
        """Fill every row; the actor-critic starts from a zero state (DIAMOND's first reset has no burn-in)."""
        z, actions, r_state = self._begin(world_model, starts, self.batch_size)
        k = world_model.dynamics.num_conditioning
        self.state = {"z": z[:, -k:], "a": actions[:, -k:].clone(), "ac": actor_critic.initial_state(self.batch_size, z.device),
                      "r": r_state, "length": torch.zeros(self.batch_size, dtype=torch.long, device=z.device)}

    def _restart(self, rows: torch.Tensor, world_model: WorldModel, starts: Starts) -> torch.Tensor:
        """Start new episodes in `rows` (B,) bool; returns their segments' latents (n, L, *S) for the burn-in."""
        s = self.state
        z, actions, r_state = self._begin(world_model, starts, int(rows.sum()))
        k = world_model.dynamics.num_conditioning
        s["z"][rows], s["a"][rows], s["length"][rows] = z[:, -k:], actions[:, -k:], 0
        for old, new in zip(s["r"], r_state, strict=True):
            old[:, rows] = new  # (1, B, lstm) R's state, no gradient
        return z

    def rollout(self, world_model: WorldModel, actor_critic: ActorCriticNet, starts: Starts, steps: int,
                anchor: ActorCriticNet | None = None) -> Imagined:
        """The next `steps` steps of every row, the world model frozen (no gradient); gradients reach the actor-critic.
        With `anchor`, that network runs beside the actor-critic on the same states (its own recurrent state, kept
        in the stream): its logits and its values' bootstraps come back as `anchor_logits`, `anchor_next_values`."""
        if self.state is None:
            self._start(world_model, actor_critic, starts)
        s = self.state = self._on(next(actor_critic.parameters()).device)
        hx = tuple(h.detach() for h in s["ac"])
        if anchor is not None and "anchor" not in s:  # a stream begun without the anchor: it starts from pi's state
            s["anchor"] = tuple(h.clone() for h in hx)
        beside = None if anchor is None else Beside(anchor, s["anchor"])
        out: dict[str, list[torch.Tensor]] = {k: [] for k in ("logits", "actions", "values", "final", "reward",
                                                              "terminated", "truncated", "step")}
        for _ in range(steps):
            z_t = s["z"][:, -1]  # (B, *S)
            logits, value, hx = actor_critic(z_t, hx)  # (B, A), (B,)
            if beside is not None:
                beside.see(z_t)
            a_t = Categorical(logits=logits.detach()).sample()  # (B,)
            s["a"][:, -1] = a_t  # the action at z_t is the policy's
            with torch.no_grad():
                z_next, rew_logits, end_logits, s["r"] = world_model.step(s["z"], s["a"], s["r"])  # (B, *S)
                reward = imagined_reward(rew_logits, self.expected_reward)  # (B,)
                end = Categorical(logits=end_logits).sample()  # (B,)
            s["length"] += 1
            step = s["length"].clone()  # (B,) before a restart sets it to 0
            truncated = step >= self.horizon  # (B,)
            s["z"] = torch.cat([s["z"][:, 1:], z_next[:, None]], dim=1)  # (B, k, *S)
            s["a"] = torch.cat([s["a"][:, 1:], s["a"][:, :1]], dim=1)  # (B, k), the last slot is set next step
            dead = end.bool() | truncated  # (B,)
            final = torch.zeros_like(value)  # (B,) V of the final state, for rows that end here
            z_new = None
            if dead.any():
                with torch.no_grad():
                    _, final[dead], _ = actor_critic(z_next[dead], (hx[0][dead], hx[1][dead]))
                z_new = self._restart(dead, world_model, starts)  # (n, L, *S)
                hx = burn_in(actor_critic, z_new, hx, dead)
            if beside is not None:
                beside.end(z_next, dead, z_new)
            for key, v in zip(out, (logits, a_t, value, final, reward, end.float(), truncated.float(), step), strict=True):
                out[key].append(v)
        with torch.no_grad():
            _, last, _ = actor_critic(s["z"][:, -1], hx)  # (B,) V after the last step, recurrent state unchanged
        s["ac"] = tuple(h.detach() for h in hx)
        traj = {k: torch.stack(v, dim=1) for k, v in out.items()}
        ended = (traj["terminated"] + traj["truncated"]).clamp(max=1).bool()  # (B, T)
        traj["next_values"] = following_values(traj["values"].detach(), traj.pop("final"), last, ended)
        if beside is not None:
            traj["anchor_logits"], traj["anchor_next_values"] = beside.finish(s["z"][:, -1], ended)
            s["anchor"] = beside.hx
        return Imagined(**traj)

    def state_dict(self) -> dict[str, Any]:
        """A copy of the rows' histories, recurrent states and episode lengths (None before the first rollout)."""
        if self.state is None:
            return {"state": None}
        return {"state": {key: [h.clone() for h in value] if isinstance(value, tuple) else value.clone()
                          for key, value in self.state.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a copy of `state_dict()` (its tensors go to the models' device at the next rollout)."""
        saved = state["state"]
        self.state = None if saved is None else {
            key: tuple(h.clone() for h in value) if isinstance(value, list) else value.clone() for key, value in saved.items()}

    def _on(self, device: torch.device) -> dict[str, Any]:
        """The stream's state with every tensor on `device`."""
        return {key: tuple(h.to(device) for h in value) if isinstance(value, tuple) else value.to(device)
                for key, value in self.state.items()}
