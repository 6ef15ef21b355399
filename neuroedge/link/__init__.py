"""The cloud-edge link: messages, schedules, faults, the in-process transport."""

from neuroedge.link.base import Link
from neuroedge.link.cloud import CloudService
from neuroedge.link.faults import LinkFaults
from neuroedge.link.inprocess import InProcessLink
from neuroedge.link.messages import Kind, LinkStats, Message, MessageLog
from neuroedge.link.schedule import Schedule

__all__ = [
    "CloudService", "InProcessLink", "Kind", "Link", "LinkFaults", "LinkStats", "Message",
    "MessageLog", "Schedule",
]
