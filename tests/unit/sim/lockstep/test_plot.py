"""The episode plot: written from a real lockstep trace, and safe from several threads at once
(the demo end-to-end tests plot concurrently; pyplot's mathtext parser is not thread-safe)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.plot import plot_episode
from sim.lockstep.world import load_world

WORLD = Path(__file__).resolve().parents[4] / "configs" / "worlds" / "default.yaml"


def test_episode_plots_from_four_threads_at_once(tmp_path: Path) -> None:
    world = load_world(WORLD)
    result = run_episode(EpisodeSpec(world=world, keep_trace=True, max_time_s=4.0))
    outs = [tmp_path / f"p{n}.png" for n in range(4)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        list(pool.map(lambda out: plot_episode(world, result.trace, result.metrics, out,
                                               out.stem), outs))
    for out in outs:
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert out.stat().st_size > 10_000
