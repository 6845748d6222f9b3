"""contactid.Handler from Python: an accidental touch held on the tool pauses the robot until released, an
intentional soft one on a link hands over to the redundancy, too much force is an emergency stop that only
an operator clears, and a machine of one's own loads from text."""

from __future__ import annotations

import pytest

import contactid


@pytest.fixture(scope="module")
def contact_estimates(iiwa):
    """An estimate with no contact and one of a 40 N push on link 4 (along the normal) and on link 7 (inside
    the friction cone: a normal push on link 7's round flange points at axis 7, leaves τ7 = 0 and is
    explained as well by a contact on link 6, which the posterior then rightly weighs as much)."""
    sim = contactid.sim.Simulator(iiwa, seed=3)
    q = sim.random_configuration(0.3)
    est = contactid.Estimator(iiwa)
    free = est.estimate(q, [0.0] * 7)
    est.reset()
    on = {}
    for link, direction in ((4, "normal"), (7, "cone")):
        contact = sim.contact(q, link, 40.0, direction)
        on[link] = est.estimate(q, sim.torques(q, contact))
        est.reset()
    return free, on


def run(handler, steps, **context):
    """Feeds (estimate, seconds) pieces at 1 kHz; returns the states visited."""
    visited, t = [handler.state], 0.0
    for estimate, seconds in steps:
        for _ in range(int(round(seconds * 1000))):
            reaction = handler.step(estimate, t, **context)
            if reaction["state"] != visited[-1]:
                visited.append(reaction["state"])
            t += 1e-3
    return visited, reaction


def test_an_accidental_touch_pauses_until_released(contact_estimates):
    free, on = contact_estimates
    handler = contactid.Handler()
    visited, reaction = run(handler, [(free, 0.1), (on[7], 1.0)], intent="accidental", nature="soft")
    assert visited == ["non_contact", "pause_until_release"]
    assert reaction["stop"] and reaction["mode"] == "pause" and reaction["duration"] == "long"
    visited, reaction = run(handler, [(free, 0.2)], intent="accidental")
    assert visited[-1] == "non_contact" and not reaction["stop"]


def test_an_intentional_soft_link_contact_goes_redundant(contact_estimates):
    free, on = contact_estimates
    handler = contactid.Handler()
    visited, reaction = run(handler, [(free, 0.1), (on[4], 1.0)], intent="intentional", nature="soft")
    assert visited == ["non_contact", "redundant"]
    assert reaction["use_redundancy"] and reaction["follow_trajectory"] and reaction["location"] == "link"
    assert repr(handler) == 'Handler(state="redundant", mode="redundant")'


def test_too_much_force_stops_until_an_operator_clears(contact_estimates):
    free, on = contact_estimates
    # The least force of the plausible hypotheses: the exact 40 N one and nearby cells, whose forces the
    # force prior pulls a little lower.
    assert free.least_force is None and on[7].least_force == pytest.approx(40.0, rel=0.05)
    assert on[7].least_force <= 40.0 + 1e-9
    handler = contactid.Handler(force_limit=20.0)
    assert handler.step(on[7], 0.0)["mode"] == "emergency_stop"
    assert handler.step(free, 1.0)["requires_operator"]
    assert handler.step(free, 2.0, operator_clear=True)["mode"] == "non_contact"


def test_own_machines_and_bad_arguments(contact_estimates):
    free, on = contact_estimates
    handler = contactid.Handler("state idle non_contact\nstate stopped pause\ninitial idle\nidle began -> stopped\n")
    run(handler, [(on[7], 0.05)])
    assert handler.mode == "pause"
    with pytest.raises(ValueError, match="line 1"):
        contactid.Handler("state idle flying\n")
    with pytest.raises(ValueError, match="intent"):
        handler.step(free, 0.0, intent="maybe")
    with pytest.raises(ValueError, match="nature"):
        handler.step(free, 0.0, nature="squishy")
