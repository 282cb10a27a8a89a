"""The oracle page's server: one features document, one demo, one token.

``Oracle`` holds the document being judged (the flags' decisions already applied), the
demonstration's signals (those the detectors saw, for the per-feature series and the 3D path)
and the output path. ``serve`` binds a ``ThreadingHTTPServer`` to the one host asked for and
answers only requests that carry the random token (``?token=`` in the URL, as Jupyter's, or the
``X-Tacit-Token`` header the page sends); anything else gets 403 and no content. Routes:

- ``GET /``: the page (``static/oracle.html`` and ``oracle.js``, no CDN);
- ``GET /api/state``: the features (id, kind, interval, parent, decision, key figures, the
  tolerances that can be changed), the demo's path (thinned to ``PATH_POINTS``), surfaces, or
  the reason there is no demo;
- ``GET /api/measure?id=``: what the feature's definition measures (``features.measure``),
  computed when a feature is opened;
- ``POST /api/redetect``: ``{"id", "values": {"section.key": shown value}}`` re-runs the kind's
  detector with those settings and replaces the feature by what it finds on that interval (as
  ``t`` does in ``--interactive``);
- ``POST /api/save``: ``{"decisions": {id: true|false|null}}`` writes ``--out`` atomically,
  the document exactly as ``tacit approve --accept/--reject`` would write it;
- ``POST /api/quit``: stops the server.
"""

from __future__ import annotations

import copy
import json
import secrets
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import write_json
from tacit.features import approve
from tacit.features.schemas import validate_features

PATH_POINTS = 3000  # the 3D path is thinned to at most this many points
STATIC = {"/": ("oracle.html", "text/html"), "/oracle.js": ("oracle.js", "text/javascript")}


class Oracle:
    """The state behind the page (see the module docstring)."""

    def __init__(self, doc: dict, out: str | Path, demo=None, no_demo: str | None = None):
        validate_features(doc, "features")
        self.doc = copy.deepcopy(doc)
        self.out = Path(out)
        self.lock = threading.Lock()
        self.parameters = self.doc.get("parameters") or {}
        self.demo = None if demo is None else approve.with_recorded_offset(demo, self.parameters)
        self.no_demo = no_demo if demo is None else None
        self.signals = (
            None if self.demo is None else approve.plot_signals(self.demo, self.parameters)
        )
        self.saved = 0

    # -- what the page reads
    def state(self) -> dict[str, Any]:
        with self.lock:
            features = [_row(f) for f in self.doc["features"]]
        out: dict[str, Any] = {
            "features": features,
            "out": str(self.out),
            "surfaces": self.doc.get("surfaces", []),
            "demo": self.doc.get("demo"),
            "no_demo": self.no_demo,
        }
        if self.signals is not None:
            s = self.signals
            step = max(1, int(np.ceil(len(s.t) / PATH_POINTS)))
            out["path"] = {
                "t": np.round(s.t[::step], 4).tolist(),
                "xyz": np.round(s.position[::step], 5).tolist(),
            }
        return out

    def measure(self, fid: str) -> dict[str, Any]:
        from tacit.features.measure import measure

        if self.signals is None:
            raise InputError(f"no demonstration loaded ({self.no_demo})", "measure")
        f = self._feature(fid)
        config = approve.detection_config(self.parameters, {})
        return measure(f, self.signals, self.doc.get("surfaces", []), config).to_dict()

    # -- what the page changes
    def redetect(self, fid: str, values: dict[str, float]) -> dict[str, Any]:
        """Re-run ``fid``'s detector with the shown ``values`` ({"section.key": value})."""
        if self.demo is None:
            raise InputError(f"no demonstration loaded: cannot re-detect ({self.no_demo})", fid)
        with self.lock:
            f = self._feature(fid)
            settings = approve.TOLERANCES.get(f["kind"], ())
            changes: dict[str, dict[str, float]] = {}
            for s in settings:
                value = values.get(f"{s.section}.{s.key}")
                if value is None:
                    continue
                if not isinstance(value, int | float) or not value > 0:
                    raise InputError(f"expected a positive number, got {value!r}", s.label)
                changes.setdefault(s.section, {})[s.key] = float(value) * s.scale
            if not changes:
                raise InputError(f"{f['kind']} has no tolerance given to change", fid)
            found = approve.redetect(
                self.demo, f, changes, self.parameters, self.doc.get("surfaces", [])
            )
            if not found:
                return {"replaced": [], "message": f"no {f['kind']} there with these settings"}
            new = approve.replace_feature(self.doc, f, found, changes, settings)
        return {"replaced": [d["id"] for d in new], "message": ""}

    def save(self, decisions: dict[str, Any]) -> dict[str, Any]:
        """Write the document with ``decisions`` applied, as the flags would write it."""
        with self.lock:
            ids = {f["id"] for f in self.doc["features"]}
            for fid, value in decisions.items():
                if fid not in ids:
                    raise InputError(f"no feature with id {fid!r} in the file", "save")
                if value not in (True, False, None):
                    raise InputError(f"expected true, false or null, got {value!r}", fid)
            accept = [k for k, v in decisions.items() if v is True]
            reject = [k for k, v in decisions.items() if v is False]
            doc = approve.apply_decisions(self.doc, accept=accept, reject=reject)
            for f in doc["features"]:
                if f["id"] in decisions and decisions[f["id"]] is None:
                    f["approved"] = None
            write_json(self.out, doc)
            self.doc = doc
            self.saved += 1
            approved, rejected, undecided = approve.counts(doc)
        return {"out": str(self.out), "approved": approved, "rejected": rejected,
                "undecided": undecided}  # fmt: skip

    def _feature(self, fid: str) -> dict:
        for f in self.doc["features"]:
            if f["id"] == fid:
                return f
        raise InputError(f"no feature with id {fid!r} in the file", "features")


