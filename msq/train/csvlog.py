"""A run's metrics.csv (one row per logged step) and curves.png (losses and lr over steps)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from msq_hsi.atomic import atomic_path, write_atomic


def start_csv(path: Path, header: list[str], step: int) -> None:
    """A fresh CSV at step 0; on resume the rows a crashed run logged past its checkpoint go."""
    line = ",".join(header)
    rows = path.read_text().splitlines() if step > 0 and path.is_file() else []
    if rows and rows[0] != line:  # another trainer version's columns: keep them aside
        path.rename(path.with_suffix(".csv.old"))
        rows = []
    kept = [r for r in rows[1:] if r.split(",", 1)[0].isdigit() and int(r.split(",", 1)[0])
            <= step]
    write_atomic(path, "\n".join([line, *kept]) + "\n")


def plot_curves(csv_path: Path, png_path: Path, losses: Sequence[str],
                ylabel: str = "loss", log: bool = True) -> None:
    """Left: the `losses` columns of the metrics CSV over steps (val_* as markers); right: lr."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [line.split(",") for line in csv_path.read_text().splitlines()]
    head, rows = rows[0], rows[1:]
    col = {h: i for i, h in enumerate(head)}
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for name in losses:
        pts = [(int(r[col["step"]]), float(r[col[name]])) for r in rows if r[col[name]]]
        if pts:
            ax[0].plot(*zip(*pts, strict=True), label=name, marker="o" if "val" in name else "")
    ax[0].set(xlabel="step", ylabel=ylabel, yscale="log" if log else "linear")
    ax[0].legend()
    pts = [(int(r[col["step"]]), float(r[col["lr"]])) for r in rows]
    ax[1].plot(*zip(*pts, strict=True))
    ax[1].set(xlabel="step", ylabel="lr")
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
