#!/usr/bin/env python3
"""A fake Misty II for tests: its REST API (POST /api/tts/speak, /api/tts/stop,
/api/images/display, /api/audio/play, /api/head, /api/arms/set) and its WebSocket event server
(ws://HOST/pubsub), as Misty's REST API reference documents them. Each call's method, content
type and body fields (names, types, ranges) are checked; a speak with an UtteranceId raises
TextToSpeechComplete for its subscribers when the line has been said: len(Text) /
--chars-per-second seconds after the previous line ended (Misty queues her speech). A stop (or
a speak with Flush) ends what is being said and queued: its TextToSpeechComplete comes at once,
with interrupted true.

  fake_misty.py --port-file FILE [--log FILE] [--chars-per-second N] [--no-websocket]
                [--no-events] [--fail|--delay|--stall|--drop ...]   (robot_peer.py)
"""

import base64
import hashlib
import json
import os
import socket
import struct
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robot_peer  # noqa: E402

NUM = (int, float)
# name -> (types, required, lo, hi), from the REST API reference.
API = {
    "/api/tts/speak": {"Text": ((str,), True, None, None), "Flush": ((bool,), False, None, None),
                       "UtteranceId": ((str,), False, None, None)},
    "/api/tts/stop": {},  # no parameters
    "/api/images/display": {"FileName": ((str,), True, None, None), "TimeoutSeconds": (NUM, False, 0, 1e9),
                            "Alpha": (NUM, False, 0, 1)},
    "/api/audio/play": {"AssetId": ((str,), False, None, None), "FileName": ((str,), False, None, None),
                        "Volume": ((int,), False, 0, 100)},
    "/api/head": {"Pitch": (NUM, False, -5, 5), "Roll": (NUM, False, -5, 5), "Yaw": (NUM, False, -5, 5),
                  "Velocity": (NUM, False, 0, 10)},
    "/api/arms/set": {"LeftArmPosition": (NUM, False, 0, 10), "RightArmPosition": (NUM, False, 0, 10),
                      "LeftArmVelocity": (NUM, False, 0, 100), "RightArmVelocity": (NUM, False, 0, 100)},
}
EVENT_TYPES = {"TextToSpeechComplete", "AudioPlayComplete", "TimeOfFlight", "TouchSensor", "BumpSensor",
               "ActuatorPosition", "SelfState", "FaceRecognition", "KeyPhraseRecognized", "VoiceRecord"}
WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"


class Misty(robot_peer.Peer):
    def __init__(self, args):
        super().__init__(args)
        self.speaking_until = 0.0
        self.subscribers = []  # (connection, lock, event name)
        self.pending = []      # timers of completions not raised yet

    def stop_speaking(self, now):
        """Ends the line being said and the queued ones, each with an interrupted completion;
        how many there were."""
        with self.lock:
            stopped = [uid for timer, uid in self.pending if not timer.finished.is_set()]
            for timer, _ in self.pending:
                timer.cancel()
            self.pending = []
            self.speaking_until = now
        for uid in stopped:
            threading.Thread(target=self.raise_event, args=(uid, True)).start()
        return len(stopped)

    def raise_event(self, utterance_id, interrupted=False):
        message = {"error": False, "interrupted": interrupted, "utteranceId": utterance_id}
        sent = time.time()  # logged as the event's time: taken before it is sent
        with self.lock:
            targets = [s for s in self.subscribers if s[3] == "TextToSpeechComplete"]
        for conn, lock, name, _ in targets:
            send_frame(conn, lock, json.dumps({"eventName": name, "message": message}))
        self.log({"ws": "event", "type": "TextToSpeechComplete", "message": message, "subscribers": len(targets),
                  "t": sent})


def read_exact(conn, n):
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


def read_frame(conn):
    b0, b1 = read_exact(conn, 2)
    opcode = b0 & 0x0F
    length = b1 & 0x7F
    if length == 126:
        length = struct.unpack(">H", read_exact(conn, 2))[0]
    elif length == 127:
        length = struct.unpack(">Q", read_exact(conn, 8))[0]
    masked = bool(b1 & 0x80)
    mask = read_exact(conn, 4) if masked else b"\0\0\0\0"
    payload = bytearray(read_exact(conn, length))
    for i in range(len(payload)):
        payload[i] ^= mask[i % 4]
    return opcode, bytes(payload), masked


def send_frame(conn, lock, text, opcode=0x1):
    data = text.encode() if isinstance(text, str) else text
    header = bytes([0x80 | opcode])
    if len(data) < 126:
        header += bytes([len(data)])
    elif len(data) < 65536:
        header += bytes([126]) + struct.pack(">H", len(data))
    else:
        header += bytes([127]) + struct.pack(">Q", len(data))
    with lock:
        try:
            conn.sendall(header + data)
        except OSError:
            pass


