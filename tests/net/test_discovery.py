#!/usr/bin/python3
"""Discovery against a real avahi-daemon (issue 14, items 6 and 7's `facebox discover`).

A PRIVATE D-Bus system bus (dbus-daemon with a config of ours, listening on a socket in a temp
folder; libdbus finds it through DBUS_SYSTEM_BUS_ADDRESS) and a private avahi-daemon on it:
    avahi-daemon -f OUR.conf --no-drop-root --no-chroot --no-rlimits --no-proc-title
with allow-interfaces=lo. Avahi 0.8 takes the loopback interface as an mDNS interface of its own
("New relevant interface lo.IPv4"), and a browser on the same daemon sees what is published
there, so nothing needs a real network. publish-workstation/hinfo are off and host-name is ours,
so it announces nothing but the test's services.

Isolation from the host: the test re-runs itself in new network and mount namespaces
(`unshare --net --mount`; `--user --map-root-user` too when not root), so the private daemon's
port 5353 and its packets never meet a host avahi-daemon or the LAN, and a tmpfs over /run gives
it its own /run/avahi-daemon (its pid file and socket paths are compiled in). Where namespaces
are refused (a container without CAP_SYS_ADMIN) it runs as root in the host's namespaces, on lo
only, provided no host avahi-daemon is running; else it cannot run and exits 77.

Scenario, in order (each step builds on the one before; 0 is `facebox discover --help`):
  1. bus up, no avahi-daemon: `facebox discover` fails (exit != 0) and says so;
  2. two `facebox run --demo` daemons, "actor-a" and "actor-b", started before avahi-daemon:
     each logs the warning once and serves /api/status (discovery state "waiting");
  3. avahi-daemon starts: both advertise themselves (AVAHI_CLIENT_NO_FAIL) without a restart;
  4. `facebox discover --json` lists both: names, HTTP ports, remote ports, version, outputs;
  5. avahi-browse (a third-party browser) resolves both under _http._tcp and _osc._udp;
  6. a plain web server (avahi-publish) is not listed by discover (the _facebox subtype);
     a third box named "actor-a" becomes "actor-a #2" (avahi_alternative_service_name), with
     [remote] disabled it publishes no _osc._udp;
  7. avahi-daemon stops: the boxes warn, keep serving, and are advertised again when it is back;
  8. a daemon with no D-Bus system bus at all warns and serves;
  9. many boxes (issue 14 item 7): two boxes on one remote port, one broadcast /RecordStart
     from liblo's oscsend starts both, their takes' first timecodes are within one frame,
     one /RecordStop ends both, `facebox discover` lists both. (In the private namespace a
     host route for 255.255.255.255 on lo stands for a stage network's broadcast route.)
Usage: test_discovery.py FACEBOX_BINARY SOURCE_DIR
"""
import fcntl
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
import time
import unittest
import urllib.request

FACEBOX = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else "build/release/firmware-app/facebox"
SOURCE = os.path.abspath(sys.argv[2]) if len(sys.argv) > 2 else "."
NS_ENV = "FACEBOX_DISCOVERY_TEST_NS"
WARNING = "avahi-daemon is not running: the box is not discoverable; it works on"
TOOLS = ["dbus-daemon", "avahi-daemon", "avahi-browse", "avahi-publish", "oscsend"]


def skip(why):
    print("test_discovery: SKIP: " + why)
    sys.exit(77)


def host_avahi_running():
    """A host avahi-daemon (its pid file names a live process, or its socket is there)."""
    try:
        with open("/run/avahi-daemon/pid") as f:
            pid = int(f.read().strip())
        os.kill(pid, 0)
        return True
    except (OSError, ValueError):
        pass
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect("/run/avahi-daemon/socket")
        return True
    except OSError:
        return False
    finally:
        s.close()


