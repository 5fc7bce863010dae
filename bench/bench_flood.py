"""One tab floods the viewer while others work: how long do the others wait?

Run:  .venv/bin/python -m bench.bench_flood            (--clients 19 --seconds 10 --rate 200)

A *flooder* (a websocket client speaking viser's protocol, :mod:`tests.viser_client`) adds the
largest path the server allows (20 waypoints × 500 samples per segment), then sends the heaviest
values it can set as fast as ``--rate`` per second for ``--seconds``: Monte Carlo samples
20 000 / 19 999 and the confidence 95 / 95.1 % alternately, each of which asks for a 20 000-sample
Monte Carlo and a 9 501-pose path analysis. Meanwhile each of ``--clients`` other clients changes its
own Δa and q1 in rounds and waits until its readout shows the e_g that :mod:`kin` computes offline
for its state: the time from sending to that readout is its latency.

The clients run in a child process (as browsers would), the server in this one.
Printed: the others' latency (median, p95, max), the flooder's send rate, the server process' peak
RSS and the handler errors. Target (issue 9): p95 under 200 ms, RSS under 1.5 GB, no errors.
"""

from __future__ import annotations

import argparse
import asyncio
import re
import resource
import time

import numpy as np

import kin

MC_LABEL = "Monte Carlo samples (0 = off)"


def _readout_eg(text: str | None) -> float | None:
    m = re.search(r"\*\*e_g \[mm\]\*\* \| ([0-9.]+) \|", text or "")
    return float(m.group(1)) if m else None


async def _flooder(url, seconds: float, rate: float, connected: asyncio.Event, ready: asyncio.Event,
                   stop: asyncio.Event, out: dict) -> None:
    from tests.viser_client import ViserTestClient

    async with ViserTestClient(url) as c:
        await c.wait_for(lambda: MC_LABEL in c.labels and "add current pose as waypoint" in c.labels, timeout=120)
        await connected.wait()  # every other client has its page before the flood starts
        for i in range(20):  # the largest path: 20 waypoints at distinct poses
            await c.set_value("q1 [deg]", float(-60 + 6 * i))
            await c.set_value("add current pose as waypoint", True)
        await c.set_value("samples per segment", 500)
        ready.set()

        async def drain():  # a browser reads what the server sends: so does the flooder
            while True:
                await c.ws.recv()

        reader = asyncio.create_task(drain())
        sent, t0 = 0, time.perf_counter()
        period = 1.0 / max(rate, 1e-9)
        while rate > 0 and time.perf_counter() - t0 < seconds and not stop.is_set():
            if sent % 2:
                await c.set_value(MC_LABEL, 20000 if sent % 4 == 1 else 19999)
            else:
                await c.set_value("confidence [%]", 95.0 if sent % 4 == 0 else 95.1)
            sent += 1
            await asyncio.sleep(max(0.0, t0 + sent * period - time.perf_counter()))
        out["sent"], out["flood_s"] = sent, time.perf_counter() - t0
        reader.cancel()


async def _worker_client(url, i: int, arrived: asyncio.Queue, ready: asyncio.Event, stop: asyncio.Event, lat: list,
                         mismatches: list) -> None:
    from tests.viser_client import ViserTestClient

    robot = kin.puma560()
    async with ViserTestClient(url) as c:
        await c.wait_for(lambda: "Δa [mm]" in c.labels and c.markdown_containing("e_g [mm]"), timeout=240)
        await arrived.put(i)
        await ready.wait()
        r = 0
        while not stop.is_set():
            da = round(0.02 + 0.003 * i + 0.1 * (r % 5), 4)
            q1 = float((i * 7 + r * 13) % 120 - 60)
            q = np.radians([q1, -90, 0, 0, 0, 0])
            want = kin.worst_case(robot, q, kin.Tolerances.from_mm_deg(a=da, d=0.05, alpha=0.01, theta=0.01))
            want = round(float(want.global_error * 1e3), 4)
            t = time.perf_counter()
            await c.set_value("Δa [mm]", da)
            await c.set_value("q1 [deg]", q1)
            try:
                await c.wait_for(lambda w=want: _readout_eg(c.markdown_containing("e_g [mm]")) == w, timeout=120)
            except TimeoutError:
                mismatches.append((i, r, want, _readout_eg(c.markdown_containing("e_g [mm]"))))
                return
            lat.append(time.perf_counter() - t)
            r += 1
            await c.pump(0.05)


