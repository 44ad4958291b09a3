"""Where a Rerun recording goes: the --rerun SPEC (off, spawn, serve, connect=URL,
save=FILE.rrd), the sink opened for it, and the footer a streamed .rrd gets at the end. Used by
the daemon's telemetry (crawld.telemetry.stream) and the fleet view (crawld tools view)."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from urllib.parse import quote

log = logging.getLogger("crawld.telemetry")

SPEC_FORMS = "off | spawn | serve | connect=URL | save=FILE.rrd"
GRPC_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
DEFAULT_CONNECT = "rerun+http://127.0.0.1:9876/proxy"


def parse_spec(spec: str) -> tuple[str, str]:
    """(kind, target) of a --rerun SPEC; ValueError naming the allowed forms otherwise."""
    s = (spec or "").strip()
    kind, sep, target = s.partition("=")
    if kind in ("off", "spawn", "serve") and not sep:
        return kind, ""
    if kind == "connect":
        url = target.strip() or DEFAULT_CONNECT
        if not url.startswith(GRPC_SCHEMES):
            raise ValueError(f"--rerun {spec!r}: connect URL must start with "
                             f"{', '.join(GRPC_SCHEMES)} (e.g. {DEFAULT_CONNECT})")
        return kind, url
    if kind == "save" and sep:
        path = Path(target.strip())
        if path.suffix != ".rrd":
            raise ValueError(f"--rerun {spec!r}: save needs a FILE.rrd path (allowed: {SPEC_FORMS})")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise ValueError(f"--rerun {spec!r}: directory {str(parent)!r} does not exist")
        return kind, str(path)
    raise ValueError(f"--rerun {spec!r}: allowed: {SPEC_FORMS}")


def open_sink(rr, rec, kind: str, target: str, cfg, bp) -> tuple[str | None, str | None]:
    """Open recording stream rec's sink for a parsed --rerun SPEC (kind, target) with default
    blueprint bp; cfg: TelemetryConfig. (url shown to the user, gRPC URL of serve)."""
    if kind == "save":
        # Rerun's file sink keeps a manifest entry for every chunk until it writes the
        # footer (≈ 2 kB per chunk; 72 chunks per batch): a long run grows without bound.
        # footer = "close" streams without one and adds it at close (add_footer).
        rec.save(target, default_blueprint=bp, write_footer=cfg.footer == "sink")
        return target, None
    if kind == "connect":
        rec.connect_grpc(target, default_blueprint=bp)
        return target, None
    if kind == "spawn":
        rec.spawn(default_blueprint=bp)
        return None, None
    # serve: the server buffers the run for viewers that connect late, 1 GiB unless told
    grpc_url = rec.serve_grpc(grpc_port=cfg.grpc_port, default_blueprint=bp,
                              server_memory_limit=f"{cfg.serve_memory_mb}MiB")
    rr.serve_web_viewer(web_port=cfg.web_port, open_browser=False, connect_to=grpc_url)
    return f"http://127.0.0.1:{cfg.web_port}/?url={quote(grpc_url, safe='')}", grpc_url


def add_footer(path: str, timeout: float = 600.0) -> bool:
    """Give a footer-less .rrd its footer (the chunk manifest): `rerun rrd filter` with no
    filter copies it message by message into a temporary file, chunks unchanged, and writes
    the footer at the end; that file then replaces it. A separate process, so the manifest's
    memory is returned when it exits (measured: 136 MB in 7.9 s, 81 MB peak RSS; `rerun rrd
    optimize` would load the whole recording, 517 MB). False (the file kept as it is, still
    readable, `rerun rrd verify` missing the footer) if that fails."""
    import subprocess
    import sys

    tmp = f"{path}.footer.tmp"
    try:
        r = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "filter", path, "-o", tmp],
                           capture_output=True, text=True, timeout=timeout)
        if r.returncode == 0 and os.path.getsize(tmp) > 0:
            os.replace(tmp, path)
            return True
        log.warning("telemetry: %s kept without a footer: rerun rrd filter: %s", path,
                    r.stderr.strip()[-500:])
    except (OSError, subprocess.SubprocessError) as e:
        log.warning("telemetry: %s kept without a footer: %s", path, e)
    try:
        os.remove(tmp)
    except OSError:
        pass
    return False
