"""Reaching a dask cluster safely: TLS settings for every client (and LocalCluster) a sweep opens, checked before
anything runs, and connection failures told as the user's configuration to fix, not as internal failures.

Settings come from ``--tls-ca-file/--tls-cert/--tls-key``, from ``--security FILE`` (dask's ``distributed.comm.tls``
settings as YAML) or, when neither is given, from dask's own configuration (``~/.config/dask/*.yaml``,
``DASK_DISTRIBUTED__COMM__TLS__*`` variables) exactly as dask reads it. Every failure is a :class:`ClusterError`:
one line naming the address or file and what to check (exit 2); dask's own exception is its ``__cause__``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

DEFAULT_TIMEOUT = 20.0
ROLES = ("client", "scheduler", "worker")
_CONFIG = "dask setting distributed.comm.tls"


class ClusterError(Exception):
    """The cluster cannot be used as configured: a one-line message naming the address or file and what to
    check; the exception dask raised, if any, is the ``__cause__``."""


def security_from(ca_file: str | None = None, cert: str | None = None, key: str | None = None,
                  file: str | None = None, *, local: bool = False):
    """The :class:`distributed.Security` for the given options, ``None`` when none is given (dask then builds its
    own from its configuration, as before). Options win over ``file``; both mean ``require-encryption`` unless
    the file says otherwise. With ``local`` (an embedded LocalCluster) the client's certificate and key also
    serve its scheduler and workers unless the file gives theirs."""
    import dask
    from distributed.security import Security

    if ca_file is None and cert is None and key is None and file is None:
        return None
    tls: dict[str, Any] = {}
    require = True
    if file is not None:
        tls, require = _read_file(Path(file))
    flags = {"ca-file": ca_file, "cert": cert, "key": key}
    for name, value in flags.items():
        if value is not None:
            _readable(f"--tls-{name}", value)
    if ca_file is not None:
        tls["ca-file"] = ca_file
    if cert is not None or key is not None:
        tls["client"] = {**tls.get("client", {}), **({"cert": cert} if cert else {}), **({"key": key} if key else {})}
    if local:
        for role in ("scheduler", "worker"):
            tls.setdefault(role, dict(tls.get("client", {})))
    settings: dict[str, Any] = {}  # dotted keys: dask's other defaults (ciphers, min-version) stay
    for name, value in tls.items():
        if isinstance(value, dict):
            settings.update({f"distributed.comm.tls.{name}.{k}": v for k, v in value.items()})
        else:
            settings[f"distributed.comm.tls.{name}"] = value
    with dask.config.set({**settings, "distributed.comm.require-encryption": require}):
        try:
            return Security()
        except ValueError as e:  # a min-version or max-version dask does not know
            raise ClusterError(f"--security {file}: min-version and max-version: expected 1.2, 1.3 or null") from e


def _read_file(path: Path) -> tuple[dict[str, Any], bool]:
    """``--security FILE``: dask's ``distributed.comm.tls`` settings, either bare (``ca-file``, ``client: {cert,
    key}``, ...; optionally ``require-encryption``) or inside a dask config file (``distributed: comm: ...``).
    Relative paths are relative to the file's folder."""
    import dask
    import yaml

    _readable("--security", str(path))
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise ClusterError(f"--security {path}: not a YAML file ({type(e).__name__})") from e
    if isinstance(data, dict) and "distributed" in data:
        dist = data["distributed"]
        comm = dist.get("comm") if isinstance(dist, dict) else None
        tls = comm.get("tls", {}) if isinstance(comm, dict) else None
        if not isinstance(tls, dict):
            raise ClusterError(f"--security {path}: expected distributed: comm: tls: (a mapping of dask's TLS "
                               "settings)")
        data = {**tls, **({"require-encryption": comm["require-encryption"]} if "require-encryption" in comm
                          else {})}
    if not isinstance(data, dict) or not data:
        raise ClusterError(f"--security {path}: expected a mapping of dask's distributed.comm.tls settings "
                           "(ca-file, client: {cert, key}, ...)")
    require = data.pop("require-encryption", True)
    if not isinstance(require, bool):
        raise ClusterError(f"--security {path}: require-encryption: expected true or false, got {require!r}")
    known = dask.config.get("distributed.comm.tls")
    tls: dict[str, Any] = {}
    for name, value in data.items():
        if name not in known:
            raise ClusterError(f"--security {path}: unknown setting {name!r} (expected one of "
                               f"{', '.join(sorted([*known, 'require-encryption']))})")
        if name in ROLES:
            if not isinstance(value, dict) or set(value) - {"cert", "key"}:
                raise ClusterError(f"--security {path}: {name}: expected a mapping with cert and key")
            tls[name] = {k: _path(path, f"{name}.{k}", v) for k, v in value.items()}
        elif name == "ca-file":
            tls[name] = _path(path, name, value)
        else:
            tls[name] = value
    return tls, require


