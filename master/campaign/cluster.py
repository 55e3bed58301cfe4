"""Connecting ``orbatt sweep`` to a running Dask scheduler, with TLS (docs/security.md).

A Dask scheduler runs whatever its clients submit, and its workers run the
FMUs, so a scheduler reachable by others must use TLS with mutual
certificates (Dask's own advice: https://distributed.dask.org/en/stable/tls.html).
This module

* takes the certificates from the Dask configuration
  (``distributed.comm.tls.ca-file``, ``distributed.comm.tls.client.cert``,
  ``distributed.comm.tls.client.key``) or from ``orbatt sweep``'s options
  ``--tls-ca-file``, ``--tls-cert``, ``--tls-key`` (which set those keys),
  through :class:`distributed.security.Security`;
* refuses, in one line, a ``tls://`` address without them, certificate files
  that do not exist, and TLS options with a plain address;
* warns (one line) when work goes over plain ``tcp://`` (or ``ws://``) to an
  address that is not loopback.
"""
from __future__ import annotations

import ipaddress
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

from ..errors import CampaignError, require_extra

if TYPE_CHECKING:
    from distributed import Client
    from distributed.security import Security

#: orbatt sweep option -> the Dask configuration key it sets
TLS_OPTIONS = {"tls_ca_file": ("--tls-ca-file", "distributed.comm.tls.ca-file"),
               "tls_cert": ("--tls-cert", "distributed.comm.tls.client.cert"),
               "tls_key": ("--tls-key", "distributed.comm.tls.client.key")}
_PLAIN = ("tcp", "ws")
_HINT = "see docs/security.md"


def _scheme_host(address: str) -> tuple[str, str]:
    """(scheme, host) of a Dask address; the scheme defaults to Dask's (tcp)."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    try:
        scheme, loc = parse_address(address)
        host = parse_host_port(loc)[0] if scheme in ("tcp", "tls", "ws", "wss") else loc
    except ValueError as exc:
        raise CampaignError(f"--scheduler {address}: not a Dask address ({exc}); e.g. tls://host:8786") from None
    return scheme, host


def is_loopback(host: str) -> bool:
    """True if every address ``host`` resolves to is a loopback address (127.0.0.0/8, ::1)."""
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except OSError:
        return False
    return bool(infos) and all(ipaddress.ip_address(str(i[4][0]).split("%")[0]).is_loopback for i in infos)


def plain_text_warning(address: str) -> str:
    """The warning line for sending work unencrypted to ``address`` ('' when it is TLS or loopback)."""
    scheme, host = _scheme_host(address)
    if scheme not in _PLAIN or is_loopback(host):
        return ""
    return (f"--scheduler {address}: work (campaign samples, FMU paths) goes over plain {scheme}:// to a "
            f"non-loopback address, unencrypted and unauthenticated; use a tls:// scheduler "
            f"(--tls-ca-file/--tls-cert/--tls-key, {_HINT})")


def apply_tls_options(scheduler: Optional[str], tls_ca_file: Optional[str] = None, tls_cert: Optional[str] = None,
                      tls_key: Optional[str] = None) -> None:
    """Put ``orbatt sweep``'s TLS options into the Dask configuration (process-wide).

    Raises
    ------
    CampaignError
        Options given without a ``tls://`` scheduler, or only some of them.
    """
    given = {k: v for k, v in (("tls_ca_file", tls_ca_file), ("tls_cert", tls_cert), ("tls_key", tls_key)) if v}
    if not given:
        return
    require_extra("sweep", "orbatt sweep --tls-*")
    import dask
    opts = "/".join(TLS_OPTIONS[k][0] for k in given)
    if not scheduler:
        raise CampaignError(f"{opts}: TLS options need --scheduler tls://HOST:PORT (the local cluster "
                            f"does not leave this machine)")
    if _scheme_host(scheduler)[0] != "tls":
        raise CampaignError(f"{opts} given but --scheduler {scheduler} is not a tls:// address")
    dask.config.set({TLS_OPTIONS[k][1]: str(v) for k, v in given.items()})


def _check_files(address: str, sec: Security) -> None:
    """CampaignError unless the TLS security ``sec`` has a CA file, a client certificate and its key."""
    fields = (("tls_ca_file", "--tls-ca-file", "distributed.comm.tls.ca-file"),
              ("tls_client_cert", "--tls-cert", "distributed.comm.tls.client.cert"),
              ("tls_client_key", "--tls-key", "distributed.comm.tls.client.key"))
    missing = [f"{opt} ({key})" for attr, opt, key in fields if not getattr(sec, attr)]
    if missing:
        raise CampaignError(f"--scheduler {address}: TLS needs a CA file, a client certificate and its key; "
                            f"missing {', '.join(missing)}: give the option(s) or set the key(s) in the "
                            f"Dask configuration ({_HINT})")
    for attr, opt, _ in fields:
        value = getattr(sec, attr)
        if "-----BEGIN" not in value and not Path(value).is_file():    # Security also takes PEM text
            raise CampaignError(f"{opt} {value}: file not found")


def connect(address: str, timeout: str = "20s", warn: Optional[Callable[[str], None]] = None) -> Client:
    """A :class:`distributed.Client` of the scheduler at ``address``, with TLS when it is ``tls://``.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``tls://10.0.0.5:8786``.
    timeout : str
        Dask duration to wait for the connection.
    warn : callable, optional
        Gets the plain-text warning line; default: printed to stderr as ``orbatt: warning: ...``.
    """
    from dask.distributed import Client
    from distributed.security import Security
    scheme, _ = _scheme_host(address)
    sec = Security()                   # from the Dask configuration (incl. apply_tls_options)
    if scheme == "tls":
        _check_files(address, sec)
    elif sec.require_encryption:
        raise CampaignError(f"--scheduler {address}: the Dask configuration requires encryption "
                            f"(distributed.comm.require-encryption): use a tls:// address")
    line = plain_text_warning(address)
    if line:
        (warn or (lambda m: print(f"orbatt: warning: {m}", file=sys.stderr)))(line)
    try:
        return Client(address, security=sec, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        raise CampaignError(f"--scheduler {address}: cannot connect: {text}") from None
