"""Who may take control: on loopback anyone at this machine; beyond it, whoever has the token (page and API alike).

Bound to a non-loopback address the server would let anyone on the network drive the
arm. As Jupyter does, it then makes a random token, prints it with a warning on the
terminal that started it, and *Take control* asks for it.
"""

import hmac
import ipaddress
import secrets


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host in ("localhost", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class AccessToken:
    """The token that *Take control* asks for, or none on loopback.

    Args:
        host: the address the server binds.
        token: a fixed token (tests); a random one if None and the host is not loopback.
    """

    def __init__(self, host: str, token: str | None = None) -> None:
        self.required = not is_loopback(host)
        self.token = (token or secrets.token_urlsafe(16)) if self.required else None

    def accepts(self, given: str | None) -> bool:
        """Whether ``given`` opens control (always on loopback); compared in constant time."""
        if not self.required:
            return True
        return given is not None and hmac.compare_digest(str(given).strip().encode(), self.token.encode())

    def warning(self, url: str) -> str | None:
        """What the terminal prints when a token is needed."""
        if not self.required:
            return None
        return (
            f"telemanip: WARNING: serving beyond this machine ({url}): anyone who can reach it can watch.\n"
            f"telemanip: Take control asks for this token: {self.token}"
        )
