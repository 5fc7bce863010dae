"""Twenty simultaneous clients, each moving its own controls for a bounded time."""

from __future__ import annotations

import asyncio
import re
import time

import numpy as np

import kin
from tests.viser_client import ViserTestClient

N_CLIENTS = 20


def readout_eg(text: str) -> float:
    return float(re.search(r"\*\*e_g \[mm\]\*\* \| ([0-9.]+) \|", text).group(1))


async def one_client(app, i: int, done: asyncio.Queue, release: asyncio.Event, rounds: int = 3) -> dict:
    async with ViserTestClient(app.url) as c:
        await c.wait_for(lambda: "Δa [mm]" in c.labels and c.markdown_containing("e_g [mm]"), timeout=60)
        for r in range(rounds):
            da = round(0.02 + 0.01 * i + 0.1 * r, 4)
            q1 = float(i - 10 + r)
            await c.set_value("Δa [mm]", da)
            await c.set_value("q1 [deg]", q1)
            q = np.radians([q1, -90, 0, 0, 0, 0])
            tol = kin.Tolerances.from_mm_deg(a=da, d=0.05, alpha=0.01, theta=0.01)
            want = kin.worst_case(kin.puma560(), q, tol).global_error * 1e3

            def matches(want=want):
                text = c.markdown_containing("e_g [mm]")
                return text is not None and abs(readout_eg(text) - want) < 5e-4

            await c.wait_for(matches, timeout=60)
        await done.put(i)
        await release.wait()  # stay connected until the server-side checks are done
        return {"client": i, "updates": c.updates, "last": readout_eg(c.markdown_containing("e_g [mm]"))}


def test_twenty_clients_each_see_their_own_numbers(app):
    stats = {}

    async def main():
        done, release = asyncio.Queue(), asyncio.Event()
        tasks = [asyncio.create_task(one_client(app, i, done, release)) for i in range(N_CLIENTS)]

        async def checker():
            for _ in range(N_CLIENTS):
                await done.get()
            stats["sessions"] = len(app.sessions)
            stats["errors"] = sum(s.errors for s in app.sessions.values())
            stats["latency"] = [s.last_update_s for s in app.sessions.values()]
            release.set()

        await asyncio.wait_for(asyncio.gather(checker(), *tasks), 240)
        return [t.result() for t in tasks]

    t0 = time.time()
    results = asyncio.run(main())
    elapsed = time.time() - t0
    assert len(results) == N_CLIENTS and stats["sessions"] == N_CLIENTS
    assert len({r["last"] for r in results}) == N_CLIENTS  # every client ended on its own state
    assert stats["errors"] == 0
    lat = stats["latency"]
    print(f"\n{N_CLIENTS} clients x 3 rounds in {elapsed:.1f} s; last server update per session: "
          f"median {np.median(lat) * 1e3:.1f} ms, max {np.max(lat) * 1e3:.1f} ms")


def test_a_flooding_tab_only_slows_itself(app):
    """19 tabs work while one floods the server with its heaviest values (bench/bench_flood.py).

    The issue's figure before this design: the others' next update took 21 s; here they keep
    answering. Bounds are generous (a shared machine); the benchmark prints the real figures.
    """
    from bench.bench_flood import run_flood

    r = run_flood(app, clients=19, seconds=10.0, rate=200.0)
    print(f"\nflood at {r['flood_rate']:.0f}/s: others' latency median {r['median_ms']:.0f} ms, p95 {r['p95_ms']:.0f} ms, "
          f"max {r['max_ms']:.0f} ms over {r['updates']} updates; peak RSS {r['peak_rss_mb']:.0f} MB")
    assert r["flood_rate"] > 100
    assert not r["mismatches"], r["mismatches"][:3]  # every readout equals kin's number for its own state
    assert r["updates"] >= 19 * 3
    assert r["p95_ms"] < 2000 and r["errors"] == 0
    assert r["peak_rss_mb"] < 1536