def _row(f: dict) -> dict[str, Any]:
    settings = approve.TOLERANCES.get(f["kind"], ())
    return {
        "id": f["id"],
        "kind": f["kind"],
        "t_start": f["t_start"],
        "t_end": f["t_end"],
        "parent": f.get("parent"),
        "approved": f["approved"],
        "figures": approve.key_figures(f),
        "position": f.get("position"),
        "tolerances": [
            {"key": f"{s.section}.{s.key}", "label": s.label, "unit": s.unit, "value": _shown(f, s)}
            for s in settings
        ],  # fmt: skip
    }


def _shown(f: dict, s: approve.Tolerance) -> float | None:
    current = f.get(s.field or s.key)
    if not isinstance(current, int | float):
        return None
    return float(current) / s.scale


def _static(name: str) -> bytes:
    return resources.files("tacit.features.oracle").joinpath("static", name).read_bytes()


def make_handler(oracle: Oracle, token: str, stop: threading.Event):
    """The request handler class bound to ``oracle`` and ``token``."""

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args) -> None:  # quiet: the terminal shows the URL and notes
            pass

        def _authorised(self, query: dict) -> bool:
            given = self.headers.get("X-Tacit-Token") or (query.get("token") or [""])[0]
            return secrets.compare_digest(given.encode(), token.encode())

        def _send(self, code: int, body: bytes, ctype: str = "application/json") -> None:
            self.send_response(code)
            self.send_header("Content-Type", f"{ctype}; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, code: int, doc: Any) -> None:
            self._send(code, json.dumps(doc, allow_nan=False).encode())

        def _route(self, method: str) -> None:
            url = urlparse(self.path)
            query = parse_qs(url.query)
            if not self._authorised(query):
                self._send(403, b"forbidden: the URL's token is missing or wrong", "text/plain")
                return
            try:
                if method == "GET" and url.path in STATIC:
                    name, ctype = STATIC[url.path]
                    self._send(200, _static(name).replace(b"__TOKEN__", token.encode()), ctype)
                elif method == "GET" and url.path == "/api/state":
                    self._json(200, oracle.state())
                elif method == "GET" and url.path == "/api/measure":
                    self._json(200, oracle.measure((query.get("id") or [""])[0]))
                elif method == "POST" and url.path in ("/api/redetect", "/api/save", "/api/quit"):
                    length = int(self.headers.get("Content-Length") or 0)
                    body = json.loads(self.rfile.read(length) or b"{}")
                    if url.path == "/api/redetect":
                        self._json(
                            200, oracle.redetect(str(body.get("id")), body.get("values", {}))
                        )
                    elif url.path == "/api/save":
                        self._json(200, oracle.save(body.get("decisions", {})))
                    else:
                        self._json(200, {"stopping": True})
                        stop.set()
                else:
                    self._send(404, b"not found", "text/plain")
            except InputError as err:
                self._json(400, {"error": str(err)})
            except (ValueError, TypeError) as err:
                self._json(400, {"error": f"bad request: {err}"})
            except OSError as err:  # --out cannot be written: say so, keep serving
                self._json(500, {"error": f"cannot write: {err}"})

        def do_GET(self) -> None:  # noqa: N802 (http.server's name)
            self._route("GET")

        def do_POST(self) -> None:  # noqa: N802
            self._route("POST")

    return Handler


def serve(oracle: Oracle, host: str = "127.0.0.1", port: int = 0, announce=print) -> int:
    """Serve the page until Ctrl-C or the page's Done; the number of saves made."""
    token = secrets.token_urlsafe(24)
    stop = threading.Event()
    try:
        httpd = ThreadingHTTPServer((host, port), make_handler(oracle, token, stop))
    except OSError as err:
        raise InputError(
            f"cannot listen on {host}:{port}: {err.strerror or err}", "--port"
        ) from err
    httpd.daemon_threads = True
    shown = f"[{host}]" if ":" in host else host
    announce(f"http://{shown}:{httpd.server_address[1]}/?token={token}")
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.2})
    thread.daemon = True
    thread.start()
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        httpd.shutdown()
        httpd.server_close()
    return oracle.saved
