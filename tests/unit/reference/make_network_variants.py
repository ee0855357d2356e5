#!/usr/bin/python3
"""PyTorch references for the network plugins' variants: the tqn plugin's design switches (attend_over,
d_model, positional_encoding, norm_first, encoder_layers / decoder_layers = 0, share_layers) and the
Q heads' (dueling streams, noisy layers) of mlp and tqn. For each case, a PyTorch model with the
plugin's parameter names, its state dict, its parameter count and its outputs in eval mode on a
batch of 16 and of 1. Small widths (dim_feedforward 16, head [8]) keep the file small.

Run with Debian's python3-torch (1.13, the version LibTorch 1.13 matches), from any directory:
    /usr/bin/python3 tests/unit/reference/make_network_variants.py
It rewrites network_variants.json beside itself, the same bytes every time."""
import json
import math
import os

import torch
from torch import nn

OBS, ACTIONS, FEEDFORWARD, HIDDEN = 6, 3, 16, [8]


class NoisyLinear(nn.Module):
    """Factorised Gaussian noise (Fortunato et al. 2018) with the plugins' names; its noise is a
    buffer, here drawn once and kept (the plugins draw it when the trainer asks)."""

    def __init__(self, n_in, n_out, sigma0=0.5):
        super().__init__()
        bound, sigma = n_in ** -0.5, sigma0 * n_in ** -0.5
        self.weight_mu = nn.Parameter(torch.empty(n_out, n_in).uniform_(-bound, bound))
        self.weight_sigma = nn.Parameter(torch.full((n_out, n_in), sigma))
        self.bias_mu = nn.Parameter(torch.empty(n_out).uniform_(-bound, bound))
        self.bias_sigma = nn.Parameter(torch.full((n_out,), sigma))
        f = lambda e: e.sign() * e.abs().sqrt()
        e_in, e_out = f(torch.randn(n_in)), f(torch.randn(n_out))
        self.register_buffer("weight_epsilon", torch.outer(e_out, e_in))
        self.register_buffer("bias_epsilon", e_out.clone())

    def forward(self, x):
        return nn.functional.linear(x, self.weight_mu + self.weight_sigma * self.weight_epsilon,
                                    self.bias_mu + self.bias_sigma * self.bias_epsilon)


class Head(nn.Module):
    """ReLU layers fc1..fcN, then fc{N+1}, or the dueling streams value and advantage."""

    def __init__(self, owner, n_in, hidden, dueling=False, noisy=False):
        super().__init__()
        make = NoisyLinear if noisy else nn.Linear
        self.layers = []
        for width in hidden:
            self.layers.append(f"fc{len(self.layers) + 1}")
            setattr(owner, self.layers[-1], make(n_in, width))
            n_in = width
        self.dueling = dueling
        if dueling:
            owner.value, owner.advantage = make(n_in, 1), make(n_in, ACTIONS)
        else:
            self.out = f"fc{len(self.layers) + 1}"
            setattr(owner, self.out, make(n_in, ACTIONS))

    def __call__(self, owner, x):
        for name in self.layers:
            x = torch.relu(getattr(owner, name)(x))
        if not self.dueling:
            return getattr(owner, self.out)(x)
        value, advantage = owner.value(x), owner.advantage(x)
        return value + advantage - advantage.mean(1, keepdim=True)


class Mlp(nn.Module):
    def __init__(self, hidden_sizes=(16, 8), dueling=False, noisy=False):
        super().__init__()
        self.head = Head(self, OBS, list(hidden_sizes), dueling, noisy).__call__

    def forward(self, x):
        return self.head(self, x)


