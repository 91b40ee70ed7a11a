#!/usr/bin/python3
"""The daemon's network side against hostile and careless clients (issue 10).

One `facebox run --demo` with small connection caps (http.max_clients = 48,
http.max_clients_per_address = 12) for the whole module, and raw sockets as the attackers, so
nothing here depends on a client library being polite:
  - a WebSocket message without end (a frame header announcing 15 MiB, then data) is cut off
    at the cap and costs no memory; 30 such clients leave RSS where it was;
  - connections over the per-address and the total cap are refused at once with 503, the rest
    keep working, and counts and file descriptors go back to where they were when clients go;
  - out of file descriptors (EMFILE): accept backs off instead of spinning a core, and the box
    answers again as soon as descriptors are free;
  - WebSocket clients that go away (a close frame, an abrupt close, never reading) are no
    longer counted, their descriptors are closed;
  - bytes that are not UTF-8 in a path get a 404 with valid JSON, never a dropped connection.
Usage: test_hostile.py FACEBOX_BINARY SOURCE_DIR
"""
import base64
import json
import os
import re
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.request

FACEBOX = sys.argv[1] if len(sys.argv) > 1 else "build/release/firmware-app/facebox"
SOURCE = sys.argv[2] if len(sys.argv) > 2 else "."
MAX_CLIENTS = 48
PER_ADDRESS = 12
# Loopback is all of 127/8: each "machine" on the stage network is a source address here.
PROBE = "127.0.0.99"


class Box:
    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="facebox_hostile_")
        with open(os.path.join(SOURCE, "config", "facebox.toml")) as f:
            config = f.read()
        config = config.replace("/var/lib/facebox/profiles", os.path.join(self.dir, "profiles"))
        config = config.replace("/var/lib/facebox/takes", os.path.join(self.dir, "takes"))
        config, n1 = re.subn(r"^max_clients = \d+", "max_clients = %d" % MAX_CLIENTS, config,
                             flags=re.M)
        config, n2 = re.subn(r"^max_clients_per_address = \d+",
                             "max_clients_per_address = %d" % PER_ADDRESS, config, flags=re.M)
        assert n1 == 1 and n2 == 1, "the shipped config sets both caps"
        self.config = os.path.join(self.dir, "facebox.toml")
        with open(self.config, "w") as f:
            f.write(config)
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
            raise RuntimeError("daemon did not start:\n" + self.read_log())
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                if self.status()["fps"] > 5:
                    break
            except OSError:
                pass
            time.sleep(0.2)

    def read_log(self):
        self.log.seek(0)
        return self.log.read()

    def status(self, timeout=10):
        # From an address of its own, so the caps the tests fill never refuse the probe.
        s = socket.create_connection(("127.0.0.1", self.port), timeout=timeout,
                                     source_address=(PROBE, 0))
        s.sendall(b"GET /api/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        data = b""
        while True:
            c = s.recv(65536)
            if not c:
                break
            data += c
        s.close()
        head, _, body = data.partition(b"\r\n\r\n")
        assert head.startswith(b"HTTP/1.1 200"), head[:200]
        return json.loads(body)

    def rss_kb(self):
        with open("/proc/%d/status" % self.proc.pid) as f:
            return int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1))

    def fds(self):
        return len(os.listdir("/proc/%d/fd" % self.proc.pid))

    def cpu_s(self):
        """User + system CPU seconds of the whole daemon."""
        with open("/proc/%d/stat" % self.proc.pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def connect(self, source="127.0.0.1", timeout=5):
        return socket.create_connection(("127.0.0.1", self.port), timeout=timeout,
                                        source_address=(source, 0))

    def websocket(self, source="127.0.0.1"):
        """A raw socket after a completed WebSocket handshake on /api/stream."""
        s = self.connect(source)
        key = base64.b64encode(os.urandom(16)).decode()
        s.sendall(("GET /api/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                   "Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\n"
                   "Sec-WebSocket-Version: 13\r\n\r\n" % key).encode())
        head = b""
        while b"\r\n\r\n" not in head:
            c = s.recv(1)
            if not c:
                raise AssertionError("handshake refused: %r" % head)
            head += c
        assert head.startswith(b"HTTP/1.1 101"), head
        return s

    def close(self):
        self.proc.send_signal(signal.SIGTERM)
        problem = None
        try:
            if self.proc.wait(5) != 0:
                problem = "exit status %d after SIGTERM" % self.proc.returncode
        except subprocess.TimeoutExpired:
            self.proc.kill()
            problem = "still running 5 s after SIGTERM"
        log = self.read_log()
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return None if problem is None else problem + ":\n" + log[-3000:]


def masked_frame_header(opcode, length, fin=True):
    """A client frame header (clients must mask) announcing `length` payload bytes."""
    b0 = (0x80 if fin else 0) | opcode
    if length < 126:
        head = struct.pack("!BB", b0, 0x80 | length)
    elif length < 65536:
        head = struct.pack("!BBH", b0, 0x80 | 126, length)
    else:
        head = struct.pack("!BBQ", b0, 0x80 | 127, length)
    return head + b"\x00\x00\x00\x00"  # mask key 0: the payload goes as it is


def server_closed(s, within=5.0):
    """True when the server closes the connection (EOF or reset) within `within` seconds;
    whatever it sends before (frames, a close frame) is read and dropped."""
    s.settimeout(0.2)
    end = time.time() + within
    while time.time() < end:
        try:
            if not s.recv(65536):
                return True
        except socket.timeout:
            continue
        except (ConnectionResetError, BrokenPipeError):
            return True
    return False


def wait_until(pred, within):
    end = time.time() + within
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.1)
    return pred()


