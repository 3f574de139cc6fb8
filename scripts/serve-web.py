#!/usr/bin/env python3
"""Serve the browser demo (www/) with its precompressed files.

A request for X is answered with X.br (Content-Encoding: br) or X.gz (gzip) when that file exists
and the client accepts the encoding, else with X itself; the content type is always X's
(application/wasm for the wasm, so the browser compiles it while it downloads). Standard library
only. Usage: python3 scripts/serve-web.py [--port 8000] [--dir www] [--bind 127.0.0.1]
"""

import argparse
import functools
import http.server
import io
import os

ENCODINGS = (("br", ".br"), ("gzip", ".gz"))


class Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {
        **http.server.SimpleHTTPRequestHandler.extensions_map,
        ".wasm": "application/wasm",
        ".js": "text/javascript",
        ".mjs": "text/javascript",
        ".onnx": "application/octet-stream",
        ".mcap": "application/octet-stream",
    }

    def send_head(self):
        path = self.translate_path(self.path)
        accepted = {e.split(";")[0].strip() for e in self.headers.get("Accept-Encoding", "").split(",")}
        if os.path.isfile(path):
            for name, suffix in ENCODINGS:
                if name in accepted and os.path.isfile(path + suffix):
                    with open(path + suffix, "rb") as f:
                        body = f.read()
                    self.send_response(200)
                    self.send_header("Content-Type", self.guess_type(path))
                    self.send_header("Content-Encoding", name)
                    self.send_header("Content-Length", str(len(body)))
                    self.send_header("Vary", "Accept-Encoding")
                    self.end_headers()
                    return io.BytesIO(body)
        return super().send_head()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--dir", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "www"))
    ap.add_argument("--bind", default="127.0.0.1")
    args = ap.parse_args()
    handler = functools.partial(Handler, directory=os.path.abspath(args.dir))
    with http.server.ThreadingHTTPServer((args.bind, args.port), handler) as httpd:
        print(f"serving {os.path.abspath(args.dir)} on http://{args.bind}:{args.port}/")
        httpd.serve_forever()


if __name__ == "__main__":
    main()
