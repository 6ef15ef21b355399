"""Studies built on the engine: sweeps, the autonomy comparison, the seed's reproduction and the
front-page report's sections. They call :func:`neuroedge.sim.run`; nothing below imports them."""
