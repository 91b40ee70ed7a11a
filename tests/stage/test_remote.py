#!/usr/bin/python3
"""Live Link Face's OSC remote verbs against a real daemon, with liblo's own tools (issue 14
item 4): `oscsend` sends the verbs, `oscdump` is the send target that must receive the
answers; a TCP receiver takes /Transport's file; a UDP socket receives the Live Link packets
of an address added by /AddLiveLinkAddress. The take a /RecordStart .. /RecordStop makes is
read with check_llf_csv.py (the importer's rules, independent of facebox's writer).
Usage: test_remote.py FACEBOX_BINARY SOURCE_DIR
"""
import json
import os
import re
import shlex
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.request

FACEBOX = sys.argv[1] if len(sys.argv) > 1 else "build/release/firmware-app/facebox"
SOURCE = sys.argv[2] if len(sys.argv) > 2 else "."
HERE = os.path.dirname(os.path.abspath(__file__))


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Box:
    def __init__(self, name, extra_remote="", video=False):
        self.dir = tempfile.mkdtemp(prefix="facebox_stage_")
        self.remote_port = free_udp_port()
        with open(os.path.join(SOURCE, "config", "facebox.toml")) as f:
            config = f.read()
        config = config.replace("/var/lib/facebox/profiles", os.path.join(self.dir, "profiles"))
        config = config.replace("/var/lib/facebox/takes", os.path.join(self.dir, "takes"))
        config = config.replace('listen = "0.0.0.0:8000"',
                                'listen = "0.0.0.0:%d"\n%s' % (self.remote_port, extra_remote))
        config = config.replace('# name = "actor-a"', 'name = "%s"' % name)
        if video:
            config = re.sub(r"^video = false", "video = true", config, count=1, flags=re.M)
        first_output = re.search(r"^\[\[output\]\]", config, re.M).start()
        recording = re.search(r"^\[recording\]", config, re.M).start()
        config = config[:first_output] + config[recording:]
        self.config = os.path.join(self.dir, "facebox.toml")
        with open(self.config, "w") as f:
            f.write(config)
        self.log = open(os.path.join(self.dir, "daemon.log"), "w+")
        self.proc = subprocess.Popen([FACEBOX, "run", "--demo", "--quiet", "--config", self.config,
                                      "--listen", "127.0.0.1:0"], stdout=subprocess.DEVNULL,
                                     stderr=self.log)
        self.port = None
        deadline = time.time() + 60
        while time.time() < deadline and self.port is None and self.proc.poll() is None:
            time.sleep(0.1)
            self.log.seek(0)
            m = re.search(r"http: listening on .* \(port (\d+)\)", self.log.read())
            if m:
                self.port = int(m.group(1))
        if self.port is None:
            self.log.seek(0)
            raise RuntimeError("daemon did not start:\n" + self.log.read())
        deadline = time.time() + 60
        while time.time() < deadline and self.status()["fps"] <= 5:
            time.sleep(0.2)

    def status(self):
        with urllib.request.urlopen("http://127.0.0.1:%d/api/status" % self.port, timeout=10) as r:
            return json.loads(r.read())

    def send(self, path, *args):
        cmd = ["oscsend", "127.0.0.1", str(self.remote_port), path]
        if args:
            types = "".join("i" if isinstance(a, int) else "f" if isinstance(a, float) else "s"
                            for a in args)
            cmd += [types] + [str(a) for a in args]
        subprocess.run(cmd, check=True, timeout=10)

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


class Dump:
    """liblo's oscdump on a port: the OSC send target."""

    def __init__(self):
        self.port = free_udp_port()
        self.out = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen(["oscdump", "-L", str(self.port)], stdout=self.out,
                                     stderr=subprocess.STDOUT)
        time.sleep(0.3)

    def wait_for(self, address, timeout=10):
        deadline = time.time() + timeout
        while time.time() < deadline:
            self.out.seek(0)
            for line in self.out.read().splitlines():
                if (" " + address + " ") in (" " + line + " ") or line.split(" ")[0] == address:
                    return line
            time.sleep(0.1)
        self.out.seek(0)
        raise AssertionError("oscdump did not receive %s; it got:\n%s" % (address, self.out.read()))

    def close(self):
        self.proc.terminate()
        self.proc.wait(timeout=5)


BOX = None


