#!/usr/bin/python3
"""bench/load_attack.py: the attacks of docs/RELIABILITY.md against a running daemon, measured.

Starts `facebox run --demo` (its own config in a temporary folder, the shipped caps unless
--max-clients says otherwise), takes a baseline, then runs each attack in turn and prints what
the box did meanwhile: resident memory (VmRSS, peak of the attack), open file descriptors,
CPU (cores), the frame rate and the /api/status answer time seen by a well-behaved client on its
own address, and whether everything went back to baseline afterwards. A load benchmark, not a
test: it asserts nothing and prints figures (or --json). docs/RELIABILITY.md quotes its output.

  bench/load_attack.py [--facebox BIN] [--seconds S] [--only NAME,...] [--json]

Attacks (each --seconds long where it has a duration, default 10):
  soak            a WebSocket reader at full rate and a poller of /api/status, /metrics (RSS drift)
  idle            500 connections that send nothing
  slowloris       200 connections sending a header byte every second
  rapid           10,000 requests as fast as one client can (keep-alive off)
  never_reading   200 WebSockets that never read
  endless_ws      30 WebSockets each sending an endless message (15 MiB announced)
  big_bodies      50 POSTs announcing 10 MiB bodies, sent slowly
  hostile_mix     100 clients of every kind above at once (RSS must stay under 200 MB)
  fd_exhaustion   the daemon's descriptor limit lowered to what it uses + 16, then 200 clients
  bad_bytes       2,000 requests with garbage, non-UTF-8 paths, oversized headers
"""
import argparse
import base64
import json
import os
import random
import re
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

PROBE = "127.0.0.250"


def parse_args():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--facebox", default=os.path.join(root, "build/release/firmware-app/facebox"))
    p.add_argument("--source", default=root)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--only", default="")
    p.add_argument("--json", action="store_true")
    return p.parse_args()


class Box:
    def __init__(self, binary, source):
        self.dir = tempfile.mkdtemp(prefix="facebox_load_")
        with open(os.path.join(source, "config", "facebox.toml")) as f:
            config = f.read()
        config = config.replace("/var/lib/facebox/profiles", os.path.join(self.dir, "profiles"))
        config = config.replace("/var/lib/facebox/takes", os.path.join(self.dir, "takes"))
        self.config = os.path.join(self.dir, "facebox.toml")
        with open(self.config, "w") as f:
            f.write(config)
        self.log = open(os.path.join(self.dir, "daemon.log"), "w+")
        self.proc = subprocess.Popen([binary, "run", "--demo", "--quiet", "--config", self.config,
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
        if self.port is None:
            raise SystemExit("the daemon did not start")
        while time.time() < deadline:
            try:
                if self.status()[0]["fps"] > 5:
                    break
            except OSError:
                pass
            time.sleep(0.2)

    def status(self, timeout=10):
        """(status JSON, seconds the answer took) from a client of its own address."""
        t = time.time()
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
        body = data.partition(b"\r\n\r\n")[2]
        return json.loads(body), time.time() - t

    def rss_mb(self):
        with open("/proc/%d/status" % self.proc.pid) as f:
            return int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1)) / 1024

    def fds(self):
        return len(os.listdir("/proc/%d/fd" % self.proc.pid))

    def cpu_s(self):
        with open("/proc/%d/stat" % self.proc.pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def connect(self, source, timeout=5):
        return socket.create_connection(("127.0.0.1", self.port), timeout=timeout,
                                        source_address=(source, 0))

    def websocket(self, source):
        s = self.connect(source)
        key = base64.b64encode(os.urandom(16)).decode()
        s.sendall(("GET /api/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                   "Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\n"
                   "Sec-WebSocket-Version: 13\r\n\r\n" % key).encode())
        head = b""
        while b"\r\n\r\n" not in head:
            c = s.recv(1)
            if not c:
                break
            head += c
        return s

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)


