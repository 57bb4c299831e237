#!/usr/bin/python3
"""A fake QTrobot for tests: a rospy node that plays the robot's side of its ROS 1 interface.

    /usr/bin/python3 fake_qtrobot.py --port-file FILE [--log FILE] [options]

Serves /qt_robot/behavior/talkText and /qt_robot/speech/say (answering after --ms-per-char
milliseconds per character of the text, as a robot answers when it has said the line),
/qt_robot/audio/play (a WAV file on this PC: answered when its duration, times
--audio-time-scale, has passed; status false for a file that is missing or not a WAV, or for
every call with --audio-play refuse; no answer at all with --audio-play hang),
/qt_robot/speech/config and /qt_gesture_controller/gesture_list; records what arrives on
/qt_robot/emotion/show and /qt_robot/gesture/play; publishes --camera (a binary PPM or PGM
file) on /camera/color/image_raw as sensor_msgs/Image in --encoding. The master is
$ROS_MASTER_URI (or --master); with --roscore the fake starts its own `roscore -p PORT` on a
free loopback port first, and stops it when it is stopped (SIGTERM or SIGINT). When the node
is registered and serving, it writes the master's URI to FILE (for
`--set robot.master_uri=URI`). Every call and message it gets is one JSON line on stdout (or
--log).

A restarted master knows no node: the fake watches the master and registers its services,
subscriptions and publications again when it comes back, as a robot's nodes would have to.

The service types are generated at start with Debian's genpy from the .srv files that
actuator.qtrobot declares (--srv-dir), so the fake and the plugin share one declaration.
Runs under /usr/bin/python3, whose modules are Debian's rospy.
"""

import argparse
import array
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import wave
import xmlrpc.client

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_SRV_DIR = os.path.join(HERE, "..", "..", "..", "plugins", "actuator", "qtrobot", "srv")


def start_roscore(log_dir):
    """roscore on a free loopback port; (process, URI) once the master accepts connections."""
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    env = dict(os.environ, ROS_IP="127.0.0.1", ROS_HOME=os.path.join(log_dir, "ros_home"))
    env.pop("ROS_HOSTNAME", None)
    core = subprocess.Popen(["/usr/bin/python3", "/usr/bin/roscore", "-p", str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(600):
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return core, "http://127.0.0.1:%d" % port
        if core.poll() is not None:
            break
        time.sleep(0.05)
    core.kill()
    raise SystemExit("roscore -p %d did not start" % port)


def generate_services(srv_dir, out_dir):
    """Python modules for each package folder of .srv files, importable from out_dir."""
    from genpy.generator import SrvGenerator
    from genpy.generate_initpy import write_modules

    for package in sorted(os.listdir(srv_dir)):
        folder = os.path.join(srv_dir, package)
        files = sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".srv"))
        if not files:
            continue
        target = os.path.join(out_dir, package, "srv")
        os.makedirs(target, exist_ok=True)
        if SrvGenerator().generate_messages(package, files, target, {}) != 0:
            raise SystemExit("genpy could not generate the services of " + folder)
        write_modules(target)
        open(os.path.join(out_dir, package, "__init__.py"), "w").close()
    sys.path.insert(0, out_dir)


def read_netpbm(path):
    """(width, height, channels, pixels) of a binary PPM (P6) or PGM (P5) file."""
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    magic, width, height, maxval = fields[0], int(fields[1]), int(fields[2]), int(fields[3])
    if magic not in (b"P6", b"P5") or maxval != 255:
        raise SystemExit(path + ": not an 8-bit binary PPM or PGM")
    channels = 3 if magic == b"P6" else 1
    pixels = data[pos + 1:pos + 1 + width * height * channels]
    return width, height, channels, pixels


def image_rows(width, height, channels, pixels, encoding, padding):
    """The pixels as `encoding` rows of width*bpp bytes plus `padding` bytes each; the step."""
    rows = []
    for y in range(height):
        row = pixels[y * width * channels:(y + 1) * width * channels]
        if encoding == "mono8":
            if channels == 3:  # ITU-R 601 luma, as OpenCV's RGB->gray
                row = bytes((299 * row[i] + 587 * row[i + 1] + 114 * row[i + 2] + 500) // 1000
                            for i in range(0, len(row), 3))
        else:
            if channels == 1:
                row = bytes(b for v in row for b in (v, v, v))
            if encoding == "bgr8":
                swapped = bytearray(row)
                swapped[0::3], swapped[2::3] = row[2::3], row[0::3]
                row = bytes(swapped)
        rows.append(row + b"\x00" * padding)
    return b"".join(rows), len(rows[0]) if rows else 0


