"""What the fake robots (fake_misty.py, fake_furhat.py) share: an HTTP server on 127.0.0.1
that writes its port to --port-file once it answers, logs every call as one JSON line (to
stdout, or --log FILE), checks each call against the robot's documented API (the peer's
`check` returns the problems found; a call with problems is answered 400), and plays the
faults a test asks for, per path and from the Nth call of that path on:

  --fail PATH=STATUS[@N]   answer STATUS (500, 503, ...) instead
  --delay PATH=MS[@N]      answer MS milliseconds late
  --stall PATH[@N]         read the request and never answer (the connection stays open)
  --drop PATH[@N]          close the connection without an answer

The PROGRAM --port-file FILE [options] contract is the one of docs/robots.md's fake peers.
"""

import argparse
import http.server
import json
import os
import socket
import sys
import threading
import time
import urllib.parse


def parse_rule(text, with_value):
    """'PATH=VALUE@N' -> (path, value, n); VALUE only when with_value."""
    from_call = 1
    if "@" in text:
        text, n = text.rsplit("@", 1)
        from_call = int(n)
    value = None
    if with_value:
        if "=" not in text:
            raise argparse.ArgumentTypeError(f"expected PATH=VALUE[@N], got {text!r}")
        text, value = text.split("=", 1)
        value = int(value)
    if not text.startswith("/"):
        raise argparse.ArgumentTypeError(f"a path starts with '/', got {text!r}")
    return text, value, from_call


def arguments(description, extra=None):
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--port-file", required=True, help="where the port is written once the server answers")
    parser.add_argument("--log", help="JSON lines of the calls (default: stdout)")
    parser.add_argument("--chars-per-second", type=float, default=15.0,
                        help="how fast the robot speaks: a line takes len(text) / this seconds")
    parser.add_argument("--fail", action="append", default=[], type=lambda t: parse_rule(t, True))
    parser.add_argument("--delay", action="append", default=[], type=lambda t: parse_rule(t, True))
    parser.add_argument("--stall", action="append", default=[], type=lambda t: parse_rule(t, False))
    parser.add_argument("--drop", action="append", default=[], type=lambda t: parse_rule(t, False))
    if extra:
        extra(parser)
    return parser.parse_args()


class Peer:
    """One fake robot: the log, the faults, and the count of calls per path."""

    def __init__(self, args):
        self.args = args
        self.lock = threading.Lock()
        self.calls = {}
        self.out = open(args.log, "a", buffering=1) if args.log else sys.stdout

    def log(self, record):
        record.setdefault("t", time.time())
        line = json.dumps(record, sort_keys=True)
        with self.lock:
            self.out.write(line + "\n")
            self.out.flush()

    def count(self, path):
        with self.lock:
            self.calls[path] = self.calls.get(path, 0) + 1
            return self.calls[path]

    def fault(self, path, n):
        """The fault for the nth call of path: (kind, value) or None."""
        for kind in ("stall", "drop", "fail", "delay"):
            for rule_path, value, from_call in getattr(self.args, kind):
                if rule_path == path and n >= from_call:
                    return kind, value
        return None

    def speech_seconds(self, text):
        return len(text) / self.args.chars_per_second


def query_of(target):
    parsed = urllib.parse.urlsplit(target)
    pairs = urllib.parse.parse_qsl(parsed.query, keep_blank_values=True)
    query = {}
    for k, v in pairs:
        query.setdefault(k, []).append(v)
    return parsed.path, {k: v[0] if len(v) == 1 else v for k, v in query.items()}


class Handler(http.server.BaseHTTPRequestHandler):
    """Subclasses set `peer` and implement check(method, path, query, body) -> (problems, reply)
    where reply is (status, json_body, delay_seconds); upgrade(path) handles a WebSocket."""

    protocol_version = "HTTP/1.1"
    peer = None

    def setup(self):
        super().setup()
        # The headers and the body go out as two writes: with Nagle's algorithm the second
        # waits for the client's delayed ACK of the first, 40 ms a call, a robot's figure no more.
        self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def log_message(self, *args):  # the JSON log says it all
        pass

    def do_GET(self):
        self.handle_call("GET")

    def do_POST(self):
        self.handle_call("POST")

    def do_PUT(self):
        self.handle_call("PUT")

    def do_DELETE(self):
        self.handle_call("DELETE")

    def handle_call(self, method):
        path, query = query_of(self.path)
        if self.headers.get("Upgrade", "").lower() == "websocket":
            return self.upgrade(path)
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length) if length else b""
        text = raw.decode("utf-8", "replace")
        body = None
        if text:
            try:
                body = json.loads(text)
            except ValueError:
                body = text
        record = {"method": method, "path": path, "query": query, "body": body,
                  "content_type": self.headers.get("Content-Type")}
        n = self.peer.count(path)
        record["n"] = n
        fault = self.peer.fault(path, n)
        if fault and fault[0] == "stall":
            record["status"] = "stalled"
            self.peer.log(record)
            threading.Event().wait()  # until the peer is killed
        if fault and fault[0] == "drop":
            record["status"] = "dropped"
            self.peer.log(record)
            self.close_connection = True
            try:
                self.connection.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            return
        problems, (status, reply, delay) = self.check(method, path, query, body, record)
        record["problems"] = problems
        if problems:
            status, reply, delay = 400, self.refusal("; ".join(problems)), 0
        if fault and fault[0] == "fail":
            status, reply = fault[1], self.refusal(f"fault injected: {fault[1]}")
        if fault and fault[0] == "delay":
            delay += fault[1] / 1000.0
        record["status"] = status
        record["delay_s"] = round(delay, 3)
        self.peer.log(record)
        if delay > 0:
            self.pause(delay, path, query, record)
        data = json.dumps(reply).encode()
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
        except OSError:  # the client gave up on the call (a line it stopped): nothing to answer
            self.close_connection = True

    def pause(self, seconds, path, query, record):
        """Waits before the answer; a robot whose speech can be stopped waits less."""
        time.sleep(seconds)

    def upgrade(self, path):
        self.send_error(404)

    def refusal(self, message):
        return {"error": message}


def serve(peer, handler_class):
    handler_class.peer = peer
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler_class)
    server.daemon_threads = True
    port = server.server_address[1]
    # Written whole, then renamed: a reader never sees half a port.
    tmp = peer.args.port_file + ".tmp"
    with open(tmp, "w") as f:
        f.write(f"{port}\n")
    os.replace(tmp, peer.args.port_file)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass


def check_fields(body, spec, problems):
    """spec: name -> (types, required, lo, hi). Unknown and missing fields, wrong types and
    values out of range become problems."""
    if not isinstance(body, dict):
        problems.append(f"the body must be a JSON object, got {json.dumps(body)}")
        return
    for name in body:
        if name not in spec:
            problems.append(f"unknown field {name} (documented: {', '.join(spec)})")
    for name, (types, required, lo, hi) in spec.items():
        if name not in body:
            if required:
                problems.append(f"missing field {name}")
            continue
        value = body[name]
        if isinstance(value, bool) and bool not in types:
            problems.append(f"{name}: expected {'/'.join(t.__name__ for t in types)}, got {json.dumps(value)}")
        elif not isinstance(value, types):
            problems.append(f"{name}: expected {'/'.join(t.__name__ for t in types)}, got {json.dumps(value)}")
        elif lo is not None and not (lo <= value <= hi):
            problems.append(f"{name}: {value} is outside [{lo}, {hi}]")
