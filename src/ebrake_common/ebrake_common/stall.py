"""A stalled lockstep graph: how a node reports it and how the orchestrator reads who stalled.

In lockstep a node waits for exactly the inputs of the current step, however late they are, so a
run is a function of (scenario, parameters, seed) and never of the machine's load. A node whose
inputs do not come within its ``stall_timeout`` (wall s) does not substitute anything: it logs one
:func:`stall_message` line naming the node that publishes what is missing and exits with
``STALL_EXIT``; the orchestrator finds the stalled node's name again with :func:`stalled_node`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

STALL_EXIT = 3
"""Exit status of a node that stopped because a lockstep input did not come within its stall timeout."""
_MARK = "stalled node: "
_PATTERN = re.compile(re.escape(_MARK) + r"([^\s;]+)")


def stall_message(step: int, topics: Sequence[str], publishers: Sequence[str], timeout: float) -> str:
    """The log line of a lockstep stall, naming the node that stalled.

    Parameters
    ----------
    step : int
        Plant step whose inputs did not come.
    topics : sequence of str
        The missing inputs' topics.
    publishers : sequence of str
        Node names publishing those topics (from the ROS graph); empty if none is there.
    timeout : float
        The stall timeout that ran out, wall s.
    """
    stalled = publishers[0] if publishers else "none"
    where = ", ".join(sorted(set(publishers))) if publishers else f"no publisher on {', '.join(topics)}"
    return (
        f"lockstep stalled at step {step}: no {', '.join(topics)} within stall_timeout = {timeout:g} s"
        f" ({where}); {_MARK}{stalled}; failing the run instead of going on without it"
    )


def stalled_node(log_text: str) -> str | None:
    """The stalled node named by the last stall line in ``log_text``; None if there is none (or no publisher)."""
    names = _PATTERN.findall(log_text)
    if not names or names[-1] == "none":
        return None
    return names[-1]
