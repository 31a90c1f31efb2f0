"""Draws paper 000's Figs. 3-5 for the planar methods from the raw errors that
bench/bench_planar.py wrote ($SUBSFM_BENCH_OUT/planar.json): mean errors (outliers removed,
the paper's rule) against noise at tau 0.1-0.2 (Fig. 3) and 0.2-0.3 (Fig. 4), and against tau
at 1 px (Fig. 5). Writes bench/figures/planar_fig3.png, planar_fig4.png, planar_fig5.png
(from a run of 1000 trials per cell; fewer trials draw into $SUBSFM_BENCH_OUT instead).

    python bench/plot_planar.py [planar.json]"""
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import common  # noqa: E402
from bench_planar import MEASURES, key, summarise  # noqa: E402

STYLE = {"linear motion": ("tab:gray", "v-"), "intersection": ("tab:orange", "s-"),
         "multiple b": ("tab:green", "^-"), "hybrid": ("tab:blue", "o-"),
         "hybrid default": ("tab:purple", "o--"), "optimal": ("black", "x:")}


def curves(results, names, cells):
    out = {}
    for name in names:
        ys = []
        for c in cells:
            cell = results[c]
            ys.append(summarise(cell[name]["errors"])[1] if name in cell else [float("nan")] * 4)
        out[name] = ys
    return out


def figure(path, title, xs, xlabel, data):
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    for k, (ax, meas) in enumerate(zip(axes.ravel(), MEASURES)):
        for name, ys in data.items():
            color, fmt = STYLE.get(name, ("tab:red", "-"))
            ax.plot(xs, [y[k] for y in ys], fmt, color=color, label=name, markersize=4)
        ax.set_title("%s error" % meas)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("degrees")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main():
    src = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else common.out_dir() / "planar.json"
    d = json.loads(src.read_text())
    res = d["results"]
    names = d["methods"] + ["optimal"]
    # the committed figures come from a full run only; quick runs draw into the output folder
    figs = pathlib.Path(__file__).resolve().parent / "figures" if d["trials"] >= 1000 else common.out_dir()
    figs.mkdir(exist_ok=True)
    noises = d["noises"]
    for fig, tau in (("fig3", tuple(d["taus"][0])), ("fig4", tuple(d["taus"][1]))):
        data = curves(res, names, [key(tau, n) for n in noises])
        figure(figs / ("planar_%s.png" % fig),
               "Paper 000 %s: error vs noise, tau %.1f-%.1f (%d trials)" % (
                   "Fig. 3" if fig == "fig3" else "Fig. 4", tau[0], tau[1], d["trials"]),
               noises, "noise (pixels)", data)
    taus = [tuple(t) for t in d["taus_fig5"]]
    data = curves(res, names, [key(t, 1.0) for t in taus])
    figure(figs / "planar_fig5.png", "Paper 000 Fig. 5: error vs tau, 1 px (%d trials)" % d["trials"],
           [0.5 * (a + b) for a, b in taus], "tau = T_max / Z_min (bin centre)", data)
    print("wrote %s/planar_fig3.png, planar_fig4.png, planar_fig5.png" % figs)


if __name__ == "__main__":
    main()
