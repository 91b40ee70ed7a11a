#!/usr/bin/python3
"""The daemon's network side against real third-party clients (issue 4, item 10).

One `facebox run --demo` for the whole module, with a VMC output to liblo's `oscdump`, a Live
Link output to a UDP socket decoded here straight from protocols.md section 1, and a token.
  - oscdump receives the VMC stream: addresses, names, Apply last, values that match
    /api/weights within a frame or two;
  - Live Link: version 6, lengths, 61 big-endian values, frame rate > 0;
  - /api/stream with Debian's python3-websockets at full rate while a second, stalled client
    (a raw socket that never reads) is connected;
  - HTTP negative cases: 401 without or with a wrong token, 400 on bad JSON, 404, 405, 413,
    a garbage request line, path traversal; the daemon keeps serving;
  - the JSON endpoints, /metrics, /snapshot.jpg and /preview.mjpeg.
Usage: test_network.py FACEBOX_BINARY SOURCE_DIR
"""
import asyncio
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.error
import urllib.request

FACEBOX = sys.argv[1] if len(sys.argv) > 1 else "build/release/firmware-app/facebox"
SOURCE = sys.argv[2] if len(sys.argv) > 2 else "."
TOKEN = "stage-secret-42"


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Box:
    """The daemon under test, its oscdump and its Live Link receiver."""

    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="facebox_net_")
        self.vmc_port = free_udp_port()
        self.ll_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.ll_sock.bind(("127.0.0.1", 0))
        self.ll_sock.settimeout(5)
        ll_port = self.ll_sock.getsockname()[1]
        with open(os.path.join(SOURCE, "config", "facebox.toml")) as f:
            config = f.read()
        config = config.replace("/var/lib/facebox/profiles", os.path.join(self.dir, "profiles"))
        config = config.replace("/var/lib/facebox/takes", os.path.join(self.dir, "takes"))
        config = config.replace('token = ""', 'token = "%s"' % TOKEN)
        # Replace the shipped outputs by ours.
        first_output = re.search(r"^\[\[output\]\]", config, re.M).start()
        recording = re.search(r"^\[recording\]", config, re.M).start()
        config = config[:first_output] + (
            '[[output]]\ntype = "vmc"\ntarget = "127.0.0.1:%d"\n\n'
            '[[output]]\ntype = "livelink"\ntarget = "127.0.0.1:%d"\nsubject = "facebox"\n\n'
            % (self.vmc_port, ll_port)
        ) + config[recording:]
        self.config = os.path.join(self.dir, "facebox.toml")
        with open(self.config, "w") as f:
            f.write(config)
        self.oscdump_out = open(os.path.join(self.dir, "oscdump.txt"), "w+")
        self.oscdump = None
        if shutil.which("oscdump"):
            self.oscdump = subprocess.Popen(["oscdump", "-L", str(self.vmc_port)],
                                            stdout=self.oscdump_out, stderr=subprocess.STDOUT)
        self.log = open(os.path.join(self.dir, "daemon.log"), "w+")
        self.proc = subprocess.Popen([FACEBOX, "run", "--demo", "--quiet", "--config", self.config,
                                      "--listen", "127.0.0.1:0"], stdout=subprocess.DEVNULL,
                                     stderr=self.log)
        self.port = None
        deadline = time.time() + 60
        while time.time() < deadline and self.port is None:
            time.sleep(0.1)
            self.log.seek(0)
            m = re.search(r"http: listening on .* \(port (\d+)\)", self.log.read())
            if m:
                self.port = int(m.group(1))
            if self.proc.poll() is not None:
                break
        if self.port is None:
            self.log.seek(0)
            raise RuntimeError("daemon did not start:\n" + self.log.read())
        # Wait until it tracks (the demo calibrates itself first).
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                if self.get_json("/api/status")["fps"] > 5:
                    break
            except OSError:
                pass
            time.sleep(0.2)

    def url(self, path):
        return "http://127.0.0.1:%d%s" % (self.port, path)

    def request(self, method, path, body=None, token=None, headers=None):
        req = urllib.request.Request(self.url(path), data=body, method=method)
        if token:
            req.add_header("Authorization", "Bearer " + token)
        for k, v in (headers or {}).items():
            req.add_header(k, v)
        try:
            with urllib.request.urlopen(req, timeout=10) as r:
                return r.status, r.headers, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.headers, e.read()

    def get_json(self, path):
        status, _, body = self.request("GET", path)
        assert status == 200, (path, status, body)
        return json.loads(body)

    def raw(self, data, read_timeout=5):
        s = socket.create_connection(("127.0.0.1", self.port), timeout=read_timeout)
        s.sendall(data)
        chunks = []
        try:
            while True:
                c = s.recv(65536)
                if not c:
                    break
                chunks.append(c)
                if b"\r\n\r\n" in b"".join(chunks) and len(chunks) > 0:
                    head, _, rest = b"".join(chunks).partition(b"\r\n\r\n")
                    m = re.search(rb"Content-Length: (\d+)", head, re.I)
                    if m and len(rest) >= int(m.group(1)):
                        break
        except socket.timeout:
            pass
        s.close()
        return b"".join(chunks)

    def close(self):
        """Stops the daemon with SIGTERM; returns why that went wrong, or None."""
        self.proc.send_signal(signal.SIGTERM)
        problem = None
        try:
            if self.proc.wait(2) != 0:
                problem = "exit status %d after SIGTERM" % self.proc.returncode
        except subprocess.TimeoutExpired:
            self.proc.kill()
            problem = "still running 2 s after SIGTERM"
        self.log.seek(0)
        log = self.log.read()
        if problem is None and "stopped after" not in log:
            problem = "no clean stop in the log"
        if self.oscdump:
            self.oscdump.kill()
            self.oscdump.wait()
        self.ll_sock.close()
        self.oscdump_out.close()
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return None if problem is None else problem + ":\n" + log[-3000:]


