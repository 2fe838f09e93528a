"""The key a client's address is counted under, by the sandbox's per-address cap and
the login limits alike: an IPv4 address as it is (an IPv4-mapped IPv6 one too), an IPv6
address by its /64 network (one subscriber's link: RFC 6177 and RFC 7421 give each site
at least a /64, so a host that can pick any address in it gets no fresh count with
each), and anything that is not an address (a test client's name, "unknown") as it is,
cut to MAX_KEY_CHARACTERS."""

from __future__ import annotations

import ipaddress

IPV6_SUBSCRIBER_PREFIX = 64
"""IPv6 addresses are counted by network of this prefix length [bits]."""
MAX_KEY_CHARACTERS = 64
"""A host that is not an address is cut to this length [characters] (an IPv6 network
with its prefix takes at most 43)."""


def address_key(host: str) -> str:
    """The key ``host`` (a client's address as the server sees it) is counted under."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host[:MAX_KEY_CHARACTERS]
    if isinstance(address, ipaddress.IPv6Address):
        if address.ipv4_mapped is not None:
            return str(address.ipv4_mapped)
        return str(ipaddress.IPv6Network((address, IPV6_SUBSCRIBER_PREFIX), strict=False))
    return str(address)
