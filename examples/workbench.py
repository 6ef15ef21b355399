"""The paper's linear workbench three ways: the teacher at every step, the paper's schedule,
and the state network that keeps control after the link is cut.

    python examples/workbench.py
"""

import neuroedge as ne

RUNS = {
    "teacher at every step": ("linear", {"link.schedule": "always"}),
    "the paper's schedule": ("linear", {}),
    "state network, link cut at 3 s": ("linear-autonomy", {}),
}


def main():
    """Run the three; print and return each one's error, deviation, messages and verdict."""
    rows = {}
    for label, (name, overrides) in RUNS.items():
        s = ne.run(name, overrides=overrides).summary
        rows[label] = s
        after = s.get("normalized_control_error_after_cut")
        print(f"{label:32s} error {s['normalized_control_error']:.4f}"
              + (f" (after the cut {after:.4f})" if after is not None else "")
              + f", max deviation {s['state_deviation_max']:.3f}, "
              f"{s['messages_down']} messages down, {s['verdict']}")
    return rows


if __name__ == "__main__":
    main()
