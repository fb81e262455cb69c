"""Plot a ``homing bench --json`` result: arrival rate and median time per controller
against camera noise (issue 6, part 4).

Run: ``.venv/bin/python bench/plot_noise.py bench/results/standard.json bench/results/noise.png``;
with a rerun of some conditions, list its JSON after: its rows replace the same rows.
Solid lines: no dropout; dashed: the bench's largest dropout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot(result: dict[str, Any], out: Path) -> None:
    """Two panels (arrival rate, median time to arrival) against noise, a line per controller
    and dropout."""
    rows = result["rows"]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    dropouts = sorted({r["dropout"] for r in rows})
    shown = [dropouts[0], dropouts[-1]] if len(dropouts) > 1 else dropouts
    fig, (ax_rate, ax_time) = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, name in enumerate(controllers):
        for dropout, style in zip(shown, ("-", "--"), strict=False):
            sel = sorted((r for r in rows if r["controller"] == name and r["dropout"] == dropout),
                         key=lambda r: r["noise_deg"])
            noise = [r["noise_deg"] for r in sel]
            label = f"{name}" if dropout == shown[0] else None
            colour = colours[n % len(colours)]
            ax_rate.plot(noise, [100 * r["arrival_rate"] for r in sel], style, marker="o",
                         color=colour, label=label)
            ax_time.plot(noise, [r["median_time_s"] if r["median_time_s"] is not None else
                                 float("nan") for r in sel], style, marker="o", color=colour)
    ax_rate.set(xlabel="camera noise, deg (1 sigma per axis)", ylabel="arrival rate, %",
                title="arrived (truth within radius, 1 s at rest)")
    ax_time.set(xlabel="camera noise, deg (1 sigma per axis)",
                ylabel="median time to arrival, s", title="median time of the arrived episodes")
    for ax in (ax_rate, ax_time):
        ax.grid(alpha=0.3)
    ax_rate.legend(fontsize=8, loc="lower left")
    if len(shown) > 1:
        ax_time.text(0.02, 0.97, f"solid: dropout {shown[0]:g}, dashed: dropout {shown[1]:g}",
                     transform=ax_time.transAxes, va="top", fontsize=8)
    fig.suptitle(f"{result['bench']}: {result['episodes']} episodes", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def merge(results: list[dict[str, Any]]) -> dict[str, Any]:
    """One result from several: a row (controller, noise, dropout) of a later file replaces the
    same row of an earlier one (a rerun of some conditions over a full bench)."""
    if len(results) == 1:
        return results[0]
    rows: dict[tuple[Any, ...], dict[str, Any]] = {}
    for result in results:
        for r in result["rows"]:
            rows[(r["controller"], r["noise_deg"], r["dropout"])] = r
    return {"bench": " + ".join(str(r["bench"]) for r in results),
            "episodes": sum(int(r["episodes"]) for r in rows.values()), "rows": list(rows.values())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("json", type=Path, nargs="+",
                        help="homing bench --json output; rows of later files replace earlier ones")
    parser.add_argument("png", type=Path, help="plot to write")
    args = parser.parse_args()
    plot(merge([json.loads(p.read_text(encoding="utf-8")) for p in args.json]), args.png)
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
