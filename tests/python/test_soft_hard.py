"""The Soft/Hard classifier from Python: the Rust inference of the bundled network against a NumPy forward
pass written from the text form, the shared input normalisation, the verdict's life cycle, the simulated
episodes' labels, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import contactid

NETWORK = Path(contactid.__file__).parent / "data" / "iiwa" / "soft_hard_network.txt"


def read_network(path: Path):
    """The text form parsed independently of the Rust reader: (window, convolutions, dense, bias)."""
    words = []
    for line in path.read_text().splitlines():
        words += line.split("#")[0].split()
    assert words[:2] == ["contactid-nature", "1"]
    header = dict(zip(words[2:8:2], words[3:8:2]))
    at, convolutions = 8, []
    while words[at] == "conv":
        inputs, outputs, kernel, stride = map(int, words[at + 1 : at + 5])
        at += 5
        w = np.array(words[at : at + outputs * inputs * kernel], dtype=float).reshape(outputs, inputs, kernel)
        at += w.size
        b = np.array(words[at : at + outputs], dtype=float)
        at += outputs
        convolutions.append((w, b, stride))
    assert words[at] == "dense"
    width = int(words[at + 1])
    dense = np.array(words[at + 2 : at + 2 + width], dtype=float)
    bias = float(words[at + 2 + width])
    return int(header["window"]), convolutions, dense, bias


def forward(network, window: np.ndarray) -> float:
    _, convolutions, dense, bias = read_network(network) if isinstance(network, Path) else network
    norms = np.linalg.norm(window, axis=1)
    x = np.vstack([window.T, norms]) / norms.max()
    for w, b, stride in convolutions:
        kernel = w.shape[2]
        padded = np.pad(x, ((0, 0), (kernel // 2, kernel // 2)))
        length = -(-x.shape[1] // stride)
        y = np.empty((w.shape[0], length))
        for t in range(length):
            y[:, t] = b + np.einsum("oij,ij->o", w, padded[:, t * stride : t * stride + kernel])
        x = np.maximum(y, 0.0)
    return float(1.0 / (1.0 + np.exp(-(dense @ x.mean(axis=1) + bias))))


@pytest.fixture(scope="module")
def episodes():
    robot = contactid.Robot.iiwa14_2k()
    return contactid.simulate_nature_episodes(robot, 5_000_000, 60)


@pytest.mark.parametrize("torques", ["sensors", "observer"])
def test_the_rust_inference_is_the_networks_arithmetic(episodes, torques):
    file = NETWORK if torques == "sensors" else NETWORK.with_name("soft_hard_network_observer.txt")
    network = read_network(file)
    classifier = contactid.NatureClassifier.iiwa14(torques=torques)
    assert classifier.window == network[0] == episodes["torques"].shape[1]
    for window in episodes["torques"]:
        assert classifier.probability_hard(window) == pytest.approx(forward(network, window), abs=1e-12)


def test_the_input_is_shared_with_training(episodes):
    window = episodes["torques"][0]
    norms = np.linalg.norm(window, axis=1)
    expected = np.vstack([window.T, norms]) / norms.max()
    np.testing.assert_allclose(contactid.nature_input(window), expected, rtol=0, atol=1e-15)


def test_episodes_carry_their_labels(episodes):
    hard = np.asarray(episodes["hard"])
    stiffness = episodes["stiffness"]
    assert len(hard) + episodes["undetected"] == 60
    assert np.all((stiffness >= 1e5) == hard)
    assert np.all((stiffness[~hard] >= 1e3) & (stiffness[~hard] <= 1e4))
    assert set(episodes["approach"]) == {"pressing", "collision"}
    assert episodes["torques"].shape[1:] == (64, 7)
    # Every window opens on a torque at its 4σ threshold.
    sigma = np.asarray(contactid.IIWA_TORQUE_SIGMA)
    assert np.all(np.any(np.abs(episodes["torques"][:, 0, :]) >= 4 * sigma, axis=1))


def test_a_contact_is_classified_once_its_window_is_complete(episodes):
    classifier = contactid.NatureClassifier.iiwa14(release=20)
    window = episodes["torques"][0]
    verdicts = [classifier.update(tau) for tau in window]
    assert verdicts[:-1] == [None] * (len(window) - 1)
    expected = "hard" if classifier.probability_hard(window) >= 0.5 else "soft"
    assert verdicts[-1] == classifier.nature == expected
    assert classifier.p_hard == pytest.approx(classifier.probability_hard(window), abs=0)
    for _ in range(19):
        assert classifier.update(np.zeros(7)) == expected
    assert classifier.update(np.zeros(7)) is None
    assert classifier.p_hard is None


def test_the_verdict_feeds_the_handler(episodes):
    """A contact on the tool classified hard in an intentional segment: obstacle avoidance (§5.2.2)."""
    robot = contactid.Robot.iiwa14_2k()
    classifier = contactid.NatureClassifier.iiwa14()
    hard = [w for w, h in zip(episodes["torques"], episodes["hard"]) if h]
    window = max(hard, key=classifier.probability_hard)
    sim = contactid.sim.Simulator(robot, seed=3)
    q = sim.random_configuration(0.3)
    estimate = contactid.Estimator(robot).estimate(q, sim.torques(q, sim.contact(q, 7, 40.0, "normal")))
    handler = contactid.Handler()
    for i, tau in enumerate(window):
        reaction = handler.step(estimate, 0.001 * i, intent="intentional", nature=classifier.update(tau))
    assert classifier.nature == "hard"
    assert reaction["nature"] == "hard" and reaction["location"] == "tool"
    assert reaction["mode"] == "obstacle_avoidance"


def test_bad_input_is_refused(tmp_path):
    classifier = contactid.NatureClassifier.iiwa14()
    with pytest.raises(ValueError, match="finite"):
        classifier.update([0.0, 0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="entries"):
        classifier.update(np.zeros(6))
    with pytest.raises(ValueError, match="window"):
        classifier.probability_hard(np.zeros((10, 7)))
    with pytest.raises(FileNotFoundError, match=r"missing\.txt: No such file"):
        contactid.NatureClassifier(tmp_path / "missing.txt")
    with pytest.raises(ValueError, match="torques"):
        contactid.NatureClassifier.iiwa14(torques="guess")
    broken = tmp_path / "broken.txt"
    broken.write_text(NETWORK.read_text()[:5000])
    with pytest.raises(ValueError, match="line"):
        contactid.NatureClassifier(broken)
    with pytest.raises(ValueError):
        contactid.simulate_nature_episodes(contactid.Robot.iiwa14_2k(), 0, 1, links=[])
