"""Today's online-learning step as autograd computes it: the reference the hand-written
backward of ``bodyimage.selfimage.learning._train_stacked`` must equal bit for bit.

A copy of that function as of commit 79d95b1 (``torch.optim.Adam(fused=True)`` and
``loss.backward()``), kept here unchanged so that the tests compare the fast update against it.
"""

from __future__ import annotations

import numpy as np
import torch

from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.learning import TRAIN_DTYPE, _block, _GroupBatches, adam_state
from bodyimage.selfimage.network import DTYPE, one_hidden_layer


def train_stacked(
    body_image: BodyImage,
    plans: list[_GroupBatches],
    lr: float,
    memory: dict | None = None,
    huber_delta: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Adam on the groups of ``plans`` together; returns each group's first and last loss."""
    nets = [body_image.networks[p.group] for p in plans]
    n_groups, n_steps = len(plans), plans[0].n_steps
    n_in = max(2 * n.n_muscles for n in nets)
    n_hidden = max(n.hidden_size for n in nets)
    n_out = max(n.n_joints for n in nets)
    n_batch = max(p.weights.shape[1] for p in plans)
    z = torch.zeros(n_steps, n_groups, n_batch, n_in, dtype=TRAIN_DTYPE)
    y = torch.zeros(n_steps, n_groups, n_batch, n_out, dtype=TRAIN_DTYPE)
    w = torch.zeros(n_steps, n_groups, n_batch, 1, dtype=TRAIN_DTYPE)
    mask = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    scale = torch.ones(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    centre = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    w1 = torch.zeros(n_groups, n_in, n_hidden, dtype=TRAIN_DTYPE)
    b1 = torch.zeros(n_groups, 1, n_hidden, dtype=TRAIN_DTYPE)
    w2 = torch.zeros(n_groups, n_hidden, n_out, dtype=TRAIN_DTYPE)
    b2 = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    shapes = []
    with torch.no_grad():
        for k, (plan, net) in enumerate(zip(plans, nets, strict=True)):
            ni, nh, no, nb = 2 * net.n_muscles, net.hidden_size, net.n_joints, plan.weights.shape[1]
            shapes.append((ni, nh, no))
            z[:, k, :nb, :ni] = net.normalise(
                torch.as_tensor(plan.lengths, dtype=DTYPE),
                torch.as_tensor(plan.tensions, dtype=DTYPE),
            )
            y[:, k, :nb, :no] = torch.as_tensor(plan.angles, dtype=TRAIN_DTYPE)
            wk = torch.as_tensor(plan.weights, dtype=TRAIN_DTYPE)
            w[:, k, :nb, 0] = wk / (wk.sum(dim=1, keepdim=True) * no)
            mask[k, 0, :no] = 1.0
            scale[k, 0, :no] = net.output_scale
            centre[k, 0, :no] = net.output_centre
            w1[k, :ni, :nh] = net.hidden.weight.T
            b1[k, 0, :nh] = net.hidden.bias
            w2[k, :nh, :no] = net.output.weight.T
            b2[k, 0, :no] = net.output.bias
    params = [w1, b1, w2, b2]
    for p in params:
        p.requires_grad_(True)
    opt = torch.optim.Adam(params, lr=lr, fused=True)
    saved = [memory.get(p.group) for p in plans] if memory is not None else []
    if any(saved):
        state = opt.state_dict()
        for i, param in enumerate(params):
            moments = {}
            for moment in ("exp_avg", "exp_avg_sq"):
                stacked = torch.zeros_like(param)
                for k, ((ni, nh, no), group) in enumerate(zip(shapes, saved, strict=True)):
                    stacked[k][_block(i, ni, nh, no)] = group[moment][i]
                moments[moment] = stacked
            step = torch.tensor(float(saved[0]["step"]), dtype=torch.float32)
            state["state"][i] = {"step": step, **moments}
        opt.load_state_dict(state)
    losses = []
    for step in range(n_steps):
        out = one_hidden_layer(z[step], w1, b1, w2, b2)
        diff = (out * scale + centre - y[step]) * mask
        if huber_delta is None:
            err = diff**2
        else:  # 2 × torch's Huber: e² inside ±delta, as the squared error
            err = 2.0 * torch.nn.functional.huber_loss(
                diff, torch.zeros_like(diff), reduction="none", delta=huber_delta
            )
        per_group = (w[step] * err).sum(dim=(1, 2))
        opt.zero_grad()
        per_group.sum().backward()
        opt.step()
        if step == 0 or step == n_steps - 1:
            losses.append(per_group.detach().numpy().copy())
    if memory is not None:
        state = [opt.state[p] for p in params]
        for k, (plan, (ni, nh, no)) in enumerate(zip(plans, shapes, strict=True)):
            memory[plan.group] = adam_state(
                float(state[0]["step"]),
                *(
                    [st[m][k][_block(i, ni, nh, no)].detach().clone() for i, st in enumerate(state)]
                    for m in ("exp_avg", "exp_avg_sq")
                ),
            )
    with torch.no_grad():
        for k, (net, (ni, nh, no)) in enumerate(zip(nets, shapes, strict=True)):
            net.hidden.weight.copy_(w1[k, :ni, :nh].T)
            net.hidden.bias.copy_(b1[k, 0, :nh])
            net.output.weight.copy_(w2[k, :nh, :no].T)
            net.output.bias.copy_(b2[k, 0, :no])
    return losses[0], losses[-1]
