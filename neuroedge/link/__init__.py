"""The cloud-edge link: one protocol (codec, security, state machines), two transports."""

from neuroedge.link.base import Link
from neuroedge.link.cloud import CloudService
from neuroedge.link.faults import LinkFaults
from neuroedge.link.inprocess import InProcessLink, LinkSetup
from neuroedge.link.messages import LinkStats, MessageLog
from neuroedge.link.params import LinkParams
from neuroedge.link.schedule import Schedule
from neuroedge.link.wire import Dims, Kind, Message

__all__ = [
    "CloudService", "Dims", "InProcessLink", "Kind", "Link", "LinkFaults", "LinkParams",
    "LinkSetup", "LinkStats", "Message", "MessageLog", "Schedule",
]