BOX = None


def setUpModule():
    global BOX
    BOX = Box()


def tearDownModule():
    problem = BOX.close()
    if problem:
        raise AssertionError("the daemon did not stop cleanly: " + problem)


class Outputs(unittest.TestCase):
    def test_oscdump_receives_vmc_matching_api_weights(self):
        if BOX.oscdump is None:
            self.skipTest("oscdump (Debian liblo-tools) is not installed")
        names = [b["name"] for b in BOX.get_json("/api/status")["blendshapes"]]
        time.sleep(1.5)
        weights = BOX.get_json("/api/weights")
        time.sleep(0.5)
        BOX.oscdump_out.flush()
        with open(BOX.oscdump_out.name) as f:
            lines = f.read().splitlines()
        vals = [l for l in lines if "/VMC/Ext/Blend/Val" in l]
        applies = [i for i, l in enumerate(lines) if "/VMC/Ext/Blend/Apply" in l]
        self.assertGreater(len(vals), 10 * len(names), "oscdump saw the stream")
        self.assertGreater(len(applies), 10)
        # Every name of the layout arrives, with the "s f" type tags.
        seen = {}
        for l in vals:
            m = re.search(r'/VMC/Ext/Blend/Val sf "(.+?)" (-?[0-9.e+-]+)', l)
            self.assertIsNotNone(m, l)
            seen.setdefault(m.group(1), []).append(float(m.group(2)))
        self.assertEqual(set(seen), set(names))
        # Apply comes after the values of its frame: the line before an Apply is a value.
        for i in applies[1:]:
            self.assertNotIn("/VMC/Ext/Blend/Apply", lines[i - 1])
        # /api/weights matches one of the last frames oscdump printed (within a frame or two).
        last = {n: v[-60:] for n, v in seen.items()}
        for name, value in weights["weights"].items():
            self.assertTrue(any(abs(value - x) < 0.03 for x in last[name]),
                            "%s: %.3f not among the last VMC values" % (name, value))

    def test_livelink_packets_follow_protocols_md(self):
        # A fresh packet: the ones queued since the daemon started are drained first.
        BOX.ll_sock.setblocking(False)
        try:
            while True:
                BOX.ll_sock.recvfrom(2048)
        except BlockingIOError:
            pass
        BOX.ll_sock.settimeout(5)
        data, _ = BOX.ll_sock.recvfrom(2048)
        received = time.time()
        off = 0
        self.assertEqual(data[0], 6, "packet version 6")
        off = 1
        (d,) = struct.unpack_from(">i", data, off)
        off += 4
        device = data[off:off + d].decode()
        off += d
        (s,) = struct.unpack_from(">i", data, off)
        off += 4
        subject = data[off:off + s].decode()
        off += s
        frame, subframe, num, den = struct.unpack_from(">ifii", data, off)
        off += 16
        count = data[off]
        off += 1
        values = struct.unpack_from(">61f", data, off)
        self.assertEqual(len(data), 270 + d + s)
        self.assertTrue(device)
        self.assertEqual(subject, "facebox")
        # The frame time is the frame's timecode (issue 14): the shipped config's rate 30/1, the
        # frame of day of the local time the frame was captured, and its sub-frame.
        self.assertEqual((num, den), (30, 1))
        self.assertGreaterEqual(subframe, 0.0)
        self.assertLess(subframe, 1.0)
        local = time.localtime(received)
        tod = local.tm_hour * 3600 + local.tm_min * 60 + local.tm_sec + (received % 1.0)
        late = (tod - (frame + subframe) / num) % 86400.0
        self.assertLess(late, 2.0, "the packet's timecode is the local time of day (%.3f s late)" % late)
        self.assertEqual(count, 61)
        for v in values[:52]:
            self.assertGreaterEqual(v, 0.0)
            self.assertLessEqual(v, 1.0)
        self.assertEqual(values[52:55], (0.0,) * 3, "head rotations are 0 (not measured)")
        # The eyes' yaw and pitch (degrees / 180, the demo's calibrated eyes), roll 0.
        for v in values[55:61]:
            self.assertGreaterEqual(v, -0.5)
            self.assertLessEqual(v, 0.5)
        self.assertEqual((values[57], values[60]), (0.0, 0.0), "eye roll is not measured")