def drive_clients(url: str, clients: int = 19, seconds: float = 10.0, rate: float = 200.0) -> dict:
    """Run the flooder and the ``clients`` others against the viewer at ``url``; their raw figures."""

    async def main():
        connected, ready, stop = asyncio.Event(), asyncio.Event(), asyncio.Event()
        arrived: asyncio.Queue = asyncio.Queue()
        flood: dict = {}
        lat: list[float] = []
        mismatches: list = []
        workers = [asyncio.create_task(_worker_client(url, i, arrived, ready, stop, lat, mismatches))
                   for i in range(clients)]
        for _ in range(clients):
            await asyncio.wait_for(arrived.get(), 300)
        connected.set()
        ftask = asyncio.create_task(_flooder(url, seconds, rate, connected, ready, stop, flood))
        await asyncio.wait_for(ready.wait(), 300)
        await asyncio.sleep(seconds)  # the others work while the flood runs
        stop.set()  # no new rounds; rounds in flight finish (their latency counts)
        await asyncio.wait_for(asyncio.gather(ftask, *workers), 600)
        return {"flood": flood, "lat": lat, "mismatches": mismatches}

    return asyncio.run(main())


def run_flood(app, clients: int = 19, seconds: float = 10.0, rate: float = 200.0) -> dict:
    """Run the flood against a running :class:`viz.server.ArmtolServer`; return the figures.

    The clients run in a child process, as browsers would: their websocket decoding does not share
    the server's interpreter. The peak RSS is the server process' own.
    """
    import json
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "bench.bench_flood", "--clients-only", app.url, "--clients", str(clients),
           "--seconds", str(seconds), "--rate", str(rate)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 900)
    if proc.returncode != 0:
        raise RuntimeError(f"the flood clients failed:\n{proc.stderr[-3000:]}")
    raw = json.loads(proc.stdout.strip().splitlines()[-1])
    flood, lat, mismatches = raw["flood"], raw["lat"], raw["mismatches"]
    sessions = list(app.sessions.values())
    lat_ms = np.array(lat) * 1e3
    return {
        "clients": clients, "updates": int(lat_ms.size), "mismatches": mismatches,
        "median_ms": float(np.median(lat_ms)) if lat_ms.size else float("nan"),
        "p95_ms": float(np.percentile(lat_ms, 95)) if lat_ms.size else float("nan"),
        "max_ms": float(lat_ms.max()) if lat_ms.size else float("nan"),
        "flood_rate": flood.get("sent", 0) / max(flood.get("flood_s", 1e-9), 1e-9),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "errors": sum(getattr(s, "errors", 0) for s in sessions),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=19)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--clients-only", metavar="URL", help=argparse.SUPPRESS)  # the child process of run_flood
    args = ap.parse_args(argv)
    if args.clients_only:
        import json

        print(json.dumps(drive_clients(args.clients_only, args.clients, args.seconds, args.rate)))
        return 0
    from viz.server import ArmtolServer

    app = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0)
    try:
        r = run_flood(app, args.clients, args.seconds, args.rate)
    finally:
        app.stop()
    print(f"flood: 1 client at {r['flood_rate']:.0f} updates/s for {args.seconds:g} s (MC 20000 + 9501-pose path), "
          f"{r['clients']} others changing Δa and q1")
    print(f"others' latency to a correct readout over {r['updates']} updates: median {r['median_ms']:.0f} ms, "
          f"p95 {r['p95_ms']:.0f} ms, max {r['max_ms']:.0f} ms   (target p95 < 200 ms)")
    print(f"peak RSS {r['peak_rss_mb']:.0f} MB (target < 1536), handler errors {r['errors']}, "
          f"readouts that never matched {len(r['mismatches'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