def _path(file: Path, name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ClusterError(f"--security {file}: {name}: expected a file path, got {value!r}")
    p = Path(value).expanduser()
    p = p if p.is_absolute() else file.parent / p
    _readable(f"--security {file}: {name}", str(p))
    return str(p)


def _readable(label: str, value: str) -> None:
    """A file setting (not an in-memory PEM) must be a readable file; else a ClusterError naming it."""
    if "\n" in value:
        return
    p = Path(value)
    try:
        with p.open("rb") as f:
            f.read(1)
    except FileNotFoundError:
        raise ClusterError(f"{label} {value}: no such file") from None
    except IsADirectoryError:
        raise ClusterError(f"{label} {value}: is a folder, expected a PEM file") from None
    except OSError as e:
        raise ClusterError(f"{label} {value}: cannot read it ({e.strerror})") from None


def check(security, address: str | None) -> None:
    """Everything that can be checked without the network, for a client of ``address`` (a LocalCluster when
    None): the files of the settings in force are readable PEM files of matching pairs, and the address's
    scheme fits them (``tls://`` needs certificates; ``require-encryption`` needs ``tls://``)."""
    from distributed.security import Security

    sec = security if security is not None else Security()
    roles = ("client",) if address else ROLES
    for attr, name in (("tls_ca_file", "ca-file"),
                       *((f"tls_{r}_{k}", f"{r}.{k}") for r in roles for k in ("cert", "key"))):
        value = getattr(sec, attr)
        if value:
            _readable(_label(security, name), value)
    scheme = _scheme(address) if address else ("tls" if sec.require_encryption else "tcp")
    if scheme != "tls":
        if sec.require_encryption:
            raise ClusterError(f"{address}: encryption is required ({_why_required(security)}) but the address is "
                               f"{scheme}://; give the scheduler's tls:// address")
        return
    where = address or "the LocalCluster"
    for role in roles:
        if not (sec.tls_ca_file and getattr(sec, f"tls_{role}_cert")):
            what = "the client's" if role == "client" else f"its {role}'s"
            raise ClusterError(f"{where}: TLS needs the cluster's CA and {what} certificate and key: give "
                               "--tls-ca-file, --tls-cert and --tls-key (or --security FILE, or dask's "
                               "distributed.comm.tls settings)")
    _load(sec, security, roles)


def _scheme(address: str) -> str:
    import dask

    return address.split("://", 1)[0] if "://" in address else dask.config.get("distributed.comm.default-scheme")


def _why_required(security) -> str:
    return ("--tls-* or --security" if security is not None
            else "dask setting distributed.comm.require-encryption")


def _label(security, name: str) -> str:
    if security is None:
        return f"{_CONFIG}.{name}"
    return {"ca-file": "--tls-ca-file", "client.cert": "--tls-cert", "client.key": "--tls-key"}.get(
        name, f"TLS {name}")


def _load(sec, security, roles: tuple[str, ...]) -> None:
    """Build the TLS contexts as dask will; an unusable CA, certificate or key is named."""
    import ssl

    ca = sec.tls_ca_file
    try:
        ssl.create_default_context(**({"cadata": ca} if "\n" in ca else {"cafile": ca}))
    except ssl.SSLError as e:
        raise ClusterError(f"{_label(security, 'ca-file')} {_shown(ca)}: not a PEM CA certificate "
                           f"(OpenSSL: {e.reason or e.library})") from e
    for role in roles:
        cert, key = getattr(sec, f"tls_{role}_cert"), getattr(sec, f"tls_{role}_key")
        try:
            sec.get_connection_args(role)
        except ssl.SSLError as e:
            what = ("the key does not belong to the certificate" if e.reason == "KEY_VALUES_MISMATCH"
                    else f"not a PEM certificate and key (OpenSSL: {e.reason or e.library})")
            files = f"{_shown(cert)}{f' and {_shown(key)}' if key else ''}"
            raise ClusterError(f"{_label(security, role + '.cert')} {files}: {what}") from e


def _shown(value: str) -> str:
    return "(in-memory PEM)" if "\n" in value else value


def probe(address: str, security, timeout: float) -> None:
    """Connect to the scheduler at ``address`` once (TLS and dask's handshake included) within ``timeout``
    seconds, and close again; a failure is a :class:`ClusterError` saying what to check. (distributed bounds
    its connect's retries but not the handshake read: a tcp:// client of a silent peer would wait forever.)"""
    import asyncio  # here, as ssl below: the CLI imports this module at start-up (asyncio and ssl: 100 ms)

    from distributed.comm import connect
    from distributed.security import Security

    sec = security if security is not None else Security()

    async def once() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout, **sec.get_connection_args("client")),
                                      timeout)
        await comm.close()

    try:
        asyncio.run(once())
    except Exception as e:
        raise explain(e, address, sec, timeout) from e