def enter_namespaces():
    """Re-runs this script in private network and mount namespaces where that is allowed."""
    if os.environ.get(NS_ENV):
        return
    unshare = shutil.which("unshare")
    flags = ["--net", "--mount", "--propagation", "private"]
    if os.geteuid() != 0:
        flags = ["--user", "--map-root-user"] + flags
    if unshare and subprocess.run([unshare] + flags + ["true"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL).returncode == 0:
        env = dict(os.environ, **{NS_ENV: "private"})
        if os.geteuid() != 0:
            env[NS_ENV + "_USER"] = "1"
        os.execve(unshare, [unshare] + flags + [sys.executable, os.path.abspath(__file__)] +
                  sys.argv[1:], env)
    # No namespaces: only as root, beside no host avahi-daemon, on lo.
    if os.geteuid() != 0:
        skip("not root and no user namespaces (unshare --user refused): avahi-daemon cannot run")
    if host_avahi_running():
        skip("a host avahi-daemon runs and namespaces are refused: a second one would collide "
             "with its /run/avahi-daemon")
    os.environ[NS_ENV] = "host"


def add_broadcast_route(s):
    """255.255.255.255 routed to lo (SIOCADDRT, what `ip route add 255.255.255.255/32 dev lo`
    does): a new network namespace has no route a broadcast could take."""
    import ctypes

    class SockaddrIn(ctypes.Structure):
        _fields_ = [("family", ctypes.c_ushort), ("port", ctypes.c_ushort),
                    ("addr", ctypes.c_uint8 * 4), ("zero", ctypes.c_uint8 * 8)]

    class RtEntry(ctypes.Structure):  # struct rtentry, <net/route.h>
        _fields_ = [("pad1", ctypes.c_ulong), ("dst", SockaddrIn), ("gateway", SockaddrIn),
                    ("genmask", SockaddrIn), ("flags", ctypes.c_ushort), ("pad2", ctypes.c_short),
                    ("pad3", ctypes.c_ulong), ("pad4", ctypes.c_void_p), ("metric", ctypes.c_short),
                    ("dev", ctypes.c_char_p), ("mtu", ctypes.c_ulong), ("window", ctypes.c_ulong),
                    ("irtt", ctypes.c_ushort)]

    def sin(a):
        return SockaddrIn(socket.AF_INET, 0, (ctypes.c_uint8 * 4)(*a))

    SIOCADDRT, RTF_UP, RTF_HOST = 0x890B, 0x1, 0x4
    dev = ctypes.create_string_buffer(b"lo")
    rt = RtEntry(dst=sin([255] * 4), genmask=sin([255] * 4), gateway=sin([0] * 4),
                 flags=RTF_UP | RTF_HOST, dev=ctypes.cast(dev, ctypes.c_char_p))
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.ioctl(s.fileno(), SIOCADDRT, ctypes.byref(rt)) != 0:
        raise OSError(ctypes.get_errno(), "SIOCADDRT 255.255.255.255 dev lo")


def set_up_namespace():
    """In the private namespaces: lo up (a new network namespace has it down), a /run of our own."""
    if os.environ.get(NS_ENV) != "private":
        return
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1
    flags = struct.unpack("16sH14x", fcntl.ioctl(s, SIOCGIFFLAGS, struct.pack("16sH14x", b"lo", 0)))[1]
    fcntl.ioctl(s, SIOCSIFFLAGS, struct.pack("16sH14x", b"lo", flags | IFF_UP))
    add_broadcast_route(s)
    s.close()
    mount = shutil.which("mount")
    subprocess.run([mount, "-t", "tmpfs", "tmpfs", "/run"], check=True)
    os.mkdir("/run/avahi-daemon")
    if os.environ.get(NS_ENV + "_USER"):
        # Mapped root in a user namespace: avahi-daemon insists that /run/avahi-daemon belongs
        # to the user "avahi", whose real uid is not mapped here. In this mount namespace only,
        # "avahi" is uid/gid 0 (copies of passwd and group bound over the real ones).
        os.makedirs("/run/facebox-etc")
        for name, fields in (("passwd", 7), ("group", 4)):
            with open("/etc/" + name) as f:
                lines = [l for l in f.read().splitlines() if not l.startswith("avahi:")]
            lines.append("avahi:x:0:0:avahi:/run:/usr/sbin/nologin" if fields == 7 else "avahi:x:0:")
            with open("/run/facebox-etc/" + name, "w") as f:
                f.write("\n".join(lines) + "\n")
            subprocess.run([mount, "--bind", "/run/facebox-etc/" + name, "/etc/" + name], check=True)
        os.chown("/run/avahi-daemon", 0, 0)


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def wait_for(what, check, timeout=15.0):
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        last = check()
        if last:
            return last
        time.sleep(0.2)
    raise AssertionError("timed out waiting for " + what + (": %r" % (last,) if last else ""))


BUS_CONF = """<!DOCTYPE busconfig PUBLIC "-//freedesktop//DTD D-Bus Bus Configuration 1.0//EN"
 "http://www.freedesktop.org/standards/dbus/1.0/busconfig.dtd">
<busconfig>
  <type>system</type>
  <listen>unix:path={socket}</listen>
  <auth>EXTERNAL</auth>
  <policy context="default">
    <allow user="*"/>
    <allow own="*"/>
    <allow send_destination="*"/>
    <allow receive_sender="*"/>
  </policy>
</busconfig>
"""

# lo only; no workstation/hinfo records, no wide-area, IPv4 (the boxes listen on 127.0.0.1).
AVAHI_CONF = """[server]
host-name=facebox-discovery-test
use-ipv4=yes
use-ipv6=no
allow-interfaces=lo
enable-dbus=yes
ratelimit-interval-usec=1000000
ratelimit-burst=1000
[wide-area]
enable-wide-area=no
[publish]
publish-hinfo=no
publish-workstation=no
publish-addresses=yes
[reflector]
[rlimits]
"""


class Stack:
    """The private bus and avahi-daemon, and the daemons under test."""

    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="facebox_discovery_")
        self.bus_socket = os.path.join(self.dir, "system_bus_socket")
        self.env = dict(os.environ, DBUS_SYSTEM_BUS_ADDRESS="unix:path=" + self.bus_socket)
        with open(os.path.join(self.dir, "bus.conf"), "w") as f:
            f.write(BUS_CONF.format(socket=self.bus_socket))
        with open(os.path.join(self.dir, "avahi-daemon.conf"), "w") as f:
            f.write(AVAHI_CONF)
        self.bus_log = open(os.path.join(self.dir, "dbus.log"), "w")
        self.bus = subprocess.Popen(
            [shutil.which("dbus-daemon"), "--config-file=" + os.path.join(self.dir, "bus.conf"),
             "--nofork", "--nopidfile"], stdout=subprocess.DEVNULL, stderr=self.bus_log)
        wait_for("the private D-Bus socket", lambda: os.path.exists(self.bus_socket), 10)
        self.avahi = None
        self.avahi_log = None
        self.boxes = []

    def start_avahi(self):
        if self.avahi_log:
            self.avahi_log.close()
        self.avahi_log = open(os.path.join(self.dir, "avahi.log"), "w+")
        self.avahi = subprocess.Popen(
            [shutil.which("avahi-daemon"), "-f", os.path.join(self.dir, "avahi-daemon.conf"),
             "--no-drop-root", "--no-chroot", "--no-rlimits", "--no-proc-title"],
            env=self.env, stdout=self.avahi_log, stderr=subprocess.STDOUT)

        def up():
            self.avahi_log.seek(0)
            text = self.avahi_log.read()
            if self.avahi.poll() is not None:
                raise AssertionError("avahi-daemon exited:\n" + text)
            return "Server startup complete" in text

        wait_for("avahi-daemon to start", up, 15)

    def stop_avahi(self):
        self.avahi.send_signal(signal.SIGTERM)
        self.avahi.wait(10)
        self.avahi = None

    def box(self, name, remote=True, outputs=("vmc",), env=None, remote_listen=None):
        b = Box(self, name, remote, outputs, env or self.env, remote_listen)
        self.boxes.append(b)
        return b

    def discover(self, *args, env=None):
        return subprocess.run([FACEBOX, "discover"] + list(args), env=env or self.env,
                              capture_output=True, text=True, timeout=60)

    def browse(self, service_type):
        """avahi-browse -rpt: {name: (port, txt)} of the resolved entries (IPv4)."""
        r = subprocess.run([shutil.which("avahi-browse"), "-rpt", service_type], env=self.env,
                           capture_output=True, text=True, timeout=30)
        found = {}
        for line in r.stdout.splitlines():
            f = line.split(";")
            if f[0] == "=" and len(f) >= 10:
                # Names are escaped as DNS labels: "\032" is a space, "\035" a '#'.
                name = re.sub(r"\\(\d{3})", lambda m: chr(int(m.group(1))), f[3])
                found[name] = (int(f[8]), f[9])
        return found

    def close(self):
        """Stops everything; returns the daemons' problems stopping."""
        problems = [p for p in (b.close() for b in self.boxes) if p]
        for p in (self.avahi, self.bus):
            if p and p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for f in (self.avahi_log, self.bus_log):
            if f:
                f.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return problems