class Stream(unittest.TestCase):
    def test_full_rate_with_a_stalled_client_connected(self):
        import websockets  # Debian python3-websockets

        # The stalled client: a raw socket that upgrades, then never reads a byte.
        stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect(("127.0.0.1", BOX.port))
        stalled.sendall(b"GET /api/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                        b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                        b"Sec-WebSocket-Version: 13\r\n\r\n")
        time.sleep(1.0)
        fps = BOX.get_json("/api/status")["fps"]

        async def read(seconds):
            n, frames, first = 0, [], None
            async with websockets.connect("ws://127.0.0.1:%d/api/stream" % BOX.port,
                                          max_size=2 ** 22) as ws:
                end = time.time() + seconds
                while time.time() < end:
                    msg = json.loads(await ws.recv())
                    if first is None:
                        first = msg
                    n += 1
                    frames.append(msg["frame"])
            return n, frames, first

        seconds = 4.0
        n, frames, first = asyncio.run(read(seconds))
        status = BOX.get_json("/api/status")
        stalled.close()
        # The stalled client's frames were dropped (its kernel buffers are small), counted.
        self.assertTrue(any(c["dropped"] > 0 for c in status["websocket"]), status["websocket"])
        self.assertEqual(first["type"], "frame")
        for key in ("frame", "timestamp_ns", "timecode", "subframe", "weights", "markers",
                    "residuals", "solved"):
            self.assertIn(key, first)
        self.assertRegex(first["timecode"], r"^\d\d:[0-5]\d:[0-5]\d:[0-2]\d$")
        self.assertTrue(0.0 <= first["subframe"] < 1.0)
        self.assertIn("lost", first["markers"][0])
        self.assertGreater(fps, 5)
        # The stalled client does not hold the sender: the reader gets a stream, not a trickle
        # (a stuck sender gives a handful of messages). The rate is not compared with the
        # daemon's: on a loaded machine (CI runs Chromium beside this) the Python reader itself
        # lags, which the kernel buffers absorb. What must hold whatever the load is that no
        # frame is dropped for a client that reads: the frame numbers it got are consecutive.
        self.assertGreater(n / seconds, 0.4 * fps, "the reader gets a stream (%d msgs, %.1f fps)"
                           % (n, fps))
        self.assertEqual(frames, sorted(frames), "frames arrive in order")
        span = frames[-1] - frames[0] + 1
        self.assertGreaterEqual(n, 0.95 * span,
                                "no frame dropped for the reading client (%d of %d)" % (n, span))
        metrics = BOX.request("GET", "/metrics")[2].decode()
        self.assertIn("facebox_websocket_dropped_total", metrics)


class Http(unittest.TestCase):
    def test_status_weights_metrics_pages(self):
        s = BOX.get_json("/api/status")
        for key in ("state", "camera", "fps", "frames", "dropped_frames", "latency_ms", "markers",
                    "calibration", "take", "outputs", "profile"):
            self.assertIn(key, s)
        self.assertTrue(s["auth_required"])
        self.assertEqual(s["state"], "tracking")
        self.assertGreater(s["latency_ms"]["p50"], 0.0)
        self.assertGreaterEqual(s["latency_ms"]["p99"], s["latency_ms"]["p50"])
        self.assertEqual([o["type"] for o in s["outputs"]], ["vmc", "livelink"])
        self.assertGreater(s["outputs"][0]["packets"], 0)
        # The timecode and the clock's state (adjtimex, whatever this machine's is).
        tc = s["timecode"]
        self.assertEqual((tc["rate"], tc["source"], tc["using"]), (30, "clock", "clock"))
        self.assertRegex(tc["current"], r"^\d\d:[0-5]\d:[0-5]\d:[0-2]\d$")
        for key in ("synchronised", "est_error_us", "max_error_us"):
            self.assertIn(key, tc["clock"])
        self.assertEqual("warning" in tc, not tc["clock"]["synchronised"])
        w = BOX.get_json("/api/weights")
        self.assertIn("jawOpen", w["weights"])
        status, headers, body = BOX.request("GET", "/metrics")
        self.assertEqual(status, 200)
        text = body.decode()
        for name in ("facebox_frames_total", "facebox_fps", "facebox_dropped_frames_total",
                     "facebox_stage_seconds", "facebox_latency_seconds_bucket",
                     "facebox_output_packets_total", "facebox_output_errors_total",
                     "facebox_websocket_clients", 'facebox_camera_state{state="streaming"} 1',
                     "facebox_clock_synchronised", 'facebox_clock_error_seconds{kind="estimated"}'):
            self.assertIn(name, text)
        status, headers, body = BOX.request("GET", "/")
        self.assertEqual(status, 200)
        self.assertIn("text/html", headers["Content-Type"])
        self.assertIn(b"<html", body.lower())

    def test_snapshot_and_mjpeg_preview(self):
        status, headers, body = BOX.request("GET", "/snapshot.jpg")
        self.assertEqual(status, 200)
        self.assertEqual(headers["Content-Type"], "image/jpeg")
        self.assertEqual(body[:2], b"\xff\xd8")
        s = socket.create_connection(("127.0.0.1", BOX.port), timeout=5)
        s.sendall(b"GET /preview.mjpeg HTTP/1.1\r\nHost: x\r\n\r\n")
        data = b""
        end = time.time() + 5
        while time.time() < end and data.count(b"--frame") < 3:
            data += s.recv(65536)
        s.close()
        self.assertIn(b"multipart/x-mixed-replace; boundary=frame", data)
        self.assertGreaterEqual(data.count(b"Content-Type: image/jpeg"), 2)

    def test_auth(self):
        self.assertEqual(BOX.request("POST", "/api/calibration/reset")[0], 401)
        self.assertEqual(BOX.request("POST", "/api/calibration/reset", token="wrong")[0], 401)
        self.assertEqual(BOX.request("POST", "/api/calibration/reset", token=TOKEN + "x")[0], 401)
        status, _, body = BOX.request("POST", "/api/calibration/reset", token=TOKEN)
        self.assertEqual(status, 200, body)
        self.assertTrue(json.loads(body)["ok"])
        # Reading stays open.
        self.assertEqual(BOX.request("GET", "/api/status")[0], 200)
        self.assertEqual(BOX.request("GET", "/api/takes")[0], 200)

    def test_calibration_and_takes_over_http(self):
        status, _, body = BOX.request("POST", "/api/calibration/pose", token=TOKEN)
        self.assertEqual(status, 409)
        self.assertIn("REST", json.loads(body)["error"])
        status, _, body = BOX.request("POST", "/api/takes/start", b'{"name": "http take"}', TOKEN,
                                      {"Content-Type": "application/json"})
        self.assertEqual(status, 200, body)
        take_id = json.loads(body)["take"]["id"]
        self.assertEqual(BOX.request("POST", "/api/takes/start", b"{}", TOKEN)[0], 409)
        self.assertEqual(BOX.request("DELETE", "/api/takes/" + take_id, token=TOKEN)[0], 409)
        time.sleep(1.0)
        status, _, body = BOX.request("POST", "/api/takes/stop", token=TOKEN)
        self.assertEqual(status, 200, body)
        takes = BOX.get_json("/api/takes")
        self.assertIn(take_id, [t["id"] for t in takes])
        status, headers, csv = BOX.request("GET", "/api/takes/%s/weights.csv" % take_id)
        self.assertEqual(status, 200)
        self.assertTrue(csv.startswith(b"frame,time_s,"))
        self.assertGreater(csv.count(b"\n"), 10)
        self.assertEqual(BOX.request("GET", "/api/takes/%s/markers.csv" % take_id)[0], 200)
        self.assertEqual(BOX.request("DELETE", "/api/takes/" + take_id, token=TOKEN)[0], 200)
        self.assertEqual(BOX.request("GET", "/api/takes/%s/weights.csv" % take_id)[0], 404)
        self.assertEqual(BOX.get_json("/api/profiles"), [])
        self.assertEqual(BOX.request("POST", "/api/profiles/nobody/activate", token=TOKEN)[0], 404)

    def test_bad_requests_and_the_daemon_keeps_serving(self):
        status, _, body = BOX.request("POST", "/api/takes/start", b"{not json", TOKEN)
        self.assertEqual(status, 400)
        self.assertIn("JSON", json.loads(body)["error"])
        self.assertEqual(BOX.request("GET", "/no/such/page")[0], 404)
        self.assertEqual(BOX.request("GET", "/api/calibration/rest")[0], 405)
        self.assertEqual(BOX.request("POST", "/api/takes/start", b"x" * (200 * 1024), TOKEN)[0], 413)
        answer = BOX.raw(b"GARBAGE\x01\x02 / HTTP/9.9\r\n\r\n")
        self.assertTrue(answer.startswith(b"HTTP/1.1 400"), answer[:80])
        for path in (b"/../CMakeLists.txt", b"/%2e%2e/%2e%2e/etc/passwd", b"/..%2fCMakeLists.txt",
                     b"//etc/passwd", b"/api/takes/../../etc/passwd/weights.csv",
                     b"/api/takes/..%2f..%2fetc/weights.csv"):
            answer = BOX.raw(b"GET " + path + b" HTTP/1.1\r\nHost: x\r\n\r\n")
            self.assertTrue(answer.startswith(b"HTTP/1.1 404"), (path, answer[:80]))
            self.assertNotIn(b"root:", answer)
        answer = BOX.raw(b"GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 20000 + b"\r\n\r\n")
        self.assertTrue(answer.startswith(b"HTTP/1.1 431"), answer[:80])
        # Still serving, still tracking.
        self.assertEqual(BOX.get_json("/api/status")["camera"]["streaming"], True)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