def explain(error: BaseException, address: str, sec, timeout: float) -> ClusterError:
    """What a failed connection to ``address`` means for the user, from the exception types in its chain."""
    import ssl

    chain = _chain(error)
    tls = _scheme(address) == "tls"
    cert = _shown(sec.tls_client_cert or "")
    ssl_errors = [x for x in chain if isinstance(x, ssl.SSLError)]
    if any(isinstance(x, ssl.SSLCertVerificationError) for x in ssl_errors):
        return ClusterError(f"{address}: the scheduler's certificate is not signed by the CA in "
                            f"{_shown(sec.tls_ca_file)} (check --tls-ca-file: the CA of the cluster)")
    if any("ALERT" in (x.reason or "") for x in ssl_errors):  # the peer's TLS alert: it rejected our certificate
        return ClusterError(f"{address}: the scheduler refused the TLS handshake: it does not accept the client "
                            f"certificate {cert} (check that the cluster's CA signed it, and --tls-cert/--tls-key)")
    if any(x.reason == "WRONG_VERSION_NUMBER" for x in ssl_errors) or any(
            isinstance(x, ValueError) and _raised_in(x, "tornado") for x in chain):  # the stream was not TLS
        return ClusterError(f"{address}: the peer does not speak TLS (a plain tcp:// scheduler? check the address's "
                            "port and the scheduler's --tls-* options)")
    if any(isinstance(x, ssl.SSLEOFError | ssl.SSLZeroReturnError) for x in ssl_errors):
        return ClusterError(f"{address}: the scheduler closed the connection during the TLS handshake: most "
                            f"likely it does not accept the client certificate {cert} (check that the cluster's CA "
                            "signed it, and --tls-cert/--tls-key)")
    if ssl_errors:
        return ClusterError(f"{address}: the TLS handshake failed (OpenSSL: {ssl_errors[-1].reason}; check the "
                            "scheduler's and this client's --tls-* settings)")
    if any(isinstance(x, ConnectionRefusedError) for x in chain):
        return ClusterError(f"{address}: nothing listens there (check host and port, and that the scheduler runs)")
    if any(isinstance(x, ConnectionResetError | BrokenPipeError) for x in chain):
        hint = ("a TLS scheduler reached over tcp://? use tls:// and the cluster's certificates" if not tls
                else "check the address and the scheduler's TLS options")
        return ClusterError(f"{address}: the scheduler closed the connection at once ({hint})")
    if isinstance(error, TypeError) and _raised_in(error, "distributed"):  # no TLS context (check() guards it)
        return ClusterError(f"{address}: a tls:// scheduler needs the client's certificates: give --tls-ca-file, "
                            "--tls-cert and --tls-key")
    if any(isinstance(x, TimeoutError) for x in chain) or _timed_out(error):
        if _refused(address):  # distributed's retries ran out while the last attempt was under way
            return ClusterError(f"{address}: nothing listens there (check host and port, and that the scheduler "
                                "runs)")
        hint = "" if tls else "; a TLS scheduler reached over tcp:// may also stay silent"
        return ClusterError(f"{address}: no answer within {timeout:g} s (check host, port and firewall{hint}; "
                            "--connect-timeout sets the wait)")
    import socket

    if any(isinstance(x, socket.gaierror) for x in chain):
        return ClusterError(f"{address}: unknown host (check the address)")
    return ClusterError(f"{address}: could not connect ({type(error).__name__}; --debug shows dask's message)")


def _refused(address: str) -> bool:
    """Whether a plain TCP connect to the host and port of ``address`` is refused at once (nothing listens)."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    try:
        host, port = parse_host_port(parse_address(address)[1])
        with socket.create_connection((host, port), timeout=1.0):
            return False
    except ConnectionRefusedError:
        return True
    except (OSError, ValueError):
        return False


def _raised_in(error: BaseException, package: str) -> bool:
    """Whether ``error`` was raised inside ``package`` (its traceback's innermost frame)."""
    tb = error.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and f"{package}/" in tb.tb_frame.f_code.co_filename.replace("\\", "/")


def _timed_out(error: BaseException) -> bool:
    """distributed's own bare OSError, raised when its connect's retries ran out of time."""
    return type(error) is OSError and error.errno is None and error.__cause__ is None and \
        _raised_in(error, "distributed")


def _chain(error: BaseException) -> list[BaseException]:
    """The exception, its causes and contexts, and the ``real_error`` tornado keeps in a StreamClosedError."""
    seen: list[BaseException] = []
    todo = [error]
    while todo:
        x = todo.pop()
        if x is None or any(x is s for s in seen):
            continue
        seen.append(x)
        todo.extend([x.__cause__, x.__context__, getattr(x, "real_error", None)])
    return seen
