#!/usr/bin/env python3
"""How many emulated cabs keep real time with the centre's page open.

For each N given: `sitl fleet --cabs N --duration S` (the centre's station on loopback, the
cabs on Zenoh), chromium-headless-shell showing the overview the whole time, and meanwhile
  * every cab's state rate at the centre (`GET /api/cabs`' rate_hz, sampled each second
    after a warm-up) and whether any was ever shown lost;
  * the overview's update interval in the browser (the page's own `centrePerf`, over CDP);
  * the command latency from the centre to a cab's lever echo: a lever command posted to
    the centre's `/cab/<cab>/api/command` (a query over Zenoh to that cab, which puts it on
    its emulated lever) timed to the first `crane/<cab>/state` sample, heard by a Python
    eclipse-zenoh subscriber on the fleet's endpoint, whose `lever_hoist` shows it (moved
    by more than 0.02 towards it), cabs taken in turn, presses and releases alternating;
  * the fleet process's CPU (all its threads: cabs, Zenoh, centre) and the browser's;
  * each cab's pace as the fleet prints it at the end (sim/wall, thread CPU).
Real time: every cab's sim/wall within 1 % and no cab shown lost.

Usage: python3 scripts/centre-scale.py [--sitl target/release/sitl] [--seconds 30] N...
Needs Python eclipse-zenoh and websockets (installed if missing) and chromium-headless-shell.
"""
import argparse
import asyncio
import json
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

try:
    import websockets
except ImportError:
    subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "websockets"])
    import websockets
try:
    import zenoh
except ImportError:
    subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "eclipse-zenoh"])
    import zenoh

CLK = os.sysconf("SC_CLK_TCK")


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def cpu_s(pids):
    total = 0
    for p in pids:
        try:
            with open(f"/proc/{p}/stat") as f:
                parts = f.read().rsplit(")", 1)[1].split()
            total += int(parts[11]) + int(parts[12])  # utime, stime
        except (FileNotFoundError, ProcessLookupError, IndexError):
            pass
    return total / CLK