BOX = None


def setUpModule():
    global BOX
    BOX = Box()


def tearDownModule():
    problem = BOX.close()
    if problem:
        raise AssertionError("the daemon did not stop cleanly: " + problem)


class WebSocketMessages(unittest.TestCase):
    def test_an_endless_message_is_cut_off_and_costs_no_memory(self):
        before = BOX.rss_kb()
        clients = []
        chunk = b"x" * 65536
        for i in range(30):
            s = BOX.websocket(source="127.0.0.%d" % (10 + i % 3))
            s.sendall(masked_frame_header(0x1, 15 * 1024 * 1024))
            clients.append(s)
        # 4 MiB each, 120 MiB in all if the box kept it: far more than the cap allows.
        cut = 0
        for s in clients:
            s.settimeout(2)
            try:
                for _ in range(64):
                    s.sendall(chunk)
            except (BrokenPipeError, ConnectionResetError, socket.timeout):
                cut += 1
                continue
        closed = sum(1 for s in clients if server_closed(s, 3))
        grown_mb = (BOX.rss_kb() - before) / 1024
        for s in clients:
            s.close()
        self.assertEqual(closed, len(clients), "the server closes every over-long message")
        self.assertLess(grown_mb, 40, "RSS grew by %.0f MB for 30 endless messages" % grown_mb)
        self.assertGreater(BOX.status()["fps"], 5, "and the box goes on")

    def test_small_client_messages_are_fine(self):
        s = BOX.websocket(source="127.0.0.20")
        s.sendall(masked_frame_header(0x1, 5) + b"hello")
        s.settimeout(3)
        got = s.recv(2)
        self.assertTrue(got and got[0] & 0x0F == 0x1, "frames keep coming after a small message")
        s.close()


class Caps(unittest.TestCase):
    def test_per_address_and_total_caps_refuse_at_once_and_counts_go_back(self):
        held, others = [], []
        try:
            self.caps(held, others)
        finally:
            for s in held + others:
                s.close()

    def caps(self, held, others):
        wait_until(lambda: BOX.status()["network"]["http_connections"] <= 1, 10)
        base = BOX.status()["network"]
        base_fds = BOX.fds()
        held.extend(BOX.connect("127.0.0.30") for _ in range(PER_ADDRESS))
        # One more from the same address: refused with 503 and closed, not kept waiting.
        extra = BOX.connect("127.0.0.30")
        extra.sendall(b"GET /api/status HTTP/1.1\r\nHost: x\r\n\r\n")
        extra.settimeout(3)
        answer = extra.recv(4096)
        self.assertTrue(answer.startswith(b"HTTP/1.1 503"), answer[:100])
        self.assertTrue(server_closed(extra, 3))
        extra.close()
        # Fill the total from other addresses; the next one is refused, whoever it is.
        addr = 31
        while len(held) + len(others) < MAX_CLIENTS:
            for _ in range(min(PER_ADDRESS, MAX_CLIENTS - len(held) - len(others))):
                others.append(BOX.connect("127.0.0.%d" % addr))
            addr += 1
        time.sleep(0.3)
        over = BOX.connect("127.0.0.60")
        over.settimeout(3)
        answer = over.recv(4096)
        self.assertTrue(answer.startswith(b"HTTP/1.1 503"), answer[:100])
        self.assertIn(b"http.max_clients", answer)
        over.close()
        others.pop().close()  # a slot for the status probe
        time.sleep(0.3)
        net = BOX.status()["network"]
        self.assertGreaterEqual(net["http_refused"], base["http_refused"] + 2)
        self.assertEqual(net["max_clients"], MAX_CLIENTS)
        for s in held + others:
            s.close()
        del held[:], others[:]
        self.assertTrue(wait_until(lambda: BOX.status()["network"]["http_connections"] <= 1, 10),
                        BOX.status()["network"])
        self.assertTrue(wait_until(lambda: BOX.fds() <= base_fds + 1, 10),
                        "fds %d, %d before" % (BOX.fds(), base_fds))


