"""``neuroedge animate``: the seed's supplementary video from a run's ``result.nc``.

Chaser, target and obstacle moving in 3D, beside the spike raster and the cumulative energy
growing in time. GIF through Pillow by default; MP4 when imageio-ffmpeg is installed
(``pip install neuroedge[video]``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.animation import FFMpegWriter, PillowWriter  # noqa: E402

from neuroedge.errors import NeuroedgeError  # noqa: E402
from neuroedge.io import atomic_write, check_output_dir  # noqa: E402
from neuroedge.report.figures import _equal_box  # noqa: E402


def _ffmpeg() -> str | None:
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg.get_ffmpeg_exe()


def animate(run_dir: str | Path, out: str | Path | None = None, *, frames: int = 120,
            fps: int = 15, fmt: str = "gif", progress=None) -> Path:
    """Render the run in ``run_dir`` to ``out`` (default ``run_dir/animation.gif``).

    Parameters
    ----------
    run_dir : path
        A folder written by ``neuroedge run`` (holds ``result.nc`` and ``summary.json``).
    out : path, optional
        The file to write (default ``run_dir/animation.gif`` or ``.mp4``).
    frames : int
        Number of frames, spread evenly over the run.
    fps : int
        Frames per second.
    fmt : {"gif", "mp4"}
        ``mp4`` needs imageio-ffmpeg.
    progress : callable, optional
        ``progress(done, total)`` per frame.

    Returns
    -------
    Path
        The file written.
    """
    run_dir = Path(run_dir)
    nc = run_dir / "result.nc"
    if not (nc.is_file() and (run_dir / "summary.json").is_file()):
        raise NeuroedgeError(f"{run_dir} holds no complete run (result.nc and summary.json)")
    if fmt not in ("gif", "mp4"):
        raise NeuroedgeError(f"format must be 'gif' or 'mp4', got {fmt!r}")
    if frames < 2:
        raise NeuroedgeError(f"frames must be >= 2, got {frames}")
    if fps < 1:
        raise NeuroedgeError(f"fps must be >= 1, got {fps}")
    if out is not None:
        out = Path(out)
        if out.suffix.lower() != f".{fmt}":
            raise NeuroedgeError(f"--out {out} does not end in .{fmt}, the format (give "
                                 f"--format {out.suffix.lstrip('.') or '...'} or a .{fmt} name)")
        check_output_dir(out.parent, "--out's folder")
    ffmpeg = _ffmpeg() if fmt == "mp4" else None
    if fmt == "mp4" and ffmpeg is None:
        raise NeuroedgeError("mp4 needs imageio-ffmpeg (pip install 'neuroedge[video]')")
    with xr.open_dataset(nc, engine="h5netcdf") as f:
        ds = f.load()
    if ds.sizes["state"] < 3:
        raise NeuroedgeError("animate needs a run with 3-D positions (a rendezvous scenario)")
    out = out if out is not None else run_dir / f"animation.{fmt}"
    t = ds.time.values
    if frames > t.size:
        raise NeuroedgeError(f"frames must be at most the run's {t.size} steps, got {frames}")
    idx = np.unique(np.linspace(0, t.size - 1, frames).round().astype(int))
    x, xr_ = ds.x.values[:, :3], ds.x_ref.values[:, :3]
    spk_n, spk_i = np.nonzero(ds.spikes.values)
    energy = ds.energy_cumulative_pJ.values
    obst = ds.obstacle_position.values if "obstacle_position" in ds else None
    radii = ds.obstacle_radius.values if obst is not None else []

    fig = plt.figure(figsize=(12, 5))
    # the 3-D view on the left, raster and energy on the right, with room for their y-labels
    ax3 = fig.add_axes((0.0, 0.02, 0.5, 0.88), projection="3d")
    axr = fig.add_axes((0.62, 0.53, 0.36, 0.35))
    axe = fig.add_axes((0.62, 0.1, 0.36, 0.35))
    ax3.plot(*xr_.T, color="tab:blue", lw=1, alpha=0.5, label="cloud")
    ax3.scatter([0], [0], [0], color="k", marker="*", s=60, label="target")
    (trail,) = ax3.plot([], [], [], color="tab:red", lw=1.5, label="chaser (SNN)")
    (chaser,) = ax3.plot([], [], [], "o", color="tab:red")
    _equal_box(ax3, np.vstack([x, xr_]))
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend(fontsize=7, loc="upper left")
    uu, vv = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 8j]
    spheres = []
    axr.set_xlim(t[0], t[-1])
    axr.set_ylim(-0.5, ds.sizes["neuron"] - 0.5)
    axr.set_ylabel("neuron")
    raster = axr.scatter([], [], s=2, marker="|", color="k")
    axe.set_xlim(t[0], t[-1])
    axe.set_ylim(0, max(float(energy[-1]), 1.0) * 1.05)
    axe.set_xlabel("time (s)")
    axe.set_ylabel("cumulative energy (pJ)")
    (eline,) = axe.plot([], [], color="tab:green")
    title = fig.suptitle("")
    done = [0]

    def draw(k):
        n = idx[k]
        trail.set_data_3d(*x[: n + 1].T)
        chaser.set_data_3d([x[n, 0]], [x[n, 1]], [x[n, 2]])
        for s in spheres:
            s.remove()
        spheres.clear()
        if obst is not None:
            for j, r in enumerate(radii):
                c = obst[n, j]
                spheres.append(ax3.plot_wireframe(
                    c[0] + r * np.cos(uu) * np.sin(vv), c[1] + r * np.sin(uu) * np.sin(vv),
                    c[2] + r * np.cos(vv), color="0.4", lw=0.4))
        m = spk_n <= n
        raster.set_offsets(np.c_[t[spk_n[m]], spk_i[m]] if m.any() else np.empty((0, 2)))
        eline.set_data(t[: n + 1], energy[: n + 1])
        title.set_text(f"{ds.attrs.get('scenario', '')}   t = {t[n]:6.1f} s   "
                       f"spikes {int(m.sum())}   energy {energy[n]:.3g} pJ")
        done[0] += 1
        if progress is not None:
            progress(done[0], len(idx))
        return trail, chaser, raster, eline

    writer = PillowWriter(fps=fps) if fmt == "gif" else FFMpegWriter(fps=fps)
    if ffmpeg:
        matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg

    def save(p):
        # each frame drawn once, by the writer's grab (FuncAnimation.save draws every frame
        # twice on Agg: once for the canvas, once for the writer; the frames are the same)
        with matplotlib.rc_context({"savefig.bbox": None}), writer.saving(fig, p, dpi=80):
            for k in range(len(idx)):
                draw(k)
                writer.grab_frame()

    try:
        atomic_write(out, save)
    finally:
        plt.close(fig)
    return out