def group_pids(pgid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if os.getpgid(int(d)) == pgid:
                    out.append(int(d))
            except ProcessLookupError:
                pass
    return out


def get(addr, path):
    with urllib.request.urlopen(f"http://{addr}{path}", timeout=5) as r:
        return json.loads(r.read())


def post(addr, path, body):
    req = urllib.request.Request(
        f"http://{addr}{path}", data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read())


def browser():
    for b in ["/usr/bin/chromium-headless-shell", "/usr/lib/chromium/chromium-headless-shell", "/usr/bin/chromium"]:
        if os.path.exists(b):
            return b
    raise SystemExit("no chromium-headless-shell (apt-get install chromium-headless-shell)")


def start_browser(url, profile):
    p = subprocess.Popen(
        [browser(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-debugging-port=0", "--window-size=1400,900", f"--user-data-dir={profile}", url],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    for line in p.stderr:
        if "DevTools listening on " in line:
            threading.Thread(target=p.stderr.read, daemon=True).start()
            return p, line.split("DevTools listening on ", 1)[1].strip()
    raise SystemExit("the browser did not start")


async def page_perf(devtools):
    """The overview's message count and intervals, from the page's centrePerf."""
    host = devtools.split("/")[2]
    targets = json.loads(urllib.request.urlopen(f"http://{host}/json/list", timeout=5).read())
    page = next(t for t in targets if t["type"] == "page")
    async with websockets.connect(page["webSocketDebuggerUrl"], max_size=None) as ws:
        await ws.send(json.dumps({"id": 1, "method": "Runtime.evaluate", "params": {
            "expression": "JSON.stringify(window.centrePerf || null)", "returnByValue": True}}))
        while True:
            m = json.loads(await ws.recv())
            if m.get("id") == 1:
                return json.loads(m["result"]["result"]["value"])


class Echoes:
    """`lever_hoist` of every cab's states as they arrive on Zenoh."""

    def __init__(self, endpoint):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.s = zenoh.open(conf)
        self.lock = threading.Condition()
        self.last = {}
        self.sub = self.s.declare_subscriber("crane/*/state", self.on)

    def on(self, sample):
        v = json.loads(sample.payload.to_string())
        with self.lock:
            self.last[v["cab"]] = (time.monotonic(), v["lever_hoist"])
            self.lock.notify_all()

    def wait(self, cab, f, timeout):
        end = time.monotonic() + timeout
        with self.lock:
            while True:
                x = self.last.get(cab)
                if x and f(x[1]):
                    return x[0]
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self.lock.wait(left)

    def close(self):
        self.sub.undeclare()
        self.s.close()


def one(sitl, n, seconds, warmup=8.0):
    http, zport = free_port(), free_port()
    addr, endpoint = f"127.0.0.1:{http}", f"tcp/127.0.0.1:{zport}"
    fleet = subprocess.Popen(
        [sitl, "fleet", "--cabs", str(n), "--http", addr, "--zenoh-listen", endpoint,
         "--duration", str(warmup + seconds + 8)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    first = fleet.stderr.readline()
    if not first.startswith("serving http://"):
        raise SystemExit(f"sitl fleet: {first}{fleet.stderr.read()}")
    err = []
    threading.Thread(target=lambda: err.extend(fleet.stderr), daemon=True).start()
    profile = tempfile.mkdtemp(prefix="centre-scale-chrome-")
    chrome, devtools = start_browser(f"http://{addr}/", profile)
    echoes = Echoes(endpoint)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30:
            tiles = get(addr, "/api/cabs")
            if len(tiles) == n and all(t["mode"] == "Ready" and not t["lost"] for t in tiles):
                break
            time.sleep(0.2)
        else:
            raise SystemExit(f"{n} cabs: not all Ready within 30 s: {tiles}")
        time.sleep(max(0.0, warmup - (time.monotonic() - t0)))
        perf0 = asyncio.run(page_perf(devtools))
        c0 = (time.monotonic(), cpu_s([fleet.pid]), cpu_s(group_pids(chrome.pid)))
        rates, lost, lat, rtt = [], set(), [], []
        k, press, next_sample = 0, True, time.monotonic()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if time.monotonic() >= next_sample:
                for t in get(addr, "/api/cabs"):
                    rates.append(t["rate_hz"])
                    if t["lost"]:
                        lost.add(t["cab"])
                next_sample += 1.0
            cab = f"cab{k % n + 1}"
            target = 0.5 if press else 0.0
            with echoes.lock:
                v0 = echoes.last.get(cab, (0, 0.0))[1]
            sent = time.monotonic()
            r = post(addr, f"/cab/{cab}/api/command", {"levers": {"hoist": target, "trolley": 0.0, "gantry": 0.0,
                                                                 "lock": False, "unlock": False}})
            rtt.append(time.monotonic() - sent)
            if r.get("ok"):
                # Moved by more than 0.02 towards the target.
                seen = echoes.wait(cab, (lambda v: v > v0 + 0.02) if press else (lambda v: v < v0 - 0.02), 2.0)
                if seen is not None:
                    lat.append(seen - sent)
            if not press:
                k += 1
            press = not press
            time.sleep(0.25)
        c1 = (time.monotonic(), cpu_s([fleet.pid]), cpu_s(group_pids(chrome.pid)))
        perf1 = asyncio.run(page_perf(devtools))
        fleet.wait(timeout=warmup + seconds + 60)
    finally:
        echoes.close()
        os.killpg(chrome.pid, 9)
        chrome.wait()
        shutil.rmtree(profile, ignore_errors=True)
        if fleet.poll() is None:
            fleet.kill()
    time.sleep(0.2)
    wall = c1[0] - c0[0]
    paces = [l for l in err if l.startswith("fleet: cab")]
    pct = [float(re.search(r"\(([\d.]+) %\)", l).group(1)) for l in paces]
    cab_cpu = [float(re.search(r"\(([\d.]+) % of a core\)", l).group(1)) for l in paces]
    msgs = perf1["messages"] - perf0["messages"]
    iv = perf1["intervals"][-min(len(perf1["intervals"]), max(msgs - 1, 1)):]
    q = lambda xs, p: sorted(xs)[min(len(xs) - 1, int(p * len(xs)))] if xs else float("nan")
    ms = lambda x: f"{1e3 * x:.1f}"
    load = open("/proc/loadavg").read().split()[0]
    ok = len(pct) == n and min(pct) >= 99.0 and not lost
    print(
        f"cabs {n}: {'REAL TIME' if ok else 'NOT real time'}; sim/wall min {min(pct):.2f} % median "
        f"{statistics.median(pct):.2f} %; lost {sorted(lost) or 'none'}; "
        f"state rate at the centre median {statistics.median(rates):.0f} Hz, min {min(rates):.0f}; "
        f"overview {msgs / wall:.1f} updates/s, interval median {q(iv, 0.5):.1f} ms p90 {q(iv, 0.9):.1f}; "
        f"CPU fleet {100 * (c1[1] - c0[1]) / wall:.0f} % of a core ({100 * (c1[1] - c0[1]) / wall / n:.1f} per cab), "
        f"cab threads median {statistics.median(cab_cpu):.1f} %, browser {100 * (c1[2] - c0[2]) / wall:.0f} %; "
        f"centre to lever echo median {ms(q(lat, 0.5))} ms p90 {ms(q(lat, 0.9))} over {len(lat)} "
        f"(command reply median {ms(q(rtt, 0.5))} ms); load {load}",
        flush=True,
    )
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sitl", default="target/release/sitl")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("cabs", type=int, nargs="+")
    a = ap.parse_args()
    for n in a.cabs:
        one(a.sitl, n, a.seconds)


if __name__ == "__main__":
    main()
