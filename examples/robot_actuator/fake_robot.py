#!/usr/bin/env python3
"""A stand-in for a robot that speaks example.line_robot's line protocol, to try the example
without hardware and to test it: the fake peer of docs/robots.md's contract.

    python3 fake_robot.py --port-file FILE [--ms-per-word N] [--log FILE] [--silent] [--fail TEXT]

It listens on 127.0.0.1 on a free port, writes that port to FILE once it accepts connections
(written whole: a reader never sees half of it), and serves until it is killed. Each line it
gets ({"id", "say", "emotion", "gesture"}) is logged as one JSON line to stdout (or --log
FILE), then "said" (it waits N ms per word, as a robot's voice takes time) and answered with
{"done": id}. --silent never answers (a robot that hangs); --fail TEXT answers every line
with {"id": id, "error": TEXT} (a robot that cannot speak).
"""
import argparse
import json
import os
import socket
import sys
import threading
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port-file", required=True, help="where to write the port once ready")
    parser.add_argument("--ms-per-word", type=float, default=0.0, help="speaking time per word")
    parser.add_argument("--log", help="log file (default: stdout)")
    parser.add_argument("--silent", action="store_true", help="never answer")
    parser.add_argument("--fail", help="answer every line with this error")
    args = parser.parse_args()

    log = open(args.log, "a", encoding="utf-8") if args.log else sys.stdout
    log_lock = threading.Lock()

    def serve(conn):
        with conn, conn.makefile("rb") as lines:
            for raw in lines:
                try:
                    call = json.loads(raw)
                except ValueError:
                    call = {"not_json": raw.decode("utf-8", "replace")}
                with log_lock:
                    log.write(json.dumps(call) + "\n")
                    log.flush()
                if args.silent or not isinstance(call, dict):
                    continue
                if args.fail is not None:
                    answer = {"id": call.get("id"), "error": args.fail}
                else:
                    words = len(str(call.get("say", "")).split())
                    time.sleep(words * args.ms_per_word / 1000.0)
                    answer = {"done": call.get("id")}
                conn.sendall((json.dumps(answer) + "\n").encode("utf-8"))

    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    # Ready: the port goes into the file by a rename, so it appears whole.
    partial = args.port_file + ".partial"
    with open(partial, "w", encoding="utf-8") as f:
        f.write("%d\n" % server.getsockname()[1])
    os.replace(partial, args.port_file)
    while True:
        conn, _ = server.accept()
        threading.Thread(target=serve, args=(conn,), daemon=True).start()


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        pass
