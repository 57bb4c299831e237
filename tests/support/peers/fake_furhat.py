#!/usr/bin/env python3
"""A fake Furhat for tests: its Remote API as the API reference documents it (every value in
the query): POST /furhat/say (text or url; blocking, lipsync, abort), POST /furhat/gesture
(name or a GestureDefinition body; blocking), POST /furhat/attend (one of user = CLOSEST,
OTHER or RANDOM, userid, location = x,y,z), POST /furhat/say/stop, GET /furhat/gestures and
GET /furhat. A blocking say answers when the line has been said: len(text) / --chars-per-second
seconds later, or at once when POST /furhat/say/stop (or a say with abort=true) stops it, which
is logged as {"say_stopped": text, "by": path, "after_s": ...}. A gesture the robot does not
have is answered 400, as the API says for wrong parameters.

  fake_furhat.py --port-file FILE [--log FILE] [--chars-per-second N] [--gestures A,B,...]
                 [--without A,B,...] [--fail|--delay|--stall|--drop ...]   (robot_peer.py)
"""

import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robot_peer  # noqa: E402

# Furhat's built-in gestures (furhatos.gestures.Gestures).
BUILT_IN = ["BigSmile", "Blink", "BrowFrown", "BrowRaise", "CloseEyes", "ExpressAnger", "ExpressDisgust",
            "ExpressFear", "ExpressSad", "GazeAway", "Nod", "Oh", "OpenEyes", "Roll", "Shake", "Smile",
            "Surprise", "Thoughtful", "Wink"]
BOOL = {"true", "false"}
# path -> (method, query parameters it takes)
API = {
    "/furhat": ("GET", set()),
    "/furhat/gestures": ("GET", set()),
    "/furhat/say": ("POST", {"text", "url", "blocking", "lipsync", "abort"}),
    "/furhat/say/stop": ("POST", set()),
    "/furhat/gesture": ("POST", {"name", "blocking"}),
    "/furhat/attend": ("POST", {"user", "userid", "location"}),
    "/furhat/led": ("POST", {"red", "green", "blue"}),
}


class Furhat(robot_peer.Peer):
    def __init__(self, args):
        super().__init__(args)
        self.speaking = set()  # a threading.Event per blocking say being said
        self.speech_lock = threading.Lock()

    def gestures(self):
        names = self.args.gestures.split(",") if self.args.gestures else BUILT_IN
        left_out = set(self.args.without.split(",")) if self.args.without else set()
        return [g for g in names if g not in left_out]


class Handler(robot_peer.Handler):
    def pause(self, seconds, path, query, record):
        if path != "/furhat/say" or "speech_s" not in record:
            return super().pause(seconds, path, query, record)
        peer = self.peer
        stopped = threading.Event()
        with peer.speech_lock:
            peer.speaking.add(stopped)
        began = time.time()
        try:
            if stopped.wait(seconds):
                peer.log({"say_stopped": query.get("text"), "by": getattr(stopped, "by", ""),
                          "after_s": round(time.time() - began, 3)})
        finally:
            with peer.speech_lock:
                peer.speaking.discard(stopped)

    def check(self, method, path, query, body, record):
        ok = {"success": True, "message": ""}
        if path not in API:
            return [f"no such endpoint: {method} {path}"], (404, {}, 0)
        want, params = API[path]
        problems = []
        if method != want:
            problems.append(f"{path} takes {want}, got {method}")
        for name, value in query.items():
            if name not in params:
                problems.append(f"unknown query parameter {name} (documented: {', '.join(sorted(params)) or 'none'})")
            if isinstance(value, list):
                problems.append(f"{name} given {len(value)} times")
        for name in ("blocking", "lipsync", "abort"):
            if name in query and query[name] not in BOOL:
                problems.append(f"{name}: expected true or false, got {query[name]!r}")
        if body is not None and path != "/furhat/gesture":
            problems.append(f"{path} takes its values in the query, got a body {body!r}")
        gestures = self.peer.gestures()
        delay = 0
        if path == "/furhat/gestures":
            return problems, (200, [{"name": g, "duration": 1.0} for g in gestures], 0)
        if path == "/furhat":
            return problems, (200, {"success": True, "message": "hello world"}, 0)
        if path == "/furhat/say/stop" and not problems:
            record["stopped"] = self.stop_all(path)
        if path == "/furhat/say":
            if query.get("abort") == "true" and not problems:
                record["stopped"] = self.stop_all("/furhat/say?abort=true")
            text = query.get("text")
            if not text and not query.get("url"):
                problems.append("say needs text or url")
            if text and query.get("blocking") == "true":
                delay = self.peer.speech_seconds(text)
                record["speech_s"] = round(delay, 3)
        if path == "/furhat/gesture":
            name = query.get("name")
            if name is None and not isinstance(body, dict):
                problems.append("gesture needs a name or a GestureDefinition body")
            if isinstance(name, str) and name not in gestures:
                return problems, (400, {"success": False, "message": f"gesture {name} not found"}, 0)
        if path == "/furhat/attend":
            given = [k for k in ("user", "userid", "location") if k in query]
            if len(given) != 1:
                problems.append(f"attend takes one of user, userid, location; got {given or 'none'}")
            if "user" in query and query["user"] not in ("CLOSEST", "OTHER", "RANDOM"):
                problems.append(f"user: expected CLOSEST, OTHER or RANDOM, got {query['user']!r}")
            if "location" in query:
                try:
                    if len([float(x) for x in query["location"].split(",")]) != 3:
                        raise ValueError
                except ValueError:
                    problems.append(f"location: expected x,y,z, got {query['location']!r}")
        return problems, (200, ok, delay)

    def stop_all(self, by):
        """Ends every blocking say being said; how many there were."""
        with self.peer.speech_lock:
            for said in self.peer.speaking:
                said.by = by
                said.set()
            return len(self.peer.speaking)

    def refusal(self, message):
        return {"success": False, "message": message}


def main():
    def extra(parser):
        parser.add_argument("--gestures", default="", help="the robot's gestures, comma-separated (default: built-in)")
        parser.add_argument("--without", default="", help="gestures the robot lacks (left out of the list), comma-separated")
    args = robot_peer.arguments(__doc__, extra)
    robot_peer.serve(Furhat(args), Handler)


if __name__ == "__main__":
    main()
