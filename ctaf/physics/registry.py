"""Proxy names (the CLI's) and their classes; legged is imported when available."""

from __future__ import annotations

from ctaf.physics.proxy import Proxy

PROXIES = ("wheeled", "legged", "flying")


class ProxyUnavailable(RuntimeError):
    """The proxy's module is not installed (e.g. the legged gait is not written yet)."""


def proxy_class(name: str) -> type[Proxy]:
    """Return the Proxy class registered under ``name``."""
    if name == "wheeled":
        from ctaf.physics.wheeled import WheeledProxy
        return WheeledProxy
    if name == "flying":
        from ctaf.physics.flying import FlyingProxy
        return FlyingProxy
    if name == "legged":
        try:
            from ctaf.physics.legged import LeggedProxy
        except Exception as exc:  # missing, or broken while being written
            raise ProxyUnavailable(
                f"legged proxy not available (ctaf/physics/legged.py: {exc})") from exc
        return LeggedProxy
    raise ProxyUnavailable(f"unknown proxy {name!r}; expected one of {', '.join(PROXIES)}")


def make_proxy(name: str, capability: dict[str, float] | None = None) -> Proxy:
    """Instantiate proxy ``name`` with capability overrides."""
    return proxy_class(name)(capability)


def default_capability(name: str) -> dict[str, float]:
    """The capability parameters proxy ``name`` runs with by default."""
    return dict(proxy_class(name).default_capability)