class Handler(robot_peer.Handler):
    def check(self, method, path, query, body, record):
        problems = []
        if path not in API:
            return [f"no such endpoint: {method} {path}"], (404, {}, 0)
        if method != "POST":
            problems.append(f"{path} takes POST, got {method}")
        if query:
            problems.append(f"{path} takes its values in a JSON body, got a query {query}")
        if (record["content_type"] or "").split(";")[0].strip() != "application/json":
            problems.append(f"Content-Type must be application/json, got {record['content_type']}")
        if path != "/api/tts/stop" or body is not None:  # a stop may come without a body
            robot_peer.check_fields(body, API[path], problems)
        if path == "/api/audio/play" and isinstance(body, dict) and not ("AssetId" in body or "FileName" in body):
            problems.append("one of AssetId and FileName is required")
        if path in ("/api/head", "/api/arms/set") and isinstance(body, dict) and not body:
            problems.append(f"{path} without a position moves nothing")
        ok = {"result": True, "status": "Success"}
        peer = self.peer
        now = time.time()
        if not problems and path == "/api/tts/stop":
            record["stopped"] = peer.stop_speaking(now)
        if problems or path != "/api/tts/speak":
            return problems, (200, ok, 0)
        seconds = peer.speech_seconds(body["Text"])
        if body.get("Flush"):
            record["stopped"] = peer.stop_speaking(now)
        with peer.lock:
            start = max(now, peer.speaking_until)
            peer.speaking_until = start + seconds
            done_in = peer.speaking_until - now
        record["speech_s"] = round(seconds, 3)
        uid = body.get("UtteranceId")
        if uid and not peer.args.no_events:
            timer = threading.Timer(done_in, peer.raise_event, args=(uid,))
            timer.daemon = True
            with peer.lock:
                peer.pending.append((timer, uid))
            timer.start()
        return problems, (200, ok, 0)

    def refusal(self, message):
        return {"result": None, "status": "Failed", "error": message}

    def upgrade(self, path):
        peer = self.peer
        key = self.headers.get("Sec-WebSocket-Key")
        if path != "/pubsub" or peer.args.no_websocket or not key:
            peer.log({"ws": "refused", "path": path})
            self.send_response(404)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        accept = base64.b64encode(hashlib.sha1((key + WS_GUID).encode()).digest()).decode()
        self.send_response(101)
        self.send_header("Upgrade", "websocket")
        self.send_header("Connection", "Upgrade")
        self.send_header("Sec-WebSocket-Accept", accept)
        self.end_headers()
        self.wfile.flush()
        conn = self.connection
        lock = threading.Lock()
        peer.log({"ws": "open", "path": path})
        mine = []
        try:
            while True:
                opcode, payload, masked = read_frame(conn)
                if opcode == 0x8:
                    send_frame(conn, lock, payload[:2], 0x8)
                    break
                if opcode == 0x9:
                    send_frame(conn, lock, payload, 0xA)
                    continue
                if opcode != 0x1:
                    continue
                problems = [] if masked else ["a client's frames must be masked"]
                try:
                    msg = json.loads(payload)
                except ValueError:
                    msg = payload.decode("utf-8", "replace")
                    problems.append("not JSON")
                if isinstance(msg, dict):
                    op = msg.get("Operation")
                    if op == "subscribe":
                        robot_peer.check_fields(msg, {
                            "Operation": ((str,), True, None, None), "Type": ((str,), True, None, None),
                            "DebounceMs": ((int,), False, 0, 1e9), "EventName": ((str,), True, None, None),
                            "Message": ((str,), False, None, None), "ReturnProperty": ((str, type(None)), False, None, None),
                            "EventConditions": ((dict, list), False, None, None)}, problems)
                        if msg.get("Type") not in EVENT_TYPES:
                            problems.append(f"unknown event type {msg.get('Type')}")
                        if not problems:
                            entry = (conn, lock, msg["EventName"], msg["Type"])
                            mine.append(entry)
                            with peer.lock:
                                peer.subscribers.append(entry)
                            send_frame(conn, lock, json.dumps(
                                {"eventName": msg["EventName"],
                                 "message": f"Registration Status: API event registered: {msg['EventName']}"}))
                    elif op == "unsubscribe":
                        with peer.lock:
                            peer.subscribers = [s for s in peer.subscribers if s[2] != msg.get("EventName")]
                    else:
                        problems.append(f"unknown Operation {op}")
                peer.log({"ws": "message", "body": msg, "problems": problems})
        except (ConnectionError, OSError):
            pass
        finally:
            with peer.lock:
                peer.subscribers = [s for s in peer.subscribers if s not in mine]
            peer.log({"ws": "closed"})
            self.close_connection = True


def main():
    def extra(parser):
        parser.add_argument("--no-websocket", action="store_true", help="refuse the WebSocket (404)")
        parser.add_argument("--no-events", action="store_true", help="never raise TextToSpeechComplete")
    args = robot_peer.arguments(__doc__, extra)
    robot_peer.serve(Misty(args), Handler)


if __name__ == "__main__":
    main()
