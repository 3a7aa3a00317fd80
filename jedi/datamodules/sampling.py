"""Segment sampling from the replay, as DIAMOND does it: recency-weighted episodes, padded and masked segments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jedi.datamodules.replay import STEP_FIELDS, EpisodeReplay

DIAMOND_RECENCY = (0.1, 0.1, 0.1, 0.7)


@dataclass(frozen=True)
class Segments:
    """A batch of segments of length L; positions outside their episode are zero and masked out."""

    obs: np.ndarray  # (B, L, H, W, C) uint8
    action: np.ndarray  # (B, L) int64, the action taken at obs[:, t]
    reward: np.ndarray  # (B, L) float32, raw reward of that step
    terminated: np.ndarray  # (B, L) bool
    truncated: np.ndarray  # (B, L) bool
    mask_obs: np.ndarray  # (B, L) bool, obs[:, t] is a real observation (the final one included)
    mask_step: np.ndarray  # (B, L) bool, a step was taken from obs[:, t] (action/reward/ends are real)


def episode_weights(lengths: np.ndarray, recency: tuple[float, ...] | None = DIAMOND_RECENCY) -> np.ndarray:
    """Sampling probability of each episode, (n_episodes,).

    With at least len(recency) episodes, the episodes are split into len(recency) chronological groups (the
    last one takes the remainder) and each group's weight is shared equally by its episodes; before that, or
    with recency None, episodes are weighted by length (every step equally likely). Empty episodes get 0.
    """
    n = len(lengths)
    if recency is None or n < len(recency):
        p = lengths.astype(float)
    else:
        k = len(recency)
        sizes = np.full(k, n // k)
        sizes[-1] += n % k
        p = np.repeat(np.asarray(recency, dtype=float) / sizes, sizes)
    p = np.where(lengths > 0, p, 0.0)
    total = p.sum()
    if total <= 0:
        raise ValueError("the replay holds no step to sample")
    return p / total


def sample_segments(
    replay: EpisodeReplay,
    rng: np.random.Generator,
    batch_size: int,
    length: int,
    *,
    beyond_end: bool = False,
    recency: tuple[float, ...] | None = DIAMOND_RECENCY,
    reward_fraction: float = 0.0,
) -> Segments:
    """A batch of segments, each containing a uniformly drawn step of a recency-weighted episode.

    With `reward_fraction` > 0, that share of the batch (rounded) is drawn instead among the steps with a non-zero
    reward, uniformly, each segment ending at its step's outcome frame (`rewarded_segments`); the rest as above.

    The segment's position around that step is uniform; with `beyond_end` it may run past the episode's
    last step (padding after the end, the final observation included where the episode has one), else it ends
    at the observation of the episode's last step at the latest, so every frame is one a step was taken from
    (padding only before the start): DIAMOND's `BatchSampler` with and without `can_sample_beyond_end`, whose
    episodes hold the observations of their steps and keep the final one aside.
    """
    rewarded = int(round(reward_fraction * batch_size))
    episodes, start = draw_segments(replay.lengths, rng, batch_size - rewarded, length, beyond_end=beyond_end,
                                    recency=recency)
    if rewarded:
        around = rewarded_segments(replay, rng, rewarded, length, beyond_end=beyond_end)
        if around is not None:
            episodes, start = np.concatenate([episodes, around[0]]), np.concatenate([start, around[1]])
        else:  # no rewarded step yet: the whole batch as usual
            more = draw_segments(replay.lengths, rng, rewarded, length, beyond_end=beyond_end, recency=recency)
            episodes, start = np.concatenate([episodes, more[0]]), np.concatenate([start, more[1]])
    return gather_segments(replay, episodes, start, length)


def rewarded_segments(replay: EpisodeReplay, rng: np.random.Generator, count: int, length: int, *,
                      beyond_end: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
    """`count` segments at uniformly drawn steps with a non-zero reward, each ending at its step's outcome frame
    (the step is the segment's last): episode ids (count,) and first observation indices (count,); None where
    no step qualifies. Without `beyond_end` a reward on an episode's last step does not qualify (its outcome is
    the final observation, which such segments never hold)."""
    lengths, step_starts = replay.lengths, replay.step_starts  # (E,), (E,)
    rewards = replay.steps["reward"].read(np.arange(replay.n_steps))  # (N,)
    steps = np.flatnonzero(rewards != 0)  # (K,) global step indices
    episodes = np.searchsorted(step_starts, steps, side="right") - 1  # (K,)
    t = steps - step_starts[episodes]  # (K,) step within its episode
    if not beyond_end:
        keep = t + 1 <= lengths[episodes] - 1
        episodes, t = episodes[keep], t[keep]
    if len(t) == 0:
        return None
    pick = rng.integers(0, len(t), size=count)  # (count,)
    return episodes[pick], t[pick] + 2 - length  # the outcome frame t + 1 at position length - 1


def draw_segments(lengths: np.ndarray, rng: np.random.Generator, batch_size: int, length: int, *, beyond_end: bool = False,
                  recency: tuple[float, ...] | None = DIAMOND_RECENCY) -> tuple[np.ndarray, np.ndarray]:
    """Where `sample_segments` takes its segments: episode ids (B,) and first observation indices (B,)."""
    episodes = rng.choice(len(lengths), size=batch_size, p=episode_weights(lengths, recency))  # (B,)
    ep_len = lengths[episodes]  # (B,)
    t = (rng.random(batch_size) * ep_len).astype(np.int64)  # (B,) a step of each episode
    offset = rng.integers(0, length, size=batch_size)  # (B,)
    if beyond_end:
        return episodes, t - offset
    return episodes, np.minimum(ep_len, t + 1 + offset) - length  # the last frame is at most obs index ep_len - 1


def gather_segments(replay: EpisodeReplay, episodes: np.ndarray, start: np.ndarray, length: int) -> Segments:
    """Segments of episodes[i] over observation indices [start[i], start[i] + length), padded and masked."""
    ep_len = replay.lengths[episodes][:, None]  # (B, 1)
    idx = start[:, None] + np.arange(length)  # (B, L) observation index within the episode
    mask_obs = (idx >= 0) & (idx <= ep_len)  # (B, L)
    mask_step = (idx >= 0) & (idx < ep_len)  # (B, L)
    frame = replay.frame_starts[episodes][:, None] + np.clip(idx, 0, ep_len)  # (B, L)
    step = replay.step_starts[episodes][:, None] + np.clip(idx, 0, np.maximum(ep_len - 1, 0))  # (B, L)
    obs = replay.frames.read(frame)  # (B, L, H, W, C)
    obs[~mask_obs] = 0
    fields = {}
    for name in STEP_FIELDS:
        values = replay.steps[name].read(step)  # (B, L)
        values[~mask_step] = 0
        fields[name] = values
    return Segments(obs=obs, mask_obs=mask_obs, mask_step=mask_step, **fields)