def wav_rms(data, width):
    """The root mean square of 16-bit samples, as a fraction of full scale (None: another width)."""
    if width != 2 or not data:
        return None
    samples = array.array("h", data)
    if sys.byteorder == "big":
        samples.byteswap()
    return math.sqrt(sum(x * x for x in samples) / len(samples)) / 32768.0


class FakeQTrobot:
    def __init__(self, args, out):
        import rospy
        from std_msgs.msg import String
        from qt_robot_interface.srv import audio_play, behavior_talk_text, speech_say, speech_config
        from qt_gesture_controller.srv import gesture_list

        self.rospy, self.args, self.out = rospy, args, out
        self.lock = threading.Lock()
        self.services, self.subscribers, self.publishers = [], [], []
        rospy.init_node("qtrobot_fake", anonymous=False, disable_signals=True)
        self.services.append(rospy.Service("/qt_robot/behavior/talkText", behavior_talk_text,
                                           lambda r: self.talk("talkText", r.message)))
        self.services.append(rospy.Service("/qt_robot/speech/say", speech_say,
                                           lambda r: self.talk("say", r.message)))
        self.services.append(rospy.Service("/qt_robot/audio/play", audio_play, self.audio_play))
        self.services.append(rospy.Service("/qt_robot/speech/config", speech_config, self.speech_config))
        if args.gestures is not None:
            self.services.append(rospy.Service("/qt_gesture_controller/gesture_list", gesture_list,
                                               self.gesture_list))
        self.subscribers.append(rospy.Subscriber("/qt_robot/emotion/show", String,
                                                 lambda m: self.log(topic="emotion", data=m.data)))
        self.subscribers.append(rospy.Subscriber("/qt_robot/gesture/play", String,
                                                 lambda m: self.log(topic="gesture", data=m.data)))
        self.camera = None
        if args.camera:
            from sensor_msgs.msg import Image
            width, height, channels, pixels = read_netpbm(args.camera)
            image = Image()
            image.height, image.width, image.encoding, image.is_bigendian = height, width, args.encoding, 0
            if args.encoding in ("rgb8", "bgr8", "mono8"):
                image.data, image.step = image_rows(width, height, channels, pixels, args.encoding, args.padding)
            else:  # an encoding the consumer should refuse: the bytes do not matter
                image.data, image.step = pixels, width * channels
            self.image = image
            self.camera = rospy.Publisher("/camera/color/image_raw", Image, queue_size=2)
            self.publishers.append(self.camera)
            threading.Thread(target=self.publish_frames, daemon=True).start()

    def log(self, **entry):
        entry["t"] = time.time()
        with self.lock:
            self.out.write(json.dumps(entry) + "\n")
            self.out.flush()

    def talk(self, service, text):
        self.log(call=service, phase="start", message=text)
        time.sleep(self.args.ms_per_char * len(text) / 1000.0)
        self.log(call=service, phase="done", message=text)
        return True

    def audio_play(self, req):
        """Plays filepath/filename as the robot would: answers when the audio has been heard."""
        # An empty filepath is the robot's own audio folder (--audio-folder here).
        folder = req.filepath or self.args.audio_folder
        call = dict(call="audio_play", filename=req.filename, filepath=req.filepath)
        try:
            with wave.open(os.path.join(folder, req.filename), "rb") as w:
                rate, channels, width, frames = w.getframerate(), w.getnchannels(), w.getsampwidth(), w.getnframes()
                data = w.readframes(frames)
        except (OSError, EOFError, wave.Error) as e:
            self.log(phase="refused", error="%s: %s" % (type(e).__name__, e), **call)
            return False
        duration = frames / float(rate) if rate else 0.0
        self.log(phase="start", duration=duration, rate=rate, channels=channels, sample_bytes=width,
                 rms=wav_rms(data, width), **call)
        if self.args.audio_play == "refuse":
            self.log(phase="refused", error="--audio-play refuse", **call)
            return False
        if self.args.audio_play == "hang":
            while not self.rospy.is_shutdown():
                time.sleep(0.1)
            return False
        time.sleep(duration * self.args.audio_time_scale)
        self.log(phase="done", duration=duration, **call)
        return True

    def speech_config(self, req):
        self.log(call="speech_config", language=req.language, pitch=req.pitch, speed=req.speed)
        return True

    def gesture_list(self, req):
        self.log(call="gesture_list")
        return [self.args.gestures.split(",") if self.args.gestures else [], True]

    def publish_frames(self):
        seq = 0
        while not self.rospy.is_shutdown():
            seq += 1
            self.image.header.seq = seq
            self.image.header.stamp = self.rospy.Time.now()
            self.image.header.frame_id = "camera_color_optical_frame"
            self.camera.publish(self.image)
            self.log(topic="camera", seq=seq, encoding=self.image.encoding)
            time.sleep(1.0 / self.args.camera_hz)

    def register_again(self):
        """Tells a restarted master about every service, subscription and publication."""
        import rosgraph
        master = rosgraph.Master(self.rospy.get_name())
        caller_api = self.rospy.get_node_uri()
        for s in self.services:
            master.registerService(s.resolved_name, s.uri, caller_api)
        node = xmlrpc.client.ServerProxy(caller_api)
        for sub in self.subscribers:
            publishers = master.registerSubscriber(sub.resolved_name, sub.type, caller_api)
            # What the master would have sent: the topic's publishers, to connect to.
            node.publisherUpdate("/master", sub.resolved_name, publishers)
        for pub in self.publishers:
            master.registerPublisher(pub.resolved_name, pub.type, caller_api)

    def watch_master(self):
        import rosgraph
        master = rosgraph.Master(self.rospy.get_name())
        up = True
        while not self.rospy.is_shutdown():
            time.sleep(0.2)
            try:
                master.getPid()
                now_up = True
            except Exception:
                now_up = False
            if now_up and not up:
                try:
                    self.register_again()
                except Exception as e:  # the master went again: the next round retries
                    self.log(event="register_again_failed", error=str(e))
                    continue
                self.log(event="master_back")
            elif up and not now_up:
                self.log(event="master_lost")
            up = now_up


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--port-file", required=True, help="written with the master's URI when serving")
    parser.add_argument("--log", help="JSON lines of calls and messages (default: stdout)")
    parser.add_argument("--master", help="the ROS master (default: $ROS_MASTER_URI)")
    parser.add_argument("--roscore", action="store_true", help="start a roscore of its own on a free port")
    parser.add_argument("--srv-dir", default=DEFAULT_SRV_DIR, help="actuator.qtrobot's srv folder")
    parser.add_argument("--ms-per-char", type=float, default=10.0, help="speech takes this long per character")
    parser.add_argument("--audio-time-scale", type=float, default=1.0,
                        help="audio/play answers after the file's duration times this")
    parser.add_argument("--audio-play", choices=["play", "refuse", "hang"], default="play",
                        help="audio/play plays the file, answers status false, or never answers")
    parser.add_argument("--audio-folder", default=os.path.expanduser("~/robot/data/audios"),
                        help="the robot's audio folder, for an empty filepath")
    parser.add_argument("--gestures", default="QT/hi,QT/bye,QT/nod,QT/yes,QT/happy,QT/show_right,QT/sad,QT/neutral",
                        help="gesture_list's answer (comma-separated; --no-gesture-list: no such service)")
    parser.add_argument("--no-gesture-list", dest="gestures", action="store_const", const=None)
    parser.add_argument("--camera", help="a binary PPM/PGM image to publish on /camera/color/image_raw")
    parser.add_argument("--encoding", default="rgb8", help="the Image encoding: rgb8, bgr8, mono8 (or any other)")
    parser.add_argument("--padding", type=int, default=0, help="bytes added to each row (step > width * bpp)")
    parser.add_argument("--camera-hz", type=float, default=5.0)
    args = parser.parse_args()
    if args.master:
        os.environ["ROS_MASTER_URI"] = args.master
    out = open(args.log, "a") if args.log else sys.stdout
    with tempfile.TemporaryDirectory(prefix="fake-qtrobot-") as generated:
        if args.roscore:
            core, uri = start_roscore(generated)
            # rospy's log files go with the roscore's, into the fake's temporary folder.
            os.environ.update(ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=os.path.join(generated, "ros_home"))

            def stop(signum, frame):  # roscore ends rosmaster and rosout on SIGINT
                core.send_signal(signal.SIGINT)
                try:
                    core.wait(10)
                except subprocess.TimeoutExpired:
                    core.kill()
                os._exit(0)
            signal.signal(signal.SIGTERM, stop)
            signal.signal(signal.SIGINT, stop)
        generate_services(os.path.abspath(args.srv_dir), generated)
        robot = FakeQTrobot(args, out)
        threading.Thread(target=robot.watch_master, daemon=True).start()
        ready = args.port_file + ".tmp"
        with open(ready, "w") as f:
            f.write(os.environ.get("ROS_MASTER_URI", "http://localhost:11311") + "\n")
        os.rename(ready, args.port_file)
        robot.rospy.spin()


if __name__ == "__main__":
    main()