def addr(i):
    """Client addresses 127.0.1.x..127.0.9.x: 30 clients per address, under the per-address cap."""
    return "127.0.%d.%d" % (1 + (i // 30) // 250, 1 + (i // 30) % 250)


class Watch:
    """Samples RSS, fds, and the probe's answer time every 0.25 s during an attack."""

    def __init__(self, box):
        self.box, self.stop_flag = box, False
        self.rss, self.fds, self.answer, self.fps, self.failed = [], [], [], [], 0
        self.refused = 0
        self.cpu0, self.t0 = box.cpu_s(), time.time()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop_flag:
            try:
                self.rss.append(self.box.rss_mb())
                self.fds.append(self.box.fds())
                st, dt = self.box.status(timeout=5)
                if "fps" in st:
                    self.answer.append(dt)
                    self.fps.append(st["fps"])
                else:
                    self.refused += 1  # a 503: the box was at http.max_clients
            except (OSError, ValueError):
                self.failed += 1
            time.sleep(0.25)

    def done(self):
        self.stop_flag = True
        self.thread.join()
        cores = (self.box.cpu_s() - self.cpu0) / max(1e-6, time.time() - self.t0)
        answer = sorted(self.answer) or [float("nan")]
        return {"rss_peak_mb": round(max(self.rss or [0]), 1),
                "fds_peak": max(self.fds or [0]),
                "cpu_cores": round(cores, 2),
                "fps_min": round(min(self.fps or [0]), 1),
                "status_p50_ms": round(1000 * answer[len(answer) // 2], 1),
                "status_max_ms": round(1000 * answer[-1], 1),
                "status_failures": self.failed,
                "status_refused": self.refused}


def soak(box, seconds):
    import asyncio
    try:
        import websockets
    except ImportError:
        return {"skipped": "python3-websockets missing"}
    stop = time.time() + seconds
    count = [0]

    async def reader():
        async with websockets.connect("ws://127.0.0.1:%d/api/stream" % box.port,
                                      max_size=2 ** 22) as ws:
            while time.time() < stop:
                await ws.recv()
                count[0] += 1

    def poller():
        while time.time() < stop:
            for path in (b"/api/status", b"/metrics", b"/api/weights"):
                s = box.connect("127.0.0.200")
                s.sendall(b"GET " + path + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
                while s.recv(65536):
                    pass
                s.close()
            time.sleep(0.2)

    rss0 = box.rss_mb()
    t = threading.Thread(target=poller, daemon=True)
    t.start()
    asyncio.run(reader())
    t.join()
    return {"ws_messages_per_s": round(count[0] / seconds, 1), "rss_drift_mb": round(box.rss_mb() - rss0, 2)}


def hold(box, n, make, seconds):
    socks = []
    for i in range(n):
        try:
            socks.append(make(i))
        except OSError:
            break
    time.sleep(seconds)
    for s in socks:
        s.close()
    return {"opened": len(socks)}


def idle(box, seconds):
    return hold(box, 500, lambda i: box.connect(addr(i)), seconds)


def slowloris(box, seconds):
    socks = [box.connect(addr(i)) for i in range(200)]
    end = time.time() + seconds
    sent = 0
    while time.time() < end:
        for s in socks:
            try:
                s.send(b"X" if sent else b"GET / HTTP/1.1\r\nX-a: ")
            except OSError:
                pass
        sent += 1
        time.sleep(1)
    alive = 0
    for s in socks:
        s.settimeout(0.01)
        try:
            alive += 1 if s.recv(1) == b"" else 0
        except (socket.timeout, BlockingIOError):
            alive += 0
        except OSError:
            pass
        s.close()
    return {"connections": 200, "closed_by_server": alive}


def rapid(box, seconds):
    n, errors, t = 0, 0, time.time()
    while n < 10000:
        try:
            s = box.connect("127.0.0.201")
            s.sendall(b"GET /api/weights HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            while s.recv(65536):
                pass
            s.close()
        except OSError:
            errors += 1
        n += 1
    dt = time.time() - t
    return {"requests": n, "errors": errors, "per_s": round(n / dt)}


def never_reading(box, seconds):
    def make(i):
        s = box.websocket(addr(i))
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        return s
    return hold(box, 200, make, seconds)


def ws_frame_header(length, opcode=1):
    return struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, length) + b"\0\0\0\0"


def endless_ws(box, seconds):
    socks, cut = [], 0
    for i in range(30):
        s = box.websocket(addr(i * 30))
        s.sendall(ws_frame_header(15 * 1024 * 1024))
        socks.append(s)
    chunk = b"x" * 65536
    end = time.time() + seconds
    while time.time() < end and socks:
        for s in list(socks):
            try:
                s.settimeout(0.2)
                s.sendall(chunk)
            except (OSError, socket.timeout):
                cut += 1
                socks.remove(s)
                s.close()
    for s in socks:
        s.close()
    return {"clients": 30, "cut_off_by_server": cut}


def big_bodies(box, seconds):
    socks = []
    for i in range(50):
        s = box.connect(addr(i * 30))
        s.sendall(b"POST /api/takes/start HTTP/1.1\r\nHost: x\r\nContent-Length: 10485760\r\n\r\n")
        socks.append(s)
    end, refused = time.time() + seconds, 0
    while time.time() < end and socks:
        for s in list(socks):
            try:
                s.settimeout(0.2)
                s.sendall(b"y" * 16384)
            except (OSError, socket.timeout):
                refused += 1
                socks.remove(s)
                s.close()
        time.sleep(0.05)
    for s in socks:
        s.close()
    return {"clients": 50, "cut_off_by_server": refused}


def hostile_mix(box, seconds):
    kinds = ["idle", "slow", "never_reading", "endless_ws", "big_body"]
    socks = []
    for i in range(100):
        kind = kinds[i % len(kinds)]
        try:
            if kind == "idle":
                s = box.connect(addr(i))
            elif kind == "slow":
                s = box.connect(addr(i))
                s.send(b"GET / HTTP/1.1\r\n")
            elif kind == "never_reading":
                s = box.websocket(addr(i))
            elif kind == "endless_ws":
                s = box.websocket(addr(i))
                s.sendall(ws_frame_header(15 * 1024 * 1024))
            else:
                s = box.connect(addr(i))
                s.sendall(b"POST /api/takes/start HTTP/1.1\r\nHost: x\r\nContent-Length: 10485760\r\n\r\n")
            socks.append((kind, s))
        except OSError:
            pass
    end = time.time() + seconds
    while time.time() < end:
        for kind, s in socks:
            try:
                s.settimeout(0.05)
                if kind in ("endless_ws", "big_body"):
                    s.sendall(b"z" * 65536)
                elif kind == "slow":
                    s.send(b"X")
            except (OSError, socket.timeout):
                pass
        time.sleep(0.2)
    for _, s in socks:
        s.close()
    return {"clients": len(socks)}


def fd_exhaustion(box, seconds):
    soft, hard = resource.prlimit(box.proc.pid, resource.RLIMIT_NOFILE)
    resource.prlimit(box.proc.pid, resource.RLIMIT_NOFILE, (box.fds() + 16, hard))
    socks = []
    try:
        for i in range(200):
            try:
                socks.append(box.connect(addr(i), timeout=1))
            except OSError:
                break
        time.sleep(seconds)
    finally:
        resource.prlimit(box.proc.pid, resource.RLIMIT_NOFILE, (soft, hard))
        for s in socks:
            s.close()
    t = time.time()
    box.status()
    return {"clients": len(socks), "first_answer_after_ms": round(1000 * (time.time() - t), 1)}


def bad_bytes(box, seconds):
    rnd = random.Random(7)
    answers, closed = {}, 0
    for i in range(2000):
        kind = i % 4
        if kind == 0:
            req = bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 200)))
        elif kind == 1:
            req = b"GET /" + bytes(rnd.randrange(128, 256) for _ in range(8)) + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
        elif kind == 2:
            req = b"GET / HTTP/1.1\r\nX: " + b"a" * 20000 + b"\r\n\r\n"
        else:
            req = b"GET /api/takes/%ff%00/weights.csv HTTP/1.1\r\nConnection: close\r\n\r\n"
        try:
            s = box.connect(addr(i % 200))
            s.settimeout(2)
            s.sendall(req)
            data = s.recv(64)
            s.close()
            code = data[9:12].decode(errors="replace") if data.startswith(b"HTTP/1.1") else "closed"
        except OSError:
            code = "reset"
        answers[code] = answers.get(code, 0) + 1
    return {"answers": answers}


ATTACKS = [("soak", soak), ("idle", idle), ("slowloris", slowloris), ("rapid", rapid),
           ("never_reading", never_reading), ("endless_ws", endless_ws), ("big_bodies", big_bodies),
           ("hostile_mix", hostile_mix), ("fd_exhaustion", fd_exhaustion), ("bad_bytes", bad_bytes)]


def main():
    a = parse_args()
    only = set(filter(None, a.only.split(",")))
    box = Box(a.facebox, a.source)
    results = {}
    try:
        time.sleep(2)
        base = {"rss_mb": round(box.rss_mb(), 1), "fds": box.fds()}
        st, _ = box.status()
        base["fps"] = st["fps"]
        results["baseline"] = base
        for name, attack in ATTACKS:
            if only and name not in only:
                continue
            watch = Watch(box)
            what = attack(box, a.seconds)
            seen = watch.done()
            time.sleep(3)  # timeouts and closes settle
            st, _ = box.status()
            after = {"rss_mb": round(box.rss_mb(), 1), "fds": box.fds(),
                     "connections": st["network"]["http_connections"],
                     "websocket_clients": st["websocket_clients"], "fps": st["fps"],
                     "alive": box.proc.poll() is None}
            results[name] = {"attack": what, "during": seen, "after": after}
            if not a.json:
                print("%-14s %s\n%14s during %s\n%14s after  %s" % (name, what, "", seen, "", after),
                      flush=True)
        results["final"] = {"alive": box.proc.poll() is None, "rss_mb": round(box.rss_mb(), 1)}
    finally:
        box.stop()
    if a.json:
        print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