class Descriptors(unittest.TestCase):
    def test_accept_backs_off_when_descriptors_run_out(self):
        # Leave the daemon a few descriptors more than it uses, then connect far more clients
        # than that from addresses the caps allow: accept() meets EMFILE.
        wait_until(lambda: BOX.status()["network"]["http_connections"] <= 1, 10)
        errors_before = BOX.status()["network"]["accept_errors"]
        soft, hard = resource.prlimit(BOX.proc.pid, resource.RLIMIT_NOFILE)
        used = BOX.fds()
        resource.prlimit(BOX.proc.pid, resource.RLIMIT_NOFILE, (used + 8, hard))
        clients = []
        try:
            for i in range(40):
                try:
                    clients.append(BOX.connect("127.0.0.%d" % (70 + i // 10), timeout=2))
                except OSError:
                    break
            time.sleep(0.5)
            cpu0, t0 = BOX.cpu_s(), time.time()
            time.sleep(2.0)
            share = (BOX.cpu_s() - cpu0) / (time.time() - t0)
            log = BOX.read_log()
        finally:
            resource.prlimit(BOX.proc.pid, resource.RLIMIT_NOFILE, (soft, hard))
            for s in clients:
                s.close()
        print("\n  out of descriptors: %d clients, daemon at %.2f cores" % (len(clients), share),
              file=sys.stderr)
        # The demo pipeline itself takes a part of a core; a spinning accept() takes all of one.
        self.assertLess(share, 0.9, "the daemon used %.2f cores while out of descriptors" % share)
        self.assertIn("out of file descriptors", log, "the shortage is logged")
        t = time.time()
        status = BOX.status(timeout=5)
        self.assertLess(time.time() - t, 3, "answers again once descriptors are free")
        self.assertGreater(status["fps"], 0)
        self.assertGreater(status["network"]["accept_errors"], errors_before)

    def test_websocket_clients_go_back_to_zero(self):
        wait_until(lambda: BOX.status()["websocket_clients"] == 0, 10)
        base_fds = BOX.fds()
        clients = [BOX.websocket(source="127.0.0.%d" % (100 + i % 4)) for i in range(40)]
        self.assertTrue(wait_until(lambda: BOX.status()["websocket_clients"] == 40, 5),
                        BOX.status()["websocket_clients"])
        time.sleep(1.0)  # none of them reads: their send buffers fill, writes stall
        for i, s in enumerate(clients):
            if i % 2 == 0:
                # A polite close frame (status 1000), then the socket.
                s.sendall(masked_frame_header(0x8, 2) + struct.pack("!H", 1000))
            s.close()
        self.assertTrue(wait_until(lambda: BOX.status()["websocket_clients"] == 0, 10),
                        "still %d" % BOX.status()["websocket_clients"])
        self.assertTrue(wait_until(lambda: BOX.fds() <= base_fds + 1, 10),
                        "fds %d, %d before" % (BOX.fds(), base_fds))


class BadBytes(unittest.TestCase):
    def raw(self, request):
        s = BOX.connect("127.0.0.120")
        s.sendall(request)
        s.settimeout(5)
        data = b""
        try:
            while True:
                c = s.recv(65536)
                if not c:
                    break
                data += c
                head, _, body = data.partition(b"\r\n\r\n")
                m = re.search(rb"Content-Length: (\d+)", head, re.I)
                if m and len(body) >= int(m.group(1)):
                    break
        except socket.timeout:
            pass
        s.close()
        return data

    def test_non_utf8_paths_get_a_json_404(self):
        for path in (b"/\xff\xfe", b"/api/takes/\xff/weights.csv", b"/api/\xc3(", b"/%ff"):
            data = self.raw(b"GET " + path + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            head, _, body = data.partition(b"\r\n\r\n")
            self.assertTrue(head.startswith(b"HTTP/1.1 404"), (path, head[:80]))
            self.assertIn("error", json.loads(body.decode("utf-8")), path)
        self.assertGreater(BOX.status()["fps"], 0)

    def test_non_utf8_in_a_take_name_is_refused_or_kept_safe(self):
        body = b'{"name":"\xff\xfe"}'
        data = self.raw(b"POST /api/takes/start HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
                        b"Content-Type: application/json\r\nContent-Length: %d\r\n\r\n"
                        % len(body) + body)
        head, _, body = data.partition(b"\r\n\r\n")
        self.assertTrue(head.startswith(b"HTTP/1.1 400"), head[:80])
        json.loads(body.decode("utf-8"))


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
