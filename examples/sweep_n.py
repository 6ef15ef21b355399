"""A sweep over the network's size N and seeds, the paper's Fig. 5b in miniature.

``neuroedge.sweep`` runs every (N, seed) pair (in parallel with ``jobs``; on Dask or Ray with
``backend``) and returns an xarray dataset with dimensions ``(N, seed)`` holding every numeric
summary metric. The command line's ``neuroedge sweep`` calls the same function.

    python examples/sweep_n.py
"""

import neuroedge as ne


def main(out=None):
    """Sweep N = 5, 10, 20, 40 over 2 seeds with the teacher at every step; print the median
    error per N; return the dataset."""
    ds = ne.sweep("linear", N=[5, 10, 20, 40], seeds=2,
                  overrides={"link.schedule": "always", "simulation.duration": 2.0}, out=out)
    err = ds["normalized_control_error"].median("seed")
    for n, e in zip(ds["N"].values, err.values, strict=True):
        print(f"N = {int(n):3d}: median normalized control error {e:.4f}")
    return ds


if __name__ == "__main__":
    main("results/sweep-example")
