#!/usr/bin/env python3
"""PyTorch reference for `cargo xtask bench sac-update`: the same SAC update at
the same sizes, on the same machine, so the speed ratio is measured side by
side instead of compared with published figures.

    python3 experiments/pytorch_sac_update.py --variant continuous --threads 1

The update follows Stable-Baselines3's `SAC.train` for one gradient step
(continuous) and CleanRL's `sac_atari.py` (discrete): entropy-coefficient loss
from the actor's current sample, twin-critic step on a target computed with
the target critics, actor step through the (just updated) critics, Polyak
update of the targets. Batches come from a filled replay buffer held as
tensors (sampling by random indices, as SB3's buffer does with NumPy).

Variants and sizes match the Rust benchmark:
- continuous: obs 32, action 6, 2 x 400, batch 256 (paper Table 5);
- pendulum:   obs 3, action 1, 2 x 256 (the Pendulum example);
- discrete:   obs 316, 7 actions, 3 x 256 (paper Table 6).

Prints the median updates/s over --reps repetitions of --updates updates,
last, as one JSON line (docs/DESIGN.md §8).
"""

import argparse
import json
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(inp, hidden, out):
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Tanh-squashed Gaussian (SB3's SquashedDiagGaussian, log-std clamp)."""

    def __init__(self, od, ad, hidden):
        super().__init__()
        self.trunk = mlp(od, hidden, 2 * ad)
        self.ad = ad

    def forward(self, obs):
        out = self.trunk(obs)
        mu, log_std = out[:, : self.ad], out[:, self.ad :]
        log_std = torch.clamp(log_std, -20.0, 2.0)
        std = log_std.exp()
        eps = torch.randn_like(mu)
        pre = mu + std * eps
        a = torch.tanh(pre)
        logp = (-0.5 * eps.pow(2) - log_std - 0.5 * torch.log(torch.tensor(2 * torch.pi))).sum(1)
        logp = logp - torch.log(1 - a.pow(2) + 1e-6).sum(1)
        return a, logp


class Parts:
    """The actor, twin critics, frozen target copies, optimisers and log α
    shared by both variants, and a filled buffer of `n` random transitions."""

    def __init__(self, actor, make_critic, od, actions, n=20_000):
        self.actor = actor
        self.q1, self.q2 = make_critic(), make_critic()
        self.t1, self.t2 = make_critic(), make_critic()
        self.t1.load_state_dict(self.q1.state_dict())
        self.t2.load_state_dict(self.q2.state_dict())
        self.tparams = list(self.t1.parameters()) + list(self.t2.parameters())
        self.qparams = list(self.q1.parameters()) + list(self.q2.parameters())
        for p in self.tparams:
            p.requires_grad_(False)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.a_opt = torch.optim.Adam(actor.parameters(), lr=3e-4)
        self.q_opt = torch.optim.Adam(self.qparams, lr=3e-4)
        self.al_opt = torch.optim.Adam([self.log_alpha], lr=3e-4)
        self.n = n
        self.obs = torch.rand(n, od) * 2 - 1
        self.nxt = torch.rand(n, od) * 2 - 1
        self.act = actions(n)
        self.done = (torch.arange(n) % 97 == 0).float()

    def polyak(self, tau=0.005):
        with torch.no_grad():
            for tp, p in zip(self.tparams, self.qparams):
                tp.mul_(1 - tau).add_(p, alpha=tau)


def continuous(od, ad, hidden, batch):
    actor = Actor(od, ad, hidden)
    P = Parts(actor, lambda: mlp(od + ad, hidden, 1), od, lambda n: torch.rand(n, ad) * 2 - 1)
    q1, q2, t1, t2, log_alpha = P.q1, P.q2, P.t1, P.t2, P.log_alpha
    target_entropy = -float(ad)
    n, obs, nxt, act = P.n, P.obs, P.nxt, P.act
    rew = torch.rand(n, 1) * 2 - 1
    done = P.done.unsqueeze(1)
    gamma = 0.99

    def step():
        idx = torch.randint(0, n, (batch,))
        o, a, r, no, d = obs[idx], act[idx], rew[idx], nxt[idx], done[idx]
        pi, logp = actor(o)
        alpha_loss = -(log_alpha * (logp + target_entropy).detach()).mean()
        P.al_opt.zero_grad()
        alpha_loss.backward()
        P.al_opt.step()
        alpha = log_alpha.detach().exp()
        with torch.no_grad():
            na, nlogp = actor(no)
            x = torch.cat([no, na], 1)
            tq = torch.min(t1(x), t2(x)) - alpha * nlogp.unsqueeze(1)
            y = r + (1 - d) * gamma * tq
        x = torch.cat([o, a], 1)
        q_loss = 0.5 * (F.mse_loss(q1(x), y) + F.mse_loss(q2(x), y))
        P.q_opt.zero_grad()
        q_loss.backward()
        P.q_opt.step()
        x = torch.cat([o, pi], 1)
        qpi = torch.min(q1(x), q2(x))
        actor_loss = (alpha * logp.unsqueeze(1) - qpi).mean()
        P.a_opt.zero_grad()
        actor_loss.backward()
        P.a_opt.step()
        P.polyak()

    return step


def discrete(od, na, hidden, batch):
    actor = mlp(od, hidden, na)
    P = Parts(actor, lambda: mlp(od, hidden, na), od, lambda n: torch.randint(0, na, (n, 1)))
    q1, q2, t1, t2, log_alpha = P.q1, P.q2, P.t1, P.t2, P.log_alpha
    # eatc-rl's default: 0.89 ln |A| (docs/DECISIONS.md)
    target_entropy = 0.89 * float(torch.log(torch.tensor(float(na))))
    n, obs, nxt, act = P.n, P.obs, P.nxt, P.act
    rew = torch.rand(n) * 2 - 1
    done = P.done
    gamma = 0.99

    def step():
        idx = torch.randint(0, n, (batch,))
        o, a, r, no, d = obs[idx], act[idx], rew[idx], nxt[idx], done[idx]
        alpha = log_alpha.detach().exp()
        with torch.no_grad():
            nlogp = F.log_softmax(actor(no), 1)
            nprob = nlogp.exp()
            tq = torch.min(t1(no), t2(no))
            v = (nprob * (tq - alpha * nlogp)).sum(1)
            y = r + (1 - d) * gamma * v
        qa1 = q1(o).gather(1, a).squeeze(1)
        qa2 = q2(o).gather(1, a).squeeze(1)
        q_loss = 0.5 * (F.mse_loss(qa1, y) + F.mse_loss(qa2, y))
        P.q_opt.zero_grad()
        q_loss.backward()
        P.q_opt.step()
        logp = F.log_softmax(actor(o), 1)
        prob = logp.exp()
        with torch.no_grad():
            mq = torch.min(q1(o), q2(o))
        actor_loss = (prob * (alpha * logp - mq)).sum(1).mean()
        P.a_opt.zero_grad()
        actor_loss.backward()
        P.a_opt.step()
        alpha_loss = (prob.detach() * (-log_alpha * (logp.detach() + target_entropy))).sum(1).mean()
        P.al_opt.zero_grad()
        alpha_loss.backward()
        P.al_opt.step()
        P.polyak()

    return step


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--variant", default="continuous", choices=["continuous", "pendulum", "discrete"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--updates", type=int, default=40)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    if args.variant == "continuous":
        step = continuous(32, 6, [400, 400], 256)
    elif args.variant == "pendulum":
        step = continuous(3, 1, [256, 256], 256)
    else:
        step = discrete(316, 7, [256, 256, 256], 256)
    for _ in range(10):
        step()
    rates = []
    for _ in range(args.reps):
        t = time.perf_counter()
        for _ in range(args.updates):
            step()
        rates.append(args.updates / (time.perf_counter() - t))
    print(
        json.dumps(
            {
                "bench": "sac-update-pytorch",
                "value": round(statistics.median(rates), 2),
                "unit": "updates/s",
                "variant": args.variant,
                "threads": args.threads,
                "torch": torch.__version__,
                "runs": [round(x, 2) for x in rates],
            }
        )
    )


if __name__ == "__main__":
    main()
