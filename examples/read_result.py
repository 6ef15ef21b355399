"""Read a run's ``result.nc`` with xarray, and recompute a summary metric from the signals.

A run's folder holds ``summary.json`` (every metric) and ``result.nc``: every signal over time
(``x``, ``x_ref``, ``u``, ``u_hat``, ``u_applied``, ``spikes``, the weights, the messages) and
every parameter in its attributes. Here the normalized control error is recomputed from
``u`` and ``u_hat`` and compared with the summary's.

    python examples/read_result.py
"""

import json
from pathlib import Path

import numpy as np
import xarray as xr

import neuroedge as ne


def main(out="results/read-result"):
    """Run the workbench into ``out``, read it back, recompute the error; return both."""
    ne.run("linear", overrides={"link.schedule": "always"}).write(out)
    summary = json.loads((Path(out) / "summary.json").read_text())
    with xr.open_dataset(Path(out) / "result.nc") as ds:
        u, u_hat = ds["u"].values, ds["u_hat"].values
        print(f"{ds.attrs['scenario']}: N = {ds.attrs['network.N']}, "
              f"{ds.sizes['time']} steps, {int(ds['spikes'].sum())} spikes")
    ours = float(np.linalg.norm(u - u_hat) / np.linalg.norm(u))
    print(f"normalized control error from the signals {ours:.6f}, "
          f"in summary.json {summary['normalized_control_error']:.6f}")
    return ours, summary


if __name__ == "__main__":
    main()
