"""``neuroedge reproduce``: every experiment of the seed in one command, and a claims table.

The seed's experiments live here, in one place, like a "from papers" example: the linear
workbench (section 4.1, Fig. 3-6), the N-sweep (Fig. 5b, 5c), the three rendezvous scenarios
(sections 4.2-4.4, Fig. 8-19) and the moving-obstacle video. Every claim the seed makes with a
number is set beside the number we measure, with a verdict and the cause of any difference.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from neuroedge.io import write_json
from neuroedge.report import write_run
from neuroedge.sim import run
from neuroedge.studies.frontpage import build_sections

# run plans: (label, scenario, overrides)
WORKBENCH_N_FIG34 = (5, 15, 30)
WORKBENCH_N_FIG6 = (10, 50)
RENDEZVOUS = ("rendezvous", "rendezvous-static", "rendezvous-moving")
SEED_SPIKES = {"rendezvous": 3434, "rendezvous-static": 4382, "rendezvous-moving": 4704}
SEED_FRACTION = {"rendezvous": 0.19, "rendezvous-static": 0.24, "rendezvous-moving": 0.26}
SEED_ENERGY = {"rendezvous": 8.1e4, "rendezvous-static": 1.03e5, "rendezvous-moving": 1.11e5}
SEED_WINDOW = {"rendezvous-static": (22.5, 62.0), "rendezvous-moving": (19.0, 72.0)}
SEED_INCREASE = {"rendezvous-static": 0.272, "rendezvous-moving": 0.37}


def convergence_time(ds, horizon: float = 5.0, frac: float = 0.1, window: float = 0.2):
    """Seed Fig. 10/14/18 d-f: the time after which the error has converged, per input.

    The first t such that, over the rest of the first ``horizon`` s, the moving rms of
    ``e_j`` over ``window`` s stays below ``frac`` times ``|u_j(0)|``.
    """
    t = ds.time.values
    sel = t <= horizon
    e = (ds.u.values - ds.u_hat.values)[sel]
    dt = float(t[1] - t[0])
    w = max(int(round(window / dt)), 1)
    out = []
    for j in range(e.shape[1]):
        tol = frac * abs(float(ds.u.values[0, j])) or frac * float(np.abs(ds.u.values[:, j]).max())
        ms = np.convolve(e[:, j] ** 2, np.ones(w) / w, mode="same") ** 0.5
        bad = np.flatnonzero(ms > tol)
        out.append(float(t[sel][bad[-1]] + dt) if bad.size else 0.0)
    return out


def _verdict(measured, seed_value, rel_tol: float) -> str:
    if measured is None or not np.isfinite(measured):
        return "not reproducible as stated"
    return "reproduced" if abs(measured - seed_value) <= rel_tol * abs(seed_value) else "differs"


def claim(claim: str, seed_value, measured, verdict: str, cause: str, **extra) -> dict:
    return {"claim": claim, "seed_value": seed_value, "measured_value": measured,
            "verdict": verdict, "cause": cause, **extra}


def _context(s: dict, s_eta0: dict) -> dict:
    """What every row also shows: the link duty cycle and the same run with eta = 0."""
    return {"link_duty_cycle": s["link_duty_cycle"],
            "normalized_control_error": s["normalized_control_error"],
            "normalized_control_error_eta0": s_eta0["normalized_control_error"],
            "spikes_eta0": s_eta0["spikes"], "energy_pJ_eta0": s_eta0["energy_pJ"]}


def reproduce(out: Path, quick: bool = False, jobs: int = 2, progress=print) -> dict:
    """Run everything and write ``out/report.md``, ``out/report.html``, ``out/claims.json``."""
    from neuroedge.report import paper_figures as pf
    from neuroedge.report import sweep_figures as sf
    from neuroedge.report.animation import animate
    from neuroedge.report.report import write_report
    from neuroedge.studies.sweep import sweep

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    timings = {}
    figures = {}

    def step(name):
        progress(f"[{time.perf_counter() - t_all:6.1f} s] {name}")

    # -- workbench ----------------------------------------------------------------------------
    step("workbench: N = 5, 15, 30 (Fig. 3, 4), N = 10, 50 (Fig. 6), N = 30 runs")
    t0 = time.perf_counter()
    wb = out / "workbench"
    fig34 = {N: run("linear", overrides={"network.N": N}).dataset for N in WORKBENCH_N_FIG34}
    fig6 = {N: run("linear", overrides={"network.N": N}).dataset for N in WORKBENCH_N_FIG6}
    wb.mkdir(parents=True, exist_ok=True)
    figures["Fig. 3 (workbench states, N = 5, 15, 30)"] = pf.fig3_states_over_N(
        fig34, wb / "fig3_states_N.png")
    figures["Fig. 4 (workbench control, N = 5, 15, 30)"] = pf.fig4_control_over_N(
        fig34, wb / "fig4_control_N.png")
    figures["Fig. 6 (slow weights, N = 10 and 50)"] = pf.fig6_weights_over_N(
        fig6, wb / "fig6_weights_N.png")
    wr = {}
    for label, ov in {"seed": {}, "always": {"link.schedule": "always"}}.items():
        r = run("linear", overrides={"network.N": 30, **ov})
        r0 = run("linear", overrides={"network.N": 30, "network.eta": 0.0, **ov})
        write_run(r, wb / f"N30-{label}")
        wr[label] = (r.summary, r0.summary)
    figures["Fig. 5a (workbench raster and energy, N = 30, seed schedule)"] = (
        wb / "N30-seed" / "fig5a_raster_energy.png")
    timings["workbench"] = time.perf_counter() - t0

    # -- N-sweep --------------------------------------------------------------------------------
    grid = [5, 10, 15, 20, 30, 40, 50] if quick else list(range(5, 101, 5))
    n_seeds = 3 if quick else 10
    step(f"N-sweeps of the workbench (seed schedule and teacher always): {len(grid)} sizes x "
         f"{n_seeds} seeds, {jobs} jobs")
    t0 = time.perf_counter()
    sweeps = {}
    plans = {"seed": {}, "always": {"link.schedule": "always"}, "seed-eta0": {"network.eta": 0.0}}
    for label, ov in plans.items():
        d = out / f"sweep-{label}"
        sweeps[label] = sweep("linear", grid, n_seeds, overrides=ov, jobs=jobs, out=d)
        if label == "seed-eta0":
            continue  # its numbers go into the claims rows
        figures[f"Fig. 5b (normalized error and MSE against N, {label} schedule)"] = (
            sf.fig_error_vs_N(sweeps[label], d / "fig5b_error_vs_N.png"))
        figures[f"Fig. 5c (energy against N, {label} schedule)"] = sf.fig_energy_vs_N(
            sweeps[label], d / "fig5c_energy_vs_N.png")
    timings["sweep"] = time.perf_counter() - t0

    # -- rendezvous ------------------------------------------------------------------------------
    step("rendezvous: 3 scenarios x (seed schedule, always) x (eta, eta = 0)")
    t0 = time.perf_counter()
    rv = {}
    for name in RENDEZVOUS:
        res = {}
        for label, ov in {"seed": {}, "always": {"link.schedule": "always"}}.items():
            r = run(name, overrides=ov)
            r0 = run(name, overrides={**ov, "network.eta": 0.0}, compare_free=False)
            write_run(r, out / name / label)
            res[label] = (r.summary, r0.summary, r.dataset)
        rv[name] = res
        figures[f"{name}: 3D trajectory"] = out / name / "seed" / "fig_trajectory3d.png"
        figures[f"{name}: control inputs and error convergence"] = (
            out / name / "seed" / "fig_control_window.png")
        figures[f"{name}: states"] = out / name / "seed" / "fig3_states.png"
        figures[f"{name}: spikes and energy"] = out / name / "seed" / "fig5a_raster_energy.png"
    timings["rendezvous"] = time.perf_counter() - t0

    step("animation of the moving-obstacle run")
    t0 = time.perf_counter()
    gif = animate(out / "rendezvous-moving" / "seed", frames=40 if quick else 150)
    figures["Video: moving-obstacle rendezvous"] = gif
    timings["animation"] = time.perf_counter() - t0

    # -- capability sections (beyond the seed) ----------------------------------------------------
    step("capability sections")
    t0 = time.perf_counter()
    sections = build_sections(out / "sections", quick=quick, progress=progress)
    timings["sections"] = time.perf_counter() - t0

    # -- claims ---------------------------------------------------------------------------------
    step("claims table and report")
    claims = build_claims(wr, sweeps, rv, quick=quick)
    timings["total"] = time.perf_counter() - t_all
    meta = {"quick": quick, "jobs": jobs, "sweep_grid": grid, "sweep_seeds": n_seeds,
            "timings_s": timings}
    write_json(out / "claims.json", claims)
    write_report(out, claims, figures, meta, sections)
    step(f"done: {out / 'report.html'}")
    return {"claims": claims, "figures": figures, "meta": meta}


def build_claims(wr: dict, sweeps: dict, rv: dict, quick: bool) -> list[dict]:
    """One record per quantitative claim of the seed."""
    from neuroedge.report.sweep_figures import reduction, region_boundary

    sw, swa, sw0 = sweeps["seed"], sweeps["always"], sweeps["seed-eta0"]
    C = []
    s, s0 = wr["seed"]
    a, a0 = wr["always"]
    ctx = _context(s, s0)
    C.append(claim(
        "workbench N = 30: spikes", 1444, s["spikes"], _verdict(s["spikes"], 1444, 0.25),
        "Spike count depends on the decoder draw and on the spike convention (a spike adds dt "
        f"to r here); with the teacher at every step: {a['spikes']} spikes.", **ctx))
    C.append(claim(
        "workbench N = 30: spikes as % of N x steps", 4.81, 100 * s["spike_fraction"],
        _verdict(100 * s["spike_fraction"], 4.81, 0.25),
        "Same count over 30 x 1,000 potential spikes; per 1 ms sub-step the fraction is "
        f"{100 * s['spike_fraction_substeps']:.3f} %.", **ctx))
    C.append(claim(
        "workbench N = 30: energy (pJ, 23.6 pJ/spike)", 3.4078e4, s["energy_pJ"],
        _verdict(s["energy_pJ"], 3.4078e4, 0.25),
        f"23.6 pJ x spikes. Loihi op level (synaptic ops and updates, neuron updates): "
        f"{s['energy_loihi_ops_pJ']:.3g} pJ; conventional fp32: "
        f"{s['energy_conventional_pJ']:.3g} pJ; link radio at "
        f"{s['radio_J_per_bit'] * 1e9:.0f} nJ/bit: {s['energy_radio_pJ']:.3g} pJ.", **ctx))
    C.append(claim(
        "workbench N = 30: the SNN reproduces u (Fig. 4), seed schedule",
        "small (Fig. 4)", s["normalized_control_error"],
        "reproduced" if s["normalized_control_error"] < 0.15 else "differs",
        f"Under the seed's schedule the edge needs the cloud at "
        f"{100 * s['link_duty_cycle']:.0f} % of the steps and the plant deviates up to "
        f"{s['state_deviation_max']:.2f} from the cloud's path: the learned weights do not "
        "carry the network between checks. With the teacher at every step the error is "
        f"{a['normalized_control_error']:.4f} ({a0['normalized_control_error']:.4f} with "
        "eta = 0: the error feedback, not the plasticity, tracks u).", **ctx))
    # N-sweep
    n_lo = int(sw.N.values.min())
    n_to = 30 if 30 in sw.N.values else int(sw.N.values[np.argmin(abs(sw.N.values - 30))])
    red = reduction(sw, "normalized_control_error", n_lo, n_to)
    red_mse = reduction(sw, "control_mse", n_lo, n_to)
    red_a = reduction(swa, "normalized_control_error", n_lo, n_to)
    red_a_mse = reduction(swa, "control_mse", n_lo, n_to)
    def sweep_ctx(n):
        med = lambda d, k: float(d[k].sel(N=n).median())  # noqa: E731
        return {"link_duty_cycle": med(sw, "link_duty_cycle"),
                "normalized_control_error": med(sw, "normalized_control_error"),
                "normalized_control_error_eta0": med(sw0, "normalized_control_error"),
                "spikes_eta0": med(sw0, "spikes"), "energy_pJ_eta0": med(sw0, "energy_pJ")}

    C.append(claim(
        "normalized tracking error falls 96 % from N = 5 to 30", -96.0, 100 * red,
        _verdict(100 * red, -96.0, 0.05),
        f"Median over seeds, seed schedule (MSE: {100 * red_mse:.0f} %): the error is set by "
        "the steps without the teacher, where the learned weights do not carry the network, "
        f"whatever N. With the teacher every step: {100 * red_a:.0f} % ({100 * red_a_mse:.0f} "
        "% in MSE). The seed's -96 % also depends on which error it means. Context columns: "
        f"N = {n_to}; with eta = 0 the N = {n_lo} -> {n_to} change is "
        f"{100 * reduction(sw0, 'normalized_control_error', n_lo, n_to):.0f} %.",
        **sweep_ctx(n_to)))
    nb, nb_a = region_boundary(sw), region_boundary(swa)
    C.append(claim(
        "error plateaus beyond N = 30 (region 1 / region 2 boundary)", 30, nb,
        "reproduced" if abs(nb - 30) <= 10 else "differs",
        "Boundary: the smallest N from which every median error is within 10 % of the plateau "
        f"(median over the largest third of N); seed schedule {nb}, teacher always {nb_a}, "
        f"eta = 0 {region_boundary(sw0)}. Context columns: N = {n_to}.", **sweep_ctx(n_to)))
    # rendezvous
    free_energy = rv["rendezvous"]["seed"][0]["energy_pJ"]
    for name in RENDEZVOUS:
        s, s0, ds = rv[name]["seed"]
        a, a0, _ = rv[name]["always"]
        ctx = _context(s, s0)
        C.append(claim(
            f"{name}: spikes", SEED_SPIKES[name], s["spikes"],
            _verdict(s["spikes"], SEED_SPIKES[name], 0.25),
            f"Seed schedule, N = 50, 36,000 steps; with the teacher every step {a['spikes']}."
            " Spike counts follow |u|'s total variation over the decoder step |D_i| dt.", **ctx))
        C.append(claim(
            f"{name}: spikes as % of 1.8 M potential", SEED_FRACTION[name],
            100 * s["spike_fraction"], _verdict(100 * s["spike_fraction"], SEED_FRACTION[name],
                                                0.25),
            "A spike-capacity ratio (spikes / (N x steps)), not an energy ratio.", **ctx))
        C.append(claim(
            f"{name}: energy (pJ)", SEED_ENERGY[name], s["energy_pJ"],
            _verdict(s["energy_pJ"], SEED_ENERGY[name], 0.25),
            f"23.6 pJ x spikes. The link's radio energy for the same run: "
            f"{s['energy_radio_pJ']:.3g} pJ ({s['radio_over_spike_energy']:.2g} x the spikes).",
            **ctx))
        conv = convergence_time(ds)
        C.append(claim(
            f"{name}: error converges in under 2-2.5 s", 2.5, max(conv),
            "reproduced" if max(conv) <= 2.5 else "differs",
            "Time after which the 0.2 s moving rms of e_j stays below 10 % of |u_j(0)| for the "
            f"rest of the first 5 s, per input: {', '.join(f'{c:.2f}' for c in conv)} s (0: "
            "below from the first 10 ms step on; the greedy spike rule is not rate-limited).",
            **ctx))
        if name in SEED_WINDOW:
            w = (s["interaction_start_s"], s["interaction_end_s"])
            sw0, sw1 = SEED_WINDOW[name]
            ok = abs(w[0] - sw0) <= 5 and abs(w[1] - sw1) <= 5
            C.append(claim(
                f"{name}: interaction window (s)", f"{sw0:g}-{sw1:g}",
                f"{w[0]:.2f}-{w[1]:.2f}", "reproduced" if ok else "differs",
                "Our geometry was chosen to give this window (the seed gives no geometry); the "
                "CBF filter's active steps. Min distance to the obstacle centre: plant "
                f"{s['min_obstacle_distance_plant']:.2f} m, cloud "
                f"{s['min_obstacle_distance_cloud']:.2f} m, keep-out {s['keepout_radius']} m.",
                **ctx))
            inc = s["energy_pJ"] / free_energy - 1
            C.append(claim(
                f"{name}: energy increase over the obstacle-free run", 100 * SEED_INCREASE[name],
                100 * inc, _verdict(100 * inc, 100 * SEED_INCREASE[name], 0.25),
                "Same seed and N. Our spike count is set by |u|'s variation, which the "
                "avoidance manoeuvre changes only a little.", **ctx))
    s, s0, _ = rv["rendezvous-moving"]["seed"]
    ratio_cap = s["spike_fraction"]
    ratio_conv = s["energy_pJ"] / s["energy_conventional_pJ"]
    C.append(claim(
        "11.1e4 pJ is 0.3 % of conventional computing", 0.3, 100 * ratio_conv,
        _verdict(100 * ratio_conv, 0.3, 0.5),
        f"The seed's 0.3 % is 4,704 of 1.8 M possible spikes, a spike-capacity ratio "
        f"(ours: {100 * ratio_cap:.2f} %). Against a conventional fp32 estimate of the same "
        f"network ({s['energy_conventional_pJ']:.3g} pJ) the spikes' 23.6 pJ each are "
        f"{100 * ratio_conv:.4f} %; Loihi's op-level estimate ({s['energy_loihi_ops_pJ']:.3g} "
        "pJ) counts what the 23.6 pJ/spike omits.", **_context(s, s0)))
    return C
