"""The report's pages without a reproduction run: number formats, labels, axis ranges, the claims
grouped by figure, the science and the engineering page."""

import math

import pytest

from neuroedge.report.report import (
    GROUPS,
    Section,
    cell,
    context_lines,
    fmt,
    group_of,
    label,
    write_report,
)


@pytest.mark.parametrize(("v", "want"), [
    (3.408e4, "34,080"), (-0.05082, "-0.05082"), (1.0, "1"), (12_345_678.9, "12,350,000"),
    (1.23e-6, "1.23e-6"), (999.96, "1,000"), (0.5, "0.5"), (2, "2"), (4382, "4,382"),
    (float("nan"), "nan"), (0.0, "0"), (-27.6, "-27.6"), (True, "True"), (None, "None"),
])
def test_one_number_format(v, want):
    assert fmt(v) == want


def test_fmt_keeps_four_significant_digits():
    for v in (0.0123456, 1.23456, 123.456, 98765.4321, 0.00123456):
        back = float(fmt(v).replace(",", ""))
        assert math.isclose(back, float(f"{v:.4g}"), rel_tol=1e-12), v


def test_labels_and_settings_read_as_text():
    assert label("handover_at_s_median") == "handover at, median (s)"
    assert label("spikes_diff_pct") == "spikes difference (%)"
    assert label("min_clearance_m") == "min. clearance (m)"
    assert label("already a label") == "already a label"
    want = "loss = 0, latency_steps = 0, outage = none"
    assert cell("loss=0,latency_steps=0,outage=none") == want
    assert cell("a, b=c") == "a, b=c"  # not a settings string: as given


def test_a_narrow_range_is_drawn_from_zero_and_a_wide_one_as_it_is():
    from neuroedge.report.style import honest_ylim, plt

    fig, ax = plt.subplots()
    v = [0.2871, 0.2875, 0.2878]  # a 0.2 % wobble
    ax.plot(v)
    honest_ylim(ax, v)
    lo, hi = ax.get_ylim()
    assert lo == 0 and hi >= 0.2878
    fig2, ax2 = plt.subplots()
    w = [0.1, 0.5, 0.9]
    ax2.plot(w)
    before = ax2.get_ylim()
    honest_ylim(ax2, w)
    assert ax2.get_ylim() == before
    plt.close(fig)
    plt.close(fig2)


def test_claims_and_figures_are_grouped_by_the_papers_figure():
    assert group_of("Fig. 5b: normalized tracking error falls 96 % from N = 5 to 30") == "fig5"
    assert group_of("Fig. 4 (workbench control, N = 5, 15, 30)") == "fig4"
    assert group_of("rendezvous-static: spikes") == "fig12"
    assert group_of("rendezvous-moving: 3D trajectory") == "fig16"
    assert group_of("Video: moving-obstacle rendezvous") == "fig16"
    assert group_of("rendezvous: spikes") == "fig8"
    assert group_of("rendezvous-static: energy increase over the obstacle-free run (%)") == "text"
    assert group_of("workbench K_c (Table 1)") == "text"
    assert set(GROUPS) >= {"fig3", "fig4", "fig5", "fig6", "fig8", "fig12", "fig16", "text"}


def _claim(name, duty, err):
    return {"claim": name, "seed_value": 1.0, "measured_value": 34080.0, "tolerance": "10 %",
            "verdict": "differs", "cause": "why", "link_duty_cycle": duty,
            "normalized_control_error": err, "normalized_control_error_applied": err * 1.1,
            "figures_verdict": "reproduced", "figures_measured_value": 1.0}


def test_the_context_is_given_once_per_run():
    cs = [_claim("rendezvous-static: a", 0.5, 0.02), _claim("rendezvous-static: b", 0.5, 0.02),
          _claim("rendezvous-moving: c", 0.6, 0.03)]
    lines = context_lines(cs)
    assert len(lines) == 2
    assert lines[0].startswith("rendezvous-static: link duty cycle (text) 50.0 %")
    assert "(end of step) 0.03" in lines[1]


def test_science_and_engineering_pages_link_each_other(tmp_path):
    from neuroedge.report.style import plt, save

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    png = save(fig, tmp_path / "figs" / "f.png")
    assert png.with_suffix(".svg").is_file()  # the vector figure beside the PNG
    claims = [_claim("Fig. 6: N = 10 weights converge in about 0.5 s", 0.4, 0.29),
              _claim("rendezvous: spikes", 0.6, 0.03)]
    meta = {"quick": True, "sweep_grid": [5, 10], "sweep_seeds": 5, "timings_s": {"total": 1.0}}
    sec = Section(title="Speed", text="t", columns=["wall_s_median"],
                  rows=[{"wall_s_median": 1234.5}])
    write_report(tmp_path, claims, {"Fig. 6 (slow weights)": png}, meta, [sec])
    sci = (tmp_path / "report.html").read_text()
    eng = (tmp_path / "engineering.html").read_text()
    assert 'href="engineering.html"' in sci and 'href="report.html"' in eng
    assert "Speed" in eng and "Speed" not in sci  # the sections are engineering
    assert "wall, median (s)" in eng and "1,234" in eng  # a human label, one number format
    # the figure's section holds its figure, then its claims table, before the next section
    fig6 = sci.index(GROUPS["fig6"])
    assert fig6 < sci.index('src="figs/f.png"') < sci.index("N = 10 weights converge") \
        < sci.index(GROUPS["fig8"])
    assert 'href="figs/f.svg"' in sci
    assert "34,080" in sci and "3.408e+04" not in sci
    assert (tmp_path / "engineering.md").read_text().count("## Speed") == 1


def test_svg_beside_png_is_vector_but_embeds_dense_data_as_an_image(tmp_path):
    import numpy as np

    from neuroedge.io import SVG_MAX_POINTS, save_figure
    from neuroedge.report.style import plt

    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0, 1, 0])
    svg = save_figure(fig, tmp_path / "sparse.png").with_suffix(".svg").read_text()
    assert "<path" in svg and "<image" not in svg  # lines as paths
    fig, ax = plt.subplots()
    t = np.linspace(0, 1, SVG_MAX_POINTS // 10 + 1)
    for k in range(10):
        ax.plot(t, np.sin(t + k))
    svg = save_figure(fig, tmp_path / "dense.png").with_suffix(".svg").read_text()
    assert "<image" in svg  # the data: an image (the axes stay vector)
    assert len(svg) < 2_000_000
    assert not (tmp_path / "x.svg").exists()
    save_figure(plt.subplots()[0], tmp_path / "x.png", vector=False)
    assert not (tmp_path / "x.svg").exists()
