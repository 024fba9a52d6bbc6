"""Zenoh session configurations of the engine (a peer that listens) and of its clients.

Multicast scouting is off on both sides: nothing on the network discovers the engine or is
discovered by it; a client connects to the endpoint it is given.
"""

import json
import socket

import zenoh

from telemanip.crtk.keys import DEFAULT_ENDPOINT


def _base() -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    return config


def check_endpoint(endpoint: str) -> str:
    """``endpoint`` if it reads ``tcp/HOST:PORT`` (or ``udp/``), else a ValueError naming it."""
    if not isinstance(endpoint, str) or "/" not in endpoint or ":" not in endpoint.split("/", 1)[1]:
        raise ValueError(f"API endpoint {endpoint!r} must read PROTOCOL/HOST:PORT, e.g. {DEFAULT_ENDPOINT}")
    protocol, address = endpoint.split("/", 1)
    if protocol not in ("tcp", "udp"):
        raise ValueError(f"API endpoint {endpoint!r}: the protocol must be tcp or udp")
    port = address.rsplit(":", 1)[1]
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"API endpoint {endpoint!r}: port {port!r} must be a number in 1-65535")
    return endpoint


def free_endpoint() -> str:
    """A loopback TCP endpoint nobody listens on now (for a bench's or a test's engine)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def endpoint_host(endpoint: str) -> str:
    """The host part of ``tcp/HOST:PORT`` (brackets of an IPv6 address removed)."""
    return check_endpoint(endpoint).split("/", 1)[1].rsplit(":", 1)[0].strip("[]")


def server_config(endpoint: str = DEFAULT_ENDPOINT) -> zenoh.Config:
    """The engine's: a peer listening on ``endpoint`` only."""
    config = _base()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([check_endpoint(endpoint)]))
    return config


def client_config(endpoint: str = DEFAULT_ENDPOINT) -> zenoh.Config:
    """A client's: connects to the engine at ``endpoint`` and listens nowhere."""
    config = _base()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([check_endpoint(endpoint)]))
    return config