class Box:
    """One `facebox run --demo` with a box name, HTTP on a free port, a remote port."""

    def __init__(self, stack, name, remote, outputs, env, remote_listen=None):
        self.name = name
        self.dir = os.path.join(stack.dir, name.replace(" ", "_").replace("#", ""))
        os.makedirs(self.dir, exist_ok=True)
        self.remote_port = free_udp_port() if remote else None
        # "host:port" ([remote] listen); default 127.0.0.1 and a port of its own.
        if remote_listen:
            self.remote_port = int(remote_listen.rsplit(":", 1)[1])
        listen = remote_listen or "127.0.0.1:%d" % (self.remote_port or free_udp_port())
        with open(os.path.join(SOURCE, "config", "facebox.toml")) as f:
            config = f.read()
        config = config.replace("/var/lib/facebox/profiles", os.path.join(self.dir, "profiles"))
        config = config.replace("/var/lib/facebox/takes", os.path.join(self.dir, "takes"))
        first_output = re.search(r"^\[\[output\]\]", config, re.M).start()
        recording = re.search(r"^\[recording\]", config, re.M).start()
        config = config[:first_output] + "".join(
            '[[output]]\ntype = "%s"\ntarget = "127.0.0.1:%d"\n\n' % (t, free_udp_port())
            for t in outputs) + config[recording:]
        config = re.sub(r"^# name = .*$", 'name = "%s"' % name, config, count=1, flags=re.M)
        remote_section = re.search(r"^\[remote\]\n(?:[^\[\n].*\n|\n)*", config, re.M)
        config = config[:remote_section.start()] + "[remote]\nenabled = %s\nlisten = \"%s\"\n\n" % (
            "true" if remote else "false", listen) + config[remote_section.end():]
        self.config = os.path.join(self.dir, "facebox.toml")
        with open(self.config, "w") as f:
            f.write(config)
        self.log = open(os.path.join(self.dir, "daemon.log"), "w+")
        self.proc = subprocess.Popen([FACEBOX, "run", "--demo", "--quiet", "--config", self.config,
                                      "--listen", "127.0.0.1:0"], env=env,
                                     stdout=subprocess.DEVNULL, stderr=self.log)
        self.port = None

        def listening():
            m = re.search(r"http: listening on .* \(port (\d+)\)", self.text())
            if self.proc.poll() is not None:
                raise AssertionError("daemon %s exited:\n%s" % (name, self.text()))
            return int(m.group(1)) if m else None

        self.port = wait_for("daemon %s to listen" % name, listening, 60)

    def text(self):
        self.log.seek(0)
        return self.log.read()

    def status(self):
        with urllib.request.urlopen("http://127.0.0.1:%d/api/status" % self.port, timeout=10) as r:
            return json.loads(r.read())

    def discovery(self):
        return self.status()["box"]["discovery"]

    def wait_state(self, state, timeout=15):
        return wait_for("%s's discovery state %s" % (self.name, state),
                        lambda: (d := self.discovery())["state"] == state and d, timeout)

    def close(self):
        """Stops the daemon with SIGTERM (once); returns why that went wrong, or None."""
        if self.log.closed:
            return None
        problem = None
        self.proc.send_signal(signal.SIGTERM)
        try:
            if self.proc.wait(10) != 0:
                problem = "exit status %d after SIGTERM" % self.proc.returncode
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            problem = "still running 10 s after SIGTERM"
        log = self.text()
        if problem is None and "stopped after" not in log:
            problem = "no clean stop in the log"
        self.log.close()
        return None if problem is None else "%s: %s:\n%s" % (self.name, problem, log[-3000:])


