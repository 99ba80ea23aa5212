"""Reward curves of several runs on one figure (the paper's Figure 6, right)."""

from __future__ import annotations

from pathlib import Path

from compassnav.train.metrics import read_metrics


def plot_runs(runs: list[Path], out: Path, key: str = "reward", smooth: int = 1) -> Path:
    """Plot ``key`` against ``step`` for each run directory (its ``metrics.jsonl``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not runs:
        raise ValueError("give at least one run directory")
    fig, ax = plt.subplots(figsize=(6, 4))
    for run in runs:
        rows = [r for r in read_metrics(Path(run)) if r.get(key) is not None]
        if not rows:
            raise ValueError(f"{str(run)!r} logged no {key!r} (an SFT run? try --key loss)")
        steps = [r["step"] for r in rows]
        values = [float(r[key]) for r in rows]
        if smooth > 1:
            values = [sum(values[max(0, i - smooth + 1): i + 1]) / len(values[max(0, i - smooth + 1): i + 1])
                      for i in range(len(values))]
        ax.plot(steps, values, label=Path(run).name)
    ax.set_xlabel("step")
    ax.set_ylabel(key)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
