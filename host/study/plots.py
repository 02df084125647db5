"""The study's figures: time vs resolution per dataset, speedup over one compute unit, load imbalance."""

from __future__ import annotations

import pathlib

import numpy as np

from .tables import TARGET, _datasets, _ds_label, _find, speedups


def _size_axis(ax, sizes) -> None:
    ax.set_xscale("log", base=2)
    ax.set_xticks(sizes, [str(s) for s in sizes])
    ax.minorticks_off()


def write_plots(out: pathlib.Path, doc: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = [r for r in doc["records"] if r["units"] == "all"]
    labels = []
    for r in recs:
        if r["label"] not in labels:
            labels.append(r["label"])
    for d in _datasets(doc):
        fig, ax = plt.subplots(figsize=(5, 3.6), dpi=90)
        for lab in labels:
            rs = sorted((r for r in recs if r["dataset"] == d and r["label"] == lab), key=lambda r: r["size"])
            if not rs:
                continue
            x = [r["size"] for r in rs]
            y = np.array([r["traverse_median_s"] for r in rs])
            err = [y - [r["traverse_min_s"] for r in rs], [r["traverse_max_s"] for r in rs] - y]
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, label=lab,
                        ls="--" if lab.endswith("+hash") else "-")
        _size_axis(ax, sorted({r["size"] for r in recs if r["dataset"] == d}))
        ax.set_yscale("log")
        ax.set_xlabel("image size (pixels per side)")
        ax.set_ylabel("traversal median (s)")
        ax.set_title(f"{_ds_label(doc, d)}: time vs resolution", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(out / f"time_{d}.png")
        plt.close(fig)

    sp = speedups(doc)
    if sp:
        fig, ax = plt.subplots(figsize=(5, 3.6), dpi=90)
        for d in _datasets(doc):
            xs = sorted((x for x in sp if x["dataset"] == d), key=lambda x: x["size"])
            if xs:
                ax.plot([x["size"] for x in xs], [x["speedup"] for x in xs], marker="o", label=_ds_label(doc, d))
        cu = max(x["units"] for x in sp)
        ax.axhline(cu, color="grey", ls=":", label=f"{cu} CUs (ideal)")
        _size_axis(ax, sorted({x["size"] for x in sp}))
        ax.set_ylim(bottom=0)
        ax.set_xlabel("image size (pixels per side)")
        ax.set_ylabel("speedup over 1 CU")
        ax.set_title("best configuration vs its own 1-CU run", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "speedup.png")
        plt.close(fig)

    # Load imbalance: work per work unit / its mean for face, pixlist, tile (no cache), at one size per dataset.
    dss = _datasets(doc)
    fig, axes = plt.subplots(1, len(dss), figsize=(3.4 * len(dss), 3.2), dpi=90, squeeze=False)
    for ax, d in zip(axes[0], dss):
        sizes = sorted({r["size"] for r in recs if r["dataset"] == d})
        size = min(sizes, key=lambda s: abs(s - TARGET["size"]))
        for lab in ("face", "pixlist", "tile"):
            r = _find(recs, d, size, lab)
            h = r and r.get("work_histogram")
            if not h:
                continue
            edges, counts = np.array(h["edges_over_mean"]), np.array(h["counts"], float)
            frac = counts / max(counts.sum(), 1)
            lo = np.r_[1e-3 / 1.5, edges[1:-1]]  # idle units drawn just left of the first edge
            ax.stairs(frac, np.r_[lo, edges[-1]], label=f"{lab}: {r['work_unit'].split(' (')[0]}s, max/mean "
                      f"{r['imbalance']:.1f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("cell steps per work unit / mean")
        ax.set_title(f"{_ds_label(doc, d)} {size}²", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    axes[0][0].set_ylabel("fraction of work units")
    fig.tight_layout()
    fig.savefig(out / "imbalance.png")
    plt.close(fig)
