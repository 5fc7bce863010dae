"""Values a client can send that the GUI would never produce, sent over viser's own protocol."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from tests.viser_client import ViserTestClient


async def _send_and_wait_notice(c: ViserTestClient, label: str, value, needle: str) -> str:
    await c.set_value(label, value)
    text = await c.wait_for(lambda: c.notice_containing(needle), timeout=30)
    return text


@pytest.mark.parametrize(("label", "value", "needle"), [
    ("Δa [mm]", "abc", "Δa [mm]: expected a number"),
    ("Δa [mm]", None, "Δa [mm]: expected a number"),
    ("Δa [mm]", [1, 2], "Δa [mm]: expected a number"),
    ("Δa [mm]", 1e308, "Δa [mm]: expected a number from 0 to 10"),
    ("Monte Carlo samples (0 = off)", 12.5, "Monte Carlo samples (0 = off): expected a whole number"),
    ("q1 [deg]", 1e308, "q1 [deg]: expected a number from -160 to 160"),
    ("distribution", "bogus", "distribution: expected one of"),
    ("distribution", 3, "distribution: expected text"),
    ("apply to", "link 0", "apply to: expected one of"),
    ("speed [segments/s]", "NaN", "speed [segments/s]: expected a number"),
    ("auto exaggeration", "yes", "auto exaggeration: expected true or false"),
])
def test_bad_values_over_the_wire_are_refused_with_a_notification(app, label, value, needle):
    async def main():
        async with ViserTestClient(app.url) as c:
            await c.wait_for(lambda: label in c.labels and c.markdown_containing("e_g [mm]"), timeout=60)
            session = next(iter(app.sessions.values()))
            assert session.wait_idle(60)
            before = (session.state.bounds.copy(), session.state.q.copy(), session.state.distribution,
                      session.state.mc_samples, session.state.exaggeration)
            await _send_and_wait_notice(c, label, value, needle)
            assert session.wait_idle(60)
            after = (session.state.bounds, session.state.q, session.state.distribution, session.state.mc_samples,
                     session.state.exaggeration)
            for x, y in zip(before, after, strict=True):
                assert np.array_equal(x, y)
            assert session.errors == 0
            # the session goes on: a good value is applied after the bad one
            await c.set_value("Δd [mm]", 0.2)
            await c.wait_for(lambda: session.state.bounds[0, 3] == pytest.approx(2e-4), timeout=30)

    asyncio.run(main())