class Tqn(nn.Module):
    def __init__(self, attend_over="batch", d_model=0, heads=0, positional_encoding="none", max_positions=256,
                 norm_first=False, encoder_layers=2, decoder_layers=2, share_layers=False, dueling=False, noisy=False):
        super().__init__()
        self.attend_over, self.share = attend_over, share_layers
        self.d = d_model or OBS
        self.counts = (encoder_layers, decoder_layers)
        if d_model:
            self.embedding = nn.Linear(1 if attend_over == "features" else OBS, self.d)
        self.table = None
        if positional_encoding == "learned":
            self.positional = nn.Embedding(max_positions, self.d)
            self.table = lambda: self.positional.weight
        elif positional_encoding == "sinusoidal":
            position = torch.arange(max_positions, dtype=torch.float32).unsqueeze(1)
            rate = torch.exp(torch.arange(0, self.d, 2, dtype=torch.float32) * (-math.log(10000.0) / self.d))
            table = torch.zeros(max_positions, self.d)
            table[:, 0::2] = torch.sin(position * rate)
            table[:, 1::2] = torch.cos(position * rate[: self.d // 2])
            self.table = lambda: table
        options = dict(d_model=self.d, nhead=heads or self.d, dim_feedforward=FEEDFORWARD, batch_first=True,
                       norm_first=norm_first)

        def stack(layer, count):
            # nn.TransformerEncoder / Decoder's layers (deep copies), or the one shared layer.
            return nn.ModuleDict({"layers": nn.ModuleList([layer] if share_layers else
                                                          [layer] + [type(layer)(**options) for _ in range(count - 1)])})
        self.encoder = stack(nn.TransformerEncoderLayer(**options), encoder_layers) if encoder_layers else None
        self.decoder = stack(nn.TransformerDecoderLayer(**options), decoder_layers) if decoder_layers else None
        self.head = Head(self, self.d, HIDDEN, dueling, noisy).__call__

    def run(self, stack, count, x, memory=None):
        for i in range(count):
            layer = stack["layers"][0 if self.share else i]
            x = layer(x) if memory is None else layer(x, memory)
        return x

    def forward(self, x):
        t = {"batch": x.unsqueeze(0), "sample": x.unsqueeze(1), "features": x.unsqueeze(2)}[self.attend_over]
        if hasattr(self, "embedding"):
            t = self.embedding(t)
        if self.table is not None:
            t = t + self.table()[: t.shape[1]]
        memory = self.run(self.encoder, self.counts[0], t) if self.encoder is not None else t
        y = self.run(self.decoder, self.counts[1], t, memory) if self.decoder is not None else memory
        rows = y.mean(1) if self.attend_over == "features" else y.reshape(x.shape[0], self.d)
        return self.head(self, rows)


CASES = {
    "mlp_dueling": ("mlp", dict(dueling=True)),
    "mlp_noisy": ("mlp", dict(noisy=True)),
    "mlp_dueling_noisy": ("mlp", dict(dueling=True, noisy=True)),
    "tqn_dueling_noisy": ("tqn", dict(dueling=True, noisy=True)),
    "sample": dict(attend_over="sample"),
    "features": dict(attend_over="features", d_model=8, heads=2),
    "features_sinusoidal_norm_first": dict(attend_over="features", d_model=8, heads=4,
                                           positional_encoding="sinusoidal", norm_first=True),
    "embedding": dict(d_model=12, heads=4),
    "sinusoidal": dict(positional_encoding="sinusoidal"),
    "learned": dict(d_model=8, heads=2, positional_encoding="learned", max_positions=32),
    "norm_first": dict(norm_first=True),
    "encoder_only": dict(decoder_layers=0),
    "decoder_only": dict(encoder_layers=0),
    "share_layers": dict(share_layers=True, encoder_layers=3),
    "sample_norm_first_shared": dict(attend_over="sample", norm_first=True, share_layers=True),
}


def rows(t):
    return [[float(v) for v in row] for row in t.tolist()]


def main():
    torch.manual_seed(20261218)
    out = {"torch_version": torch.__version__, "obs_size": OBS, "n_actions": ACTIONS,
           "widths": {"tqn": {"dim_feedforward": FEEDFORWARD, "hidden_sizes": HIDDEN},
                      "mlp": {"hidden_sizes": [16, 8]}}, "cases": {}}
    for name, case in CASES.items():
        plugin, keys = case if isinstance(case, tuple) else ("tqn", case)
        net = (Mlp if plugin == "mlp" else Tqn)(**keys)
        net.eval()
        x16, x1 = 3 * torch.randn(16, OBS), 3 * torch.randn(1, OBS)
        with torch.no_grad():
            y16, y1 = net(x16), net(x1)
        state = {k: {"shape": list(v.shape), "values": [float(x) for x in v.flatten().tolist()]}
                 for k, v in net.state_dict().items()}
        out["cases"][name] = {"plugin": plugin, "keys": keys, "n_parameters": sum(p.numel() for p in net.parameters()),
                              "state_dict": state, "input_batch16": rows(x16), "output_batch16": rows(y16),
                              "input_batch1": rows(x1), "output_batch1": rows(y1)}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "network_variants.json")
    with open(path, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")


if __name__ == "__main__":
    main()
