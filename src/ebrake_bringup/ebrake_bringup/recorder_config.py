"""What the recorder records and how: the topics (TopicSpec) and its settings (RecorderConfig)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ebrake_bringup.bag import STORAGES


@dataclass(frozen=True)
class TopicSpec:
    """A topic to record, optionally with its type.

    Parameters
    ----------
    name : str
        Absolute topic name.
    msgtype : str or None
        ``pkg/msg/Type``. With a type the recorder subscribes at start, before any publisher
        exists (so nothing published after its subscription is missed); without one it
        subscribes once the topic shows up on the graph.
    """

    name: str
    msgtype: str | None = None

    def __post_init__(self) -> None:
        if not self.name.startswith("/") or len(self.name) < 2:
            raise ValueError(f"TopicSpec.name must be an absolute topic name like /speed, got {self.name!r}")
        if self.msgtype is not None and len(self.msgtype.split("/")) != 3:
            raise ValueError(f"TopicSpec.msgtype must look like pkg/msg/Type, got {self.msgtype!r}")

    @classmethod
    def parse(cls, text: str) -> TopicSpec:
        """``/name`` or ``/name:pkg/msg/Type``."""
        name, _, msgtype = text.partition(":")
        return cls(name, msgtype or None)


@dataclass(frozen=True)
class RecorderConfig:
    """What and how to record.

    Parameters
    ----------
    out : Path
        Bag directory to create; must not exist.
    topics : tuple of TopicSpec
        Topics to record; empty records every topic that appears on the graph (hidden
        topics excepted unless ``include_hidden``).
    storage : str
        ``"sqlite3"`` (crash robust, default) or ``"mcap"``.
    commit_period : float
        Wall seconds between commits (acknowledgements), s; > 0.
    scan_period : float
        Wall seconds between graph scans for topics that appeared, s; > 0.
    take_period : float
        Wall seconds the recorder sleeps after a take that found messages, s; >= 0 and below
        ``commit_period``. One wake-up then takes a batch: without it every message arriving
        wakes the recorder (about 6,000 times a second for the graph at 1 kHz), and each wake-up
        competes for a core with the lockstep nodes. DDS holds what arrives meanwhile.
    depth : int
        History depth of each subscription, messages; >= 1. Deep, so that a burst waits in the
        DDS reader instead of being overwritten while the recorder commits.
    status_period : float
        Minimum wall seconds between two ``acknowledged`` lines, s; >= 0.
    include_hidden : bool
        Also record hidden topics (a path element starting with ``_``) when recording all.
    latched : tuple of str
        Typed topics whose publishers are all transient-local: subscribed transient-local from
        the start, so that what a publisher sent before its match with the recorder (discovery
        is per pair and can trail the graph counts others wait on) still arrives from its
        history. A volatile publisher would not match such a subscription.
    node_name : str
        Name of the recorder's node.
    """

    out: Path
    topics: tuple[TopicSpec, ...] = ()
    storage: str = "sqlite3"
    commit_period: float = 0.1
    scan_period: float = 0.5
    take_period: float = 0.005
    depth: int = 10000
    status_period: float = 1.0
    include_hidden: bool = False
    latched: tuple[str, ...] = ()
    node_name: str = "ebrake_recorder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out))
        object.__setattr__(self, "topics", tuple(self.topics))
        if self.storage not in STORAGES:
            raise ValueError(f"RecorderConfig.storage must be one of {STORAGES}, got {self.storage!r}")
        for name in ("commit_period", "scan_period"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RecorderConfig.{name} must be > 0 s, got {getattr(self, name)!r}")
        if not 0 <= self.take_period < self.commit_period:
            raise ValueError(
                f"RecorderConfig.take_period must be >= 0 s and below commit_period ({self.commit_period} s),"
                f" got {self.take_period!r}"
            )
        if not self.status_period >= 0:
            raise ValueError(f"RecorderConfig.status_period must be >= 0 s, got {self.status_period!r}")
        if not isinstance(self.depth, int) or self.depth < 1:
            raise ValueError(f"RecorderConfig.depth must be an int >= 1, got {self.depth!r}")
        names = [t.name for t in self.topics]
        if len(set(names)) != len(names):
            raise ValueError(f"RecorderConfig.topics must not repeat a topic, got {names}")
        object.__setattr__(self, "latched", tuple(self.latched))
        typed = {t.name for t in self.topics if t.msgtype}
        stray = [name for name in self.latched if name not in typed]
        if stray:
            raise ValueError(f"RecorderConfig.latched must name typed topics of RecorderConfig.topics, got {stray}")