class Remote(unittest.TestCase):
    def test_verbs_answered_to_the_send_target(self):
        dump = Dump()
        try:
            BOX.send("/OSCSetSendTarget", "127.0.0.1", dump.port)
            dump.wait_for("/OSCSetSendTargetConfirm")
            BOX.send("/BatteryQuery")
            line = dump.wait_for("/Battery")
            level = float(line.split()[-1])
            self.assertTrue(0.0 <= level <= 1.0, line)
            BOX.send("/ThermalsQuery")
            line = dump.wait_for("/Thermals")
            self.assertIn(int(line.split()[-1]), (0, 1, 2, 3), line)
            BOX.send("/VideoDisplayOn")
            BOX.send("/Slate", "Scene 12")
            BOX.send("/Take", 4)
            time.sleep(0.3)
            stage = BOX.status()["stage"]
            self.assertEqual(stage, {"slate": "Scene 12", "next_take": 4})

            BOX.send("/RecordStart", "Scene 12", 5)
            line = dump.wait_for("/RecordStartConfirm")
            start_tc = shlex.split(line)[-1]  # oscdump quotes strings
            self.assertRegex(start_tc, r"^\d\d:\d\d:\d\d:\d\d\.\d\d\d$")
            time.sleep(1.5)
            BOX.send("/RecordStop")
            line = dump.wait_for("/RecordStopConfirm")
            parts = shlex.split(line)
            stop_tc, csv_path = parts[-3], parts[-2]
            self.assertRegex(stop_tc, r"^\d\d:\d\d:\d\d:\d\d\.\d\d\d$")
            self.assertTrue(csv_path.endswith("/Scene 12_5_stage-a.csv"), line)
            self.assertTrue(os.path.isfile(csv_path), csv_path)
            take = BOX.status()["take"]
            self.assertEqual(take["slate"], "Scene 12")
            self.assertEqual(take["take_number"], 5)
            self.assertEqual(take["subject"], "stage-a")
            csv_file = os.path.join(BOX.dir, "takes", take["id"], take["livelink_csv"])
            self.assertEqual(os.path.realpath(csv_file), os.path.realpath(csv_path))
            self.assertEqual(take["livelink_csv"], "Scene 12_5_stage-a.csv")
            check = subprocess.run([sys.executable, os.path.join(HERE, "check_llf_csv.py"),
                                    csv_file, "--rate", "30",
                                    "--first-timecode", take["timecode_start"]],
                                   capture_output=True, text=True)
            self.assertEqual(check.returncode, 0, check.stderr)
            rows = int(check.stdout.split()[0])
            self.assertGreater(rows, 20)
            self.assertEqual(BOX.status()["stage"]["next_take"], 6, "the next take is one more")

            # /Transport: the CSV over TCP, a big-endian int32 size, then the bytes.
            srv = socket.socket()
            srv.bind(("127.0.0.1", 0))
            srv.listen(1)
            srv.settimeout(10)
            got = {}

            def receive():
                conn, _ = srv.accept()
                data = b""
                while True:
                    chunk = conn.recv(65536)
                    if not chunk:
                        break
                    data += chunk
                got["data"] = data

            t = threading.Thread(target=receive)
            t.start()
            BOX.send("/Transport", "127.0.0.1:%d" % srv.getsockname()[1], csv_file)
            t.join(15)
            with open(csv_file, "rb") as f:
                expected = f.read()
            data = got.get("data", b"")
            self.assertGreaterEqual(len(data), 4)
            self.assertEqual(struct.unpack(">i", data[:4])[0], len(expected))
            self.assertEqual(data[4:], expected)
            # A path outside the takes is refused (counted as bad), nothing is sent.
            bad_before = BOX.status()["remote"]["bad"]
            BOX.send("/Transport", "127.0.0.1:%d" % srv.getsockname()[1], "/etc/passwd")
            time.sleep(0.5)
            self.assertEqual(BOX.status()["remote"]["bad"], bad_before + 1)
            srv.close()
        finally:
            dump.close()

    def test_livelink_addresses_subject_and_streaming(self):
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(3)
        BOX.send("/AddLiveLinkAddress", "127.0.0.1", rx.getsockname()[1])
        BOX.send("/LiveLinkSubject", "HeroFace")
        time.sleep(0.5)
        data = rx.recv(2048)
        self.assertEqual(data[0], 6)
        d = struct.unpack(">i", data[1:5])[0]
        s = struct.unpack(">i", data[5 + d:9 + d])[0]
        # The subject may still be the box name on the first packets: read until it changes.
        deadline = time.time() + 3
        subject = data[9 + d:9 + d + s].decode()
        while subject != "HeroFace" and time.time() < deadline:
            data = rx.recv(2048)
            d = struct.unpack(">i", data[1:5])[0]
            s = struct.unpack(">i", data[5 + d:9 + d])[0]
            subject = data[9 + d:9 + d + s].decode()
        self.assertEqual(subject, "HeroFace")
        self.assertEqual(BOX.status()["remote"]["livelink_addresses"], 1)
        BOX.send("/LiveLinkStreamStop")
        time.sleep(0.5)
        rx.settimeout(0.2)
        try:
            while True:
                rx.recv(2048)  # drain what was in flight
        except socket.timeout:
            pass
        rx.settimeout(1.0)
        with self.assertRaises(socket.timeout):
            rx.recv(2048)
        BOX.send("/LiveLinkStreamStart")
        rx.settimeout(3)
        self.assertEqual(rx.recv(2048)[0], 6)
        BOX.send("/ClearAllLiveLinkAddresses")
        time.sleep(0.5)
        self.assertEqual(BOX.status()["remote"]["livelink_addresses"], 0)
        rx.settimeout(0.2)
        try:
            while True:
                rx.recv(2048)
        except socket.timeout:
            pass
        rx.settimeout(1.0)
        with self.assertRaises(socket.timeout):
            rx.recv(2048)
        rx.close()

    def test_record_with_reference_video(self):
        """[recording] video: /RecordStopConfirm names the .mov; ffprobe reads it with as many
        frames as the CSV has rows (within 1) and the timecode track at the CSV's first."""
        box = Box("stage-video", video=True)
        dump = Dump()
        try:
            box.send("/OSCSetSendTarget", "127.0.0.1", dump.port)
            dump.wait_for("/OSCSetSendTargetConfirm")
            box.send("/RecordStart", "Ref", 1)
            dump.wait_for("/RecordStartConfirm")
            time.sleep(2.0)
            box.send("/RecordStop")
            parts = shlex.split(dump.wait_for("/RecordStopConfirm"))
            csv_path, mov_path = parts[-2], parts[-1]
            self.assertTrue(mov_path.endswith("/Ref_1_stage-video.mov"), parts)
            self.assertTrue(os.path.isfile(mov_path), mov_path)
            take = box.status()["take"]
            self.assertEqual(take["video"], "Ref_1_stage-video.mov")
            check = subprocess.run([sys.executable, os.path.join(HERE, "check_llf_csv.py"),
                                    csv_path, "--rate", "30"], capture_output=True, text=True)
            self.assertEqual(check.returncode, 0, check.stderr)
            rows = int(check.stdout.split()[0])
            probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-show_streams",
                                    "-of", "json", mov_path], capture_output=True, text=True)
            self.assertEqual(probe.returncode, 0, probe.stderr)
            streams = json.loads(probe.stdout)["streams"]
            video = [st for st in streams if st["codec_type"] == "video"][0]
            self.assertEqual(video["codec_name"], "mjpeg")
            self.assertEqual(video["width"], 640)
            frames = int(video["nb_read_frames"])
            self.assertLessEqual(abs(frames + take["video_dropped"] - rows), 1,
                                 "%d frames + %d dropped vs %d rows" % (frames, take["video_dropped"], rows))
            self.assertEqual(take["video_frames"], frames)
            first = take["timecode_start"]
            self.assertEqual(video["tags"]["timecode"], first)
            with open(csv_path) as f:
                f.readline()
                self.assertTrue(f.readline().startswith(first + "."), "CSV's first row at " + first)
        finally:
            dump.close()
            box.close()

    def test_transfers_are_capped_and_time_out(self):
        # A receiver that takes the connection but never reads: each transfer blocks once the
        # socket buffers are full. Four run at once, a fifth is refused (counted as bad); each
        # fails after the box's 10 s send timeout, and none is left running.
        takes = os.path.join(BOX.dir, "takes")
        os.makedirs(takes, exist_ok=True)
        big = os.path.join(takes, "big.bin")
        with open(big, "wb") as f:
            f.truncate(256 << 20)  # sparse: fast to read, far more than loopback buffers hold
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(16)
        try:
            bad_before = BOX.status()["remote"]["bad"]
            for _ in range(5):
                BOX.send("/Transport", "127.0.0.1:%d" % srv.getsockname()[1], big)
                time.sleep(0.2)
            time.sleep(1.0)
            remote = BOX.status()["remote"]
            self.assertEqual(remote["transfers"], 4)
            self.assertEqual(remote["bad"], bad_before + 1)
            deadline = time.time() + 25
            while time.time() < deadline and BOX.status()["remote"]["transfers"] > 0:
                time.sleep(0.5)
            self.assertEqual(BOX.status()["remote"]["transfers"], 0, "the stuck ones timed out")
            BOX.log.seek(0)
            self.assertIn("the receiver stopped reading for 10 s", BOX.log.read())
        finally:
            srv.close()
            os.remove(big)

    def test_senders_outside_the_allow_list_are_refused_and_counted(self):
        box = Box("stage-closed", 'allow = ["10.99.0.0/16"]')
        try:
            box.send("/Slate", "Nope")
            box.send("/RecordStart", "Nope", 1)
            time.sleep(0.5)
            s = box.status()
            self.assertEqual(s["remote"]["refused"], 2)
            self.assertEqual(s["remote"]["received"], 0)
            self.assertFalse(s["take"]["recording"])
            with urllib.request.urlopen("http://127.0.0.1:%d/metrics" % box.port) as r:
                self.assertIn("facebox_remote_refused_total 2", r.read().decode())
        finally:
            box.close()


if __name__ == "__main__":
    BOX = Box("stage-a")
    try:
        unittest.main(argv=[sys.argv[0], "-v"], exit=False)
    finally:
        BOX.close()
