"""The comparison's figure: the energy each alternative spends on the edge, compute and radio."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402


def fig_compare(scenarios: list[dict], path: Path) -> Path:
    """Per scenario, the edge's compute energy (top) and radio energy (bottom) of the
    conventional edge, the spiking edge (compute: spikes only and Loihi op level) and the cloud
    alone with its link up (no compute on the edge), on log scales; an ``x`` marks an
    alternative that does not hold the plant.

    Parameters
    ----------
    scenarios : list of dict
        The ``scenarios`` of :func:`neuroedge.studies.compare.compare`.
    path : Path
        PNG to write.

    Returns
    -------
    Path
    """
    labels = [sc["scenario"] for sc in scenarios]
    series = [("conventional edge", "tab:blue"), ("spiking edge, spikes only", "tab:orange"),
              ("spiking edge, Loihi ops", "tab:red"), ("cloud alone", "tab:gray")]
    fig, (top, bot) = plt.subplots(2, 1, figsize=(max(6.0, 1.3 * len(labels) + 2), 5.6),
                                   sharex=True)
    width, x = 0.2, np.arange(len(labels))
    for j, (name, color) in enumerate(series):
        comp, radio, bad = [], [], []
        for sc in scenarios:
            rows = {r["alternative"]: r for r in sc["rows"]}
            conv = next(r for a, r in rows.items() if a.startswith("conventional"))
            snn = rows["spiking edge"]
            r = {"conventional edge": conv, "cloud alone": rows["cloud alone, link up"]}.get(
                name, snn)
            c = {"spiking edge, spikes only": snn["energy_spikes_pJ"],
                 "spiking edge, Loihi ops": snn["energy_loihi_pJ"]}.get(
                name, r["energy_compute_pJ"])
            comp.append(c if c else np.nan)  # the cloud alone computes nothing on the edge
            radio.append(r["energy_radio_pJ"])
            bad.append(r["verdict"] != "ok")
        pos = x + (j - 1.5) * width
        top.bar(pos, comp, width, color=color, label=name)
        bot.bar(pos, radio, width, color=color)
        for p, b, c, rd in zip(pos, bad, comp, radio, strict=True):
            if b:
                if np.isfinite(c):
                    top.text(p, c * 1.4, "x", ha="center", fontsize=9)
                bot.text(p, rd * 1.4, "x", ha="center", fontsize=9)
    for ax, what in ((top, "compute"), (bot, "radio")):
        ax.set_yscale("log")
        ax.set_ylabel(f"{what} on the edge (pJ)")
    bot.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    top.set_title("the alternatives side by side (x: does not hold the plant)")
    top.legend(fontsize=7, loc="upper left", ncol=2)
    return save_figure(fig, path)
