"""Cloud controllers: LQR (SciPy's Riccati solver) and any callable ``u = policy(x, t)``."""

from neuroedge.control.lqr import LQRController, Policy, lqr

__all__ = ["LQRController", "Policy", "lqr"]
