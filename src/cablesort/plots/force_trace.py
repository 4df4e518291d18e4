"""Paper Fig. 4: both wrists' filtered force during one straightening pull, the stop as a
dashed line, and the cable's sag below it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cablesort.errors import OutputError, SpecError

__all__ = ["load_trial", "plot_force_trace"]


def load_trial(path: str | Path, seed: int, rule: str = "force_jump") -> dict[str, Any]:
    """The Table III row of scene ``seed`` and stop rule ``rule`` from a ``table3*.jsonl``.

    Raises:
        OutputError: the file cannot be read.
        SpecError: no such row, or the row has no force trace (a trial that never lifted).
    """
    p = Path(path)
    try:
        lines = p.read_text().splitlines()
    except OSError as e:
        raise OutputError(f"{p}: cannot read ({e.strerror or e})") from e
    seeds: set[int] = set()
    for line in lines:
        try:
            r = json.loads(line)
        except ValueError:
            continue
        if r.get("rule") != rule:
            continue
        seeds.add(r.get("seed"))
        if r.get("seed") == seed:
            if not r.get("trace"):
                raise SpecError(
                    "--trial", f"trial {seed} ({rule}) has no force trace: {r.get('reason')}"
                )
            return r
    near = ", ".join(str(s) for s in sorted(s for s in seeds if s is not None)[:8])
    raise SpecError("--trial", f"no {rule} trial with seed {seed} in {p} (seeds: {near} ...)")


def plot_force_trace(row: dict[str, Any], out: str | Path) -> Path:
    """Draw one trial's trace: filtered (and raw, faint) force per arm against time with the
    stop dashed and the span's peak tension for reference; the vertical sag below.

    Args:
        row: A Table III row (:func:`load_trial`).
        out: PNG path.

    Returns:
        The written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = row["trace"]
    t0 = tr["t"][0]
    t = [x - t0 for x in tr["t"]]
    stop = t[tr["hold_from"] - 1] if tr["hold_from"] > 0 else t[-1]
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(7, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    for arm, c in (("left", "tab:blue"), ("right", "tab:orange")):
        ax.plot(t, tr[f"f_{arm}"], color=c, alpha=0.25, lw=0.8)
        ax.plot(t, tr[f"f_bar_{arm}"], color=c, lw=1.6, label=f"{arm} arm, filtered")
    ax.plot(t, tr["tension"], color="0.4", lw=1.0, ls=":", label="cable tension (truth)")
    ax.axvline(stop, color="k", ls="--", lw=1.2, label=f"stop ({row.get('stop_reason')})")
    ax.set_ylabel("bias-compensated force (N)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"seed {row['seed']}, {row['rule']}: slack {row.get('slack_mm')} mm, pull "
        f"{row.get('pull_mm')} mm, straightened {row.get('straightened')}",
        fontsize=9,
    )
    ax2.plot(t, tr["sag"], color="tab:green")
    ax2.axvline(stop, color="k", ls="--", lw=1.2)
    ax2.set_ylabel("vertical sag (mm)")
    ax2.set_xlabel("time from the start of the pull (s)")
    fig.tight_layout()
    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(p, dpi=120)
    except OSError as e:
        raise OutputError(f"{p}: cannot write ({e.strerror or e})") from e
    finally:
        plt.close(fig)
    return p
