"""A dataset that is the first N episodes of another (the 20-demo acting set inside the 40-demo one)."""

from __future__ import annotations

import json
from pathlib import Path

from buds.data.episodes import EpisodeWriter, read_env_meta, read_episodes


def write_first_episodes(src: Path, dst: Path, n: int) -> int:
    """Write the first ``n`` episodes of ``src`` to a new file ``dst``; returns how many were written."""
    meta = read_env_meta(src)
    episodes = read_episodes(src)[:n]
    with EpisodeWriter(dst, meta) as writer:
        for ep in episodes:
            for t in range(len(ep)):
                writer.add_step({k: v[t] for k, v in ep.obs.items()}, ep.actions[t], ep.rewards[t], bool(ep.dones[t]))
            attrs = {
                k: (json.loads(v) if isinstance(v, str) and v[:1] in "[{" else v)
                for k, v in ep.attrs.items()
                if k != "num_samples"
            }
            writer.end_episode(attrs)
    return len(episodes)
