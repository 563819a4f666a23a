"""The annotation tool's local web server (stdlib ``http.server``): the page, its images, and a JSON API.

Routes: ``GET /`` the page; ``GET /image/<name>`` an image item; ``GET /frame?item=demo_N&t=K`` a rollout's
frame; ``GET /api/state``; ``POST /api/label`` ``{"item", "uv": [u, v] | null}`` or ``{"item", "frame": k | null}``;
``POST /api/cursor`` ``{"cursor"}``; ``POST /api/save``. Only items of the source can be read: any other path,
``..`` included, is refused with 403. It binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import io
import json
import logging
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, unquote, urlparse

import imageio.v3 as iio

from buds.errors import BudsError
from buds.real.annotation_page import PAGE
from buds.real.annotation_store import AnnotateConfig, AnnotationStore

log = logging.getLogger(__name__)


def _png(image) -> bytes:
    buf = io.BytesIO()
    iio.imwrite(buf, image, extension=".png")
    return buf.getvalue()


def make_handler(store: AnnotationStore, lock: threading.Lock):
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, fmt, *args):  # quiet: one line per request at debug level
            log.debug("annotate: " + fmt, *args)

        def _send(self, code: int, body: bytes, ctype: str) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, obj, code: int = 200) -> None:
            self._send(code, json.dumps(obj).encode(), "application/json")

        def do_GET(self):  # noqa: N802 - http.server's name
            url = urlparse(self.path)
            try:
                with lock:
                    if url.path == "/":
                        return self._send(200, PAGE.encode(), "text/html; charset=utf-8")
                    if url.path == "/api/state":
                        return self._json(store.state())
                    if url.path.startswith("/image/") and store.config.mode == "images":
                        return self._send(200, _png(store.image(unquote(url.path[len("/image/") :]))), "image/png")
                    if url.path == "/frame" and store.config.mode == "episodes":
                        q = parse_qs(url.query)
                        frames = store.frames(q["item"][0])
                        t = int(q.get("t", ["0"])[0])
                        if not 0 <= t < len(frames):
                            return self._json({"error": f"frame {t} outside 0..{len(frames) - 1}"}, 404)
                        return self._send(200, _png(frames[t]), "image/png")
            except PermissionError as exc:
                return self._json({"error": str(exc)}, 403)
            except (KeyError, ValueError) as exc:
                return self._json({"error": f"bad request: {exc}"}, 400)
            return self._json({"error": f"refused: {url.path} is not served here"}, 403)

        def do_POST(self):  # noqa: N802
            url = urlparse(self.path)
            try:
                body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))) or b"{}")
                with lock:
                    if url.path == "/api/label":
                        if store.config.mode == "images":
                            store.set_keypoint(body["item"], body.get("uv"))
                        else:
                            store.set_restab_frame(body["item"], body.get("frame"))
                        return self._json(store.state())
                    if url.path == "/api/cursor":
                        store.set_cursor(int(body["cursor"]))
                        return self._json(store.state())
                    if url.path == "/api/save":
                        return self._json({"written": store.save(), "out": str(store.config.out)})
            except PermissionError as exc:
                return self._json({"error": str(exc)}, 403)
            except (KeyError, ValueError, TypeError, BudsError) as exc:
                return self._json({"error": str(exc)}, 400)
            return self._json({"error": f"refused: {url.path} is not served here"}, 403)

    return Handler


class AnnotationServer:
    """The store behind a threaded HTTP server; ``url`` is where to point a browser.

    Use :meth:`serve_forever` (the command) or :meth:`start` / :meth:`stop` (a background thread, tests).
    """

    def __init__(self, config: AnnotateConfig):
        self.store = AnnotationStore(config)
        self.httpd = ThreadingHTTPServer((config.host, config.port), make_handler(self.store, threading.Lock()))
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}/"

    def serve_forever(self) -> None:
        self.httpd.serve_forever()

    def start(self) -> AnnotationServer:
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
