"""The Rerun-free checks of the live viewer: its address, reachability, RERUN=off, the id."""

from __future__ import annotations

import os
import re
import socket
import urllib.parse
import uuid

from dubious_sim.errors import InputError
from dubious_sim.world.scenario import Scenario

RERUN_ENV = "RERUN"
"""Environment variable with which Rerun turns logging on or off."""
_RERUN_OFF = frozenset({"0", "false", "off"})
"""Values of `RERUN_ENV` (any case) that disable Rerun; any other value leaves it on."""
VIEWER_URL = re.compile(r"rerun(\+https?)?://[^/\s]+/proxy")
"""What a Rerun viewer's gRPC address looks like (Rerun's own default:
rerun+http://127.0.0.1:9876/proxy)."""


def check_viewer_url(url: str) -> None:
    """Refuse, before any work, a viewer address Rerun would not connect to.

    Raises:
        InputError: one line naming --live and the expected form.
    """
    if not VIEWER_URL.fullmatch(url):
        raise InputError(f"--live {url!r}: expected a Rerun viewer's address, "
                         "rerun+http://HOST:PORT/proxy (or --live alone to spawn a viewer)")


VIEWER_CONNECT_TIMEOUT_S = 2.0
"""How long `run --live ADDRESS` waits for the viewer's port to accept a connection, [s]."""


def _unreachable(url: str) -> str | None:
    """Why no viewer can be reached at `url` (a checked `VIEWER_URL`), in one line, or None
    when its host accepts a TCP connection on its port within `VIEWER_CONNECT_TIMEOUT_S`."""
    parsed = urllib.parse.urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "http://"))
    try:
        host, port = parsed.hostname, parsed.port or (443 if parsed.scheme == "https" else 80)
    except ValueError as exc:  # a port out of range
        return f"--live: cannot reach a Rerun viewer at {url}: {exc}; the run goes on without it"
    try:
        with socket.create_connection((host, port), timeout=VIEWER_CONNECT_TIMEOUT_S):
            return None
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        return (f"--live: no Rerun viewer answers at {host}:{port} ({reason}); the run goes on "
                "without it (recording.rrd has everything)")


def _recording_id(scenario: Scenario) -> str:
    """The recording id of a scenario's runs: derived from its name alone."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"dubious-sim/{scenario.name}"))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _disabled() -> str | None:
    """Why Rerun is disabled by the environment (as Rerun reads it), or None if it is not."""
    value = os.environ.get(RERUN_ENV)
    if value is None or value.lower() not in _RERUN_OFF:
        return None
    return f"Rerun is disabled ({RERUN_ENV}={value} in the environment)"