def project_version():
    with open(os.path.join(SOURCE, "CMakeLists.txt")) as f:
        return re.search(r"project\(facebox VERSION ([0-9.]+)", f.read()).group(1)


STACK = None


def setUpModule():
    global STACK
    STACK = Stack()


def tearDownModule():
    problems = STACK.close()
    if problems:
        raise AssertionError("a daemon did not stop cleanly: " + "\n".join(problems))


class Discovery(unittest.TestCase):
    # unittest runs the methods in name order: the steps of the scenario above.
    a = b = None

    def test_0_discover_has_help(self):
        r = STACK.discover("--help")
        self.assertEqual(r.returncode, 0, r.stderr)
        for option in ("--timeout", "--json"):
            self.assertIn(option, r.stdout)

    def test_1_discover_without_avahi_daemon_fails_and_says_so(self):
        r = STACK.discover("--timeout", "1")
        self.assertNotEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("avahi-daemon is not running", r.stderr)

    def test_2_boxes_without_avahi_daemon_warn_once_and_serve(self):
        Discovery.a = STACK.box("actor-a", outputs=("livelink", "vmc"))
        Discovery.b = STACK.box("actor-b", outputs=("vmc",))
        for box in (Discovery.a, Discovery.b):
            status = box.status()
            self.assertEqual(status["box"]["name"], box.name)
            d = wait_for("the warning in the status", lambda: (d := box.discovery())["warning"] and d)
            self.assertEqual(d["state"], "waiting")
            self.assertTrue(d["warning"].startswith(WARNING), d)
            self.assertEqual(box.text().count(WARNING), 1, box.text())

    def test_3_avahi_daemon_starts_and_both_are_advertised(self):
        STACK.start_avahi()
        for box in (Discovery.a, Discovery.b):
            d = box.wait_state("advertised")
            self.assertEqual(d["name"], box.name)
            self.assertEqual(d["warning"], "")
            self.assertIn('discovery: advertised as "%s"' % box.name, box.text())

    def test_4_facebox_discover_lists_both(self):
        r = STACK.discover("--json", "--timeout", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        boxes = {b["service"]: b for b in json.loads(r.stdout)["boxes"]}
        version = project_version()
        for box, outputs in ((Discovery.a, ["livelink", "vmc"]), (Discovery.b, ["vmc"])):
            self.assertIn(box.name, boxes, r.stdout)
            found = boxes[box.name]
            self.assertEqual(found["name"], box.name)
            self.assertEqual(found["port"], box.port)
            self.assertEqual(found["address"], "127.0.0.1")
            self.assertEqual(found["remote_port"], box.remote_port)
            self.assertEqual(found["version"], version)
            self.assertEqual(found["outputs"], outputs)
            self.assertEqual(found["url"], "http://127.0.0.1:%d/" % box.port)
        # The plain listing: one line per box, its address:port and remote port.
        text = STACK.discover("--timeout", "1")
        self.assertEqual(text.returncode, 0, text.stderr)
        for box in (Discovery.a, Discovery.b):
            line = [l for l in text.stdout.splitlines() if l.startswith(box.name + " ")]
            self.assertEqual(len(line), 1, text.stdout)
            self.assertIn("127.0.0.1:%d" % box.port, line[0])
            self.assertTrue(line[0].rstrip().endswith(str(box.remote_port)), line[0])

    def test_5_avahi_browse_sees_both(self):
        http = STACK.browse("_http._tcp")
        osc = STACK.browse("_osc._udp")
        for box in (Discovery.a, Discovery.b):
            self.assertIn(box.name, http, http)
            port, txt = http[box.name]
            self.assertEqual(port, box.port)
            for record in ('"name=%s"' % box.name, '"version=%s"' % project_version(),
                           '"remote=%d"' % box.remote_port, '"path=/"'):
                self.assertIn(record, txt)
            self.assertEqual(osc[box.name][0], box.remote_port, osc)
        self.assertIn('"outputs=livelink,vmc"', http["actor-a"][1])

    def test_6_subtype_filter_and_name_collision(self):
        web = subprocess.Popen([shutil.which("avahi-publish"), "-s", "stage web server",
                                "_http._tcp", "8099", "path=/"], env=STACK.env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            twin = STACK.box("actor-a", remote=False)
            d = twin.wait_state("advertised")
            self.assertEqual(d["name"], "actor-a #2")
            self.assertIn('the name "actor-a" is taken', twin.text())
            wait_for("avahi-browse to see the web server",
                     lambda: "stage web server" in STACK.browse("_http._tcp"))
            r = STACK.discover("--json", "--timeout", "2")
            boxes = {b["service"]: b for b in json.loads(r.stdout)["boxes"]}
            self.assertNotIn("stage web server", boxes, "not a facebox: no _facebox subtype")
            self.assertIn("actor-a #2", boxes, r.stdout)
            self.assertEqual(boxes["actor-a #2"]["name"], "actor-a")
            self.assertEqual(boxes["actor-a #2"]["port"], twin.port)
            self.assertIsNone(boxes["actor-a #2"]["remote_port"])
            self.assertEqual(boxes["actor-a"]["port"], Discovery.a.port)
            self.assertNotIn("actor-a #2", STACK.browse("_osc._udp"), "[remote] disabled")
            self.assertIsNone(twin.close())
        finally:
            web.terminate()
            web.wait(10)

    def test_7_avahi_daemon_goes_away_and_comes_back(self):
        STACK.stop_avahi()
        d = Discovery.a.wait_state("waiting")
        self.assertTrue(d["warning"].startswith(WARNING), d)
        self.assertIn("it was running and stopped", Discovery.a.text())
        self.assertGreater(Discovery.a.status()["frames"], 0, "the box works on")
        STACK.start_avahi()
        for box in (Discovery.a, Discovery.b):
            box.wait_state("advertised")
        r = STACK.discover("--json", "--timeout", "2")
        names = sorted(b["service"] for b in json.loads(r.stdout)["boxes"])
        self.assertEqual(names, ["actor-a", "actor-b"], r.stdout)

    def test_8_no_dbus_system_bus_at_all(self):
        env = dict(os.environ, DBUS_SYSTEM_BUS_ADDRESS="unix:path=" + os.path.join(STACK.dir, "no-bus"))
        lone = STACK.box("actor-c", env=env)
        d = wait_for("the warning", lambda: (d := lone.discovery())["warning"] and d)
        self.assertEqual(d["state"], "waiting")
        self.assertTrue(d["warning"].startswith(WARNING), d)
        self.assertIn(WARNING, lone.text())
        self.assertEqual(lone.status()["box"]["name"], "actor-c")
        r = STACK.discover("--timeout", "1", env=env)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("avahi-daemon is not running", r.stderr)
        self.assertIsNone(lone.close())

    def test_9_one_broadcast_starts_and_stops_every_box(self):
        port = free_udp_port()
        boxes = [STACK.box(n, remote_listen="0.0.0.0:%d" % port) for n in ("stage-1", "stage-2")]
        for b in boxes:
            wait_for("%s to track" % b.name, lambda b=b: b.status()["fps"] > 5, 60)

        def broadcast(*verb):
            subprocess.run([shutil.which("oscsend"), "255.255.255.255", str(port)] + list(verb),
                           check=True, timeout=10)

        broadcast("/RecordStart", "si", "Scene 9", "3")
        for b in boxes:
            wait_for("%s to record" % b.name, lambda b=b: b.status()["take"]["recording"], 15)
        time.sleep(1.5)
        broadcast("/RecordStop")
        for b in boxes:
            wait_for("%s to stop" % b.name, lambda b=b: not b.status()["take"]["recording"], 15)
        takes = [b.status()["take"] for b in boxes]
        for b, t in zip(boxes, takes):
            self.assertEqual((t["state"], t["slate"], t["take_number"], t["subject"]),
                             ("complete", "Scene 9", 3, b.name), t)
            self.assertEqual(t["livelink_csv"], "Scene 9_3_%s.csv" % b.name)
            self.assertGreater(t["frames"], 20, t)

        def frame_of_day(tc):
            h, m, sec, f = (int(x) for x in tc.split(":"))
            return ((h * 60 + m) * 60 + sec) * 30 + f  # [timecode] rate = 30 (the default)

        starts = [frame_of_day(t["timecode_start"]) for t in takes]
        self.assertLessEqual(abs(starts[0] - starts[1]), 1,
                             "first timecodes %s within one frame" % [t["timecode_start"] for t in takes])
        r = STACK.discover("--json", "--timeout", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        names = {b["service"] for b in json.loads(r.stdout)["boxes"]}
        self.assertTrue({"stage-1", "stage-2"} <= names, r.stdout)
        for b in boxes:
            self.assertIsNone(b.close())


if __name__ == "__main__":
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        # tests/requirements.txt lists them (test_requirements fails where they are missing).
        skip("not installed: " + ", ".join(missing))
    enter_namespaces()
    set_up_namespace()
    print("test_discovery: running in %s namespaces" % os.environ[NS_ENV])
    unittest.main(argv=[sys.argv[0], "-v"])
