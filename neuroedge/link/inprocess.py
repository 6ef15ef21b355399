"""The in-process link: the edge's protocol and the cloud's, in one process, over fault
channels. The datagrams are the ones a deployed run sends (sealed, verified, decoded)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from neuroedge.link.base import inherit_docs
from neuroedge.link.cloud import CloudService
from neuroedge.link.express import MIN_STEPS, express_block, express_download
from neuroedge.link.faults import LinkFaults
from neuroedge.link.params import LinkParams
from neuroedge.link.protocol import CloudEndpoint, EdgeEndpoint
from neuroedge.link.session import EdgeLink
from neuroedge.link.transport import InProcessTransport
from neuroedge.link.wire import Dims


@dataclass(frozen=True)
class LinkSetup:
    """What both ends of one edge's link agree on (from the scenario).

    Parameters
    ----------
    params : LinkParams
    dims : Dims
    key : bytes, optional
        The edge's key (None: a fresh random one, in-process only).
    """

    params: LinkParams = field(default_factory=LinkParams)
    dims: Dims | None = None
    key: bytes | None = field(default=None, repr=False)


def default_dims(cloud: CloudService) -> Dims:
    """Lengths of a link to ``cloud`` with no declared bounds.

    Parameters
    ----------
    cloud : CloudService

    Returns
    -------
    Dims
    """
    return Dims(nx=cloud.Ad.shape[0], m=cloud.Bd.shape[1], measured=cloud.mode == "measured")


@inherit_docs
class InProcessLink(EdgeLink):
    """An :class:`EdgeLink` whose cloud (a :class:`CloudEndpoint` serving ``cloud``) is in the
    same process.

    Parameters
    ----------
    cloud : CloudService
    faults : LinkFaults, optional
    seed : int
        Seed of the loss process.
    setup : LinkSetup, optional
        Protocol settings, lengths and bounds, key (default: ``cloud.link_setup`` if set,
        else defaults and a random key).
    """

    def __init__(self, cloud: CloudService, faults: LinkFaults | None = None, seed: int = 0,
                 setup: LinkSetup | None = None):
        self.cloud = cloud
        self.faults = faults or LinkFaults()
        setup = setup or getattr(cloud, "link_setup", None) or LinkSetup()
        dims = setup.dims or default_dims(cloud)
        key = setup.key or os.urandom(32)
        p, dt = setup.params, cloud.dt

        def make_cloud(send):
            return CloudEndpoint(key, dims, p, dt, cloud, send,
                                 rehearsal=getattr(cloud, "rehearsal_table", None),
                                 session=(seed * 2654435761 + 1) & 0xFFFFFFFF or 1,
                                 config=getattr(cloud, "link_config", None),
                                 readiness=getattr(cloud, "readiness", None))

        transport = InProcessTransport(make_cloud, self.faults, seed, dt)
        edge = EdgeEndpoint(key, dims, p, dt, transport.send_up)
        super().__init__(transport, edge, self.faults.latency_steps)

    #: compute the steady stream a block at a time (:mod:`neuroedge.link.express`); False:
    #: datagram by datagram, every one sealed and checked (the reference it is tested against)
    express = True

    def stream(self, n0, n1, t0, dt):
        if not self.express or n1 - n0 < MIN_STEPS:
            return super().stream(n0, n1, t0, dt)
        u = np.zeros((n1 - n0, self.n_inputs))
        ok = np.zeros(n1 - n0, dtype=np.uint8)
        s = n0
        while s < n1:
            self._advance(s)
            b = express_block(self, s, n1, u, ok, s - n0)
            if b == s:  # not the steady exchange: this step datagram by datagram
                self._stream_step(s, u, ok, s - n0)
                b = s + 1
            s = b
        self.edge.controls.clear()
        return u, ok

    def _download(self, s: int, end_step: int) -> int:
        if self.express:
            self._advance(s)
            b = express_download(self, s, end_step)
            if b > s:
                return b
        return super()._download(s, end_step)
