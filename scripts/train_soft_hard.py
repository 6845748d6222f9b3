#!/usr/bin/env python3
"""Trains the Soft/Hard network (thesis §5.2.3, Fig. 5.3) on simulated contacts and writes its text form.

    pip install torch numpy && pip install .      # once
    python scripts/train_soft_hard.py             # writes python/contactid/data/iiwa/soft_hard_network.txt
    python scripts/train_soft_hard.py --observer-gain 50   # … soft_hard_network_observer.txt

The episodes are simulated, not recorded: the bundled iiwa 14 in closed loop under joint impedance control
with sensor noise, soft (1-10 kN/m) and hard (100-500 kN/m) contacts either pressing the arm or standing in
its way, as the joint torque sensors report τ_ext or, with ``--observer-gain``, as the momentum observer
estimates it from the noisy joint measurements (``contactid.simulate_nature_episodes``; the physics is in
``contact_core::interaction_episodes``). Seeds 0..TRAIN train the network, TRAIN..TRAIN+VALIDATION pick the
epoch; the held-out figure comes from other seeds, run in Rust by ``contactid eval-soft-hard``.

The network reads ``contactid.nature_input(window)`` — the same normalisation the Rust inference applies —
and its layers are those the text form describes: convolutions with ReLU, the mean over time, one logit.
Before writing, the script checks that the Rust inference of the written file gives torch's probabilities.
"""

import argparse
import pathlib
import time

import numpy as np
import torch

import contactid

REPO = pathlib.Path(__file__).resolve().parent.parent
DATA = REPO / "python" / "contactid" / "data" / "iiwa"

WINDOW = 64
# (outputs, kernel, stride) of each convolution
CONVOLUTIONS = [(32, 7, 2), (32, 5, 2), (32, 5, 2), (32, 3, 2)]


class Network(torch.nn.Module):
    def __init__(self, joints):
        super().__init__()
        layers, width = [], joints + 1
        for outputs, kernel, stride in CONVOLUTIONS:
            layers += [
                torch.nn.Conv1d(width, outputs, kernel, stride=stride, padding=kernel // 2),
                torch.nn.ReLU(),
            ]
            width = outputs
        self.features = torch.nn.Sequential(*layers)
        self.dense = torch.nn.Linear(width, 1)

    def forward(self, x):
        return self.dense(self.features(x).mean(dim=2)).squeeze(1)


def episodes(robot, start, count, observer_gain):
    t = time.time()
    data = contactid.simulate_nature_episodes(robot, start, count, window=WINDOW, observer_gain=observer_gain)
    x = np.stack([contactid.nature_input(w) for w in data["torques"]])
    y = np.asarray(data["hard"], dtype=np.float64)
    print(
        f"seeds {start}..{start + count}: {len(y)} windows ({data['undetected']} never felt), "
        f"{np.mean(y):.2f} hard, {time.time() - t:.1f} s"
    )
    return x, y, data


def accuracy(model, x, y):
    with torch.no_grad():
        logits = model(torch.as_tensor(x, dtype=torch.float32))
    return float(np.mean((logits.numpy() >= 0) == (y >= 0.5)))


def text_form(model, joints, period, observer_gain):
    numbers = lambda t: " ".join(repr(float(v)) for v in t.detach().double().flatten())  # noqa: E731
    torques = "joint torque sensors" if observer_gain is None else f"the momentum observer, K_O = {observer_gain}/s"
    lines = [
        "contactid-nature 1",
        "# Soft/Hard network for the iiwa 14 at 1 kHz, trained on simulated contacts (not on recorded data)",
        f"# as {torques} report them, by scripts/train_soft_hard.py.",
        f"joints {joints}",
        f"window {WINDOW}",
        f"period {period}",
    ]
    for layer in model.features:
        if isinstance(layer, torch.nn.Conv1d):
            outputs, inputs, kernel = layer.weight.shape
            lines += [
                f"conv {inputs} {outputs} {kernel} {layer.stride[0]}",
                numbers(layer.weight),
                numbers(layer.bias),
            ]
    lines += [f"dense {model.dense.in_features}", numbers(model.dense.weight), numbers(model.dense.bias)]
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--train", type=int, default=40000, help="training episodes (seeds 0..TRAIN)")
    parser.add_argument("--validation", type=int, default=4000, help="episodes that pick the epoch")
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1, help="torch's seed (initial weights, batches)")
    parser.add_argument(
        "--observer-gain",
        type=float,
        help="train on the momentum observer's torques of this gain [1/s] instead of the joint torque sensors'",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=pathlib.Path,
        help="default: soft_hard_network.txt, or soft_hard_network_observer.txt with --observer-gain, in " + str(DATA),
    )
    args = parser.parse_args()
    name = "soft_hard_network.txt" if args.observer_gain is None else "soft_hard_network_observer.txt"
    output = args.output or DATA / name

    torch.manual_seed(args.seed)
    robot = contactid.Robot.iiwa14_2k()
    joints = len(robot.joint_names)
    x_train, y_train, _ = episodes(robot, 0, args.train, args.observer_gain)
    x_val, y_val, _ = episodes(robot, args.train, args.validation, args.observer_gain)

    model = Network(joints)
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, args.epochs)
    loss = torch.nn.BCEWithLogitsLoss()
    xt = torch.as_tensor(x_train, dtype=torch.float32)
    yt = torch.as_tensor(y_train, dtype=torch.float32)
    best = (-1.0, None)
    for epoch in range(args.epochs):
        model.train()
        order = torch.randperm(len(yt))
        for batch in order.split(256):
            optimiser.zero_grad()
            loss(model(xt[batch]), yt[batch]).backward()
            optimiser.step()
        schedule.step()
        model.eval()
        train_acc, val_acc = accuracy(model, x_train, y_train), accuracy(model, x_val, y_val)
        if val_acc > best[0]:
            best = (val_acc, {k: v.clone() for k, v in model.state_dict().items()})
        print(f"epoch {epoch + 1:3d}: train {train_acc:.4f}  validation {val_acc:.4f}")
    model.load_state_dict(best[1])
    print(f"kept the epoch with validation accuracy {best[0]:.4f}")

    text = text_form(model, joints, 1e-3, args.observer_gain)
    output.write_text(text)
    # The Rust inference of the written file must be torch's (in float64).
    check = contactid.NatureClassifier(output)
    _, _, data = episodes(robot, args.train, 200, args.observer_gain)
    model = model.double()
    with torch.no_grad():
        x = torch.as_tensor(np.stack([contactid.nature_input(w) for w in data["torques"]]))
        torch_p = torch.sigmoid(model(x)).numpy()
    rust_p = np.array([check.probability_hard(w) for w in data["torques"]])
    gap = float(np.max(np.abs(rust_p - torch_p)))
    print(f"wrote {output} ({len(text)} bytes); Rust vs torch probabilities differ by {gap:.1e} at most")
    assert gap < 1e-9, gap


if __name__ == "__main__":
    main()
