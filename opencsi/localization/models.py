"""Localization networks: the paper's CNN exactly as its table gives it, and the project's variants.

The paper's CNN (docs/reference.md §1.4): input ``[B, 2, 39, 4]`` (channel, point, port) ->
conv 2->100, kernel 39x1, ReLU -> conv 100->1000, kernel 1x1, ReLU -> flatten 4000 -> FC 4000->400, ReLU,
dropout 0.5 -> FC 400->2. 1,710,102 parameters; forward 4.06 MFLOP, training about 3x that = 12.2 MFLOP per
sample (:func:`paper_cnn_flops`).

torch is imported here at module level: import this module only where torch is wanted (it is not
imported by ``import opencsi``).
"""

from __future__ import annotations

import torch
from torch import nn


class PaperCNN(nn.Module):
    """The OpenCSI paper's CNN. Input float32 ``[B, C, 39, 4]`` (C = 2 in the paper), output ``[B, 2]``.

    ``in_channels`` lets the same architecture take the sanitised features (3 channels); the paper's model
    is ``PaperCNN(2)``.
    """

    def __init__(self, in_channels: int = 2, n_points: int = 39, n_ports: int = 4, dropout: float = 0.5):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, 100, kernel_size=(n_points, 1))
        self.conv2 = nn.Conv2d(100, 1000, kernel_size=(1, 1))
        self.fc1 = nn.Linear(1000 * n_ports, 400)
        self.drop = nn.Dropout(dropout)
        self.fc2 = nn.Linear(400, 2)
        self.n_ports = n_ports

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.conv2(torch.relu(self.conv1(x))))  # [B, 1000, 1, 4]
        h = self.drop(torch.relu(self.fc1(torch.flatten(h, 1))))
        return self.fc2(h)


class MLPNet(nn.Module):
    """A plain MLP on flattened features: ``[B, C, 39, 4]`` -> hidden layers with ReLU and dropout -> 2."""

    def __init__(
        self,
        in_channels: int = 3,
        n_points: int = 39,
        n_ports: int = 4,
        hidden: tuple[int, ...] = (512, 256),
        dropout: float = 0.2,
    ):
        super().__init__()
        layers: list[nn.Module] = []
        d = in_channels * n_points * n_ports
        for w in hidden:
            layers += [nn.Linear(d, w), nn.ReLU(), nn.Dropout(dropout)]
            d = w
        layers.append(nn.Linear(d, 2))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(torch.flatten(x, 1))


def paper_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(MSE_x + MSE_y) / 2 over the batch (the paper's loss)."""
    return 0.5 * (((pred[:, 0] - target[:, 0]) ** 2).mean() + ((pred[:, 1] - target[:, 1]) ** 2).mean())


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def paper_cnn_flops(in_channels: int = 2, n_points: int = 39, n_ports: int = 4) -> dict[str, float]:
    """Multiply-add FLOPs (2 per MAC) of the paper CNN per sample: ``forward`` and ``train`` (forward +
    backward, backward = 2x forward for the weight and input gradients, the first layer's input gradient
    left out since the input needs none)."""
    macs1 = in_channels * n_points * 100 * n_ports
    macs2 = 100 * 1000 * n_ports
    macs3 = 1000 * n_ports * 400
    macs4 = 400 * 2
    fwd = 2.0 * (macs1 + macs2 + macs3 + macs4)
    train = fwd + 2.0 * (macs1 + 2 * (macs2 + macs3 + macs4))
    return {"forward": fwd, "train": train}


MODEL_BUILDERS = {
    "paper-cnn": lambda in_ch: PaperCNN(in_ch),
    "mlp": lambda in_ch: MLPNet(in_ch),
}


def build_network(arch: str, in_channels: int) -> nn.Module:
    """A network by architecture name (``paper-cnn``, ``mlp``)."""
    try:
        return MODEL_BUILDERS[arch](in_channels)
    except KeyError:
        raise ValueError(f"unknown architecture {arch!r}; known: {sorted(MODEL_BUILDERS)}") from None


# ---------------------------------------------------------------------------- many networks as one


class GroupedNetworks:
    """K networks of one architecture (:class:`PaperCNN` or :class:`MLPNet`, the same shapes) run as one
    batched program: their parameters stacked along a leading member axis, every layer a batched matrix
    product (``torch.baddbmm``) over the members (the "grouped layers" way of training an ensemble).

    Member ``k``'s outputs are those of ``models[k]`` up to floating-point summation order: the 39 x 1
    and 1 x 1 convolutions are products over the (point, channel) and channel axes, the flatten order of
    :class:`PaperCNN` (channel-major, then port) is kept by permuting ``fc1``'s weight on the fly. Dropout
    draws member ``k``'s mask from ``generators[k]`` with the same call ``torch.nn.functional.dropout``
    makes on a CPU tensor (``bernoulli_(1 - p)`` then ``/ (1 - p)``), so a generator holding the global RNG
    state a lone run would have gives the lone run's masks.

    Attributes:
        params: name (as in ``models[0].named_parameters()``) -> float32 ``[K, *shape]`` leaf tensors.
    """

    def __init__(self, models: list[nn.Module], device: torch.device | str = "cpu") -> None:
        if not models:
            raise ValueError("GroupedNetworks needs at least one network")
        kinds = {type(m) for m in models}
        if len(kinds) != 1 or not issubclass(next(iter(kinds)), (PaperCNN, MLPNet)):
            raise ValueError(f"GroupedNetworks takes PaperCNN or MLPNet networks of one kind, got {kinds}")
        first = models[0]
        if any(True for _ in first.buffers()):
            raise ValueError(f"{type(first).__name__}: networks with buffers cannot be grouped")
        self.kind = type(first)
        self.names = [n for n, _ in first.named_parameters()]
        shapes = {n: p.shape for n, p in first.named_parameters()}
        for m in models[1:]:
            if {n: p.shape for n, p in m.named_parameters()} != shapes:
                raise ValueError("GroupedNetworks: the networks' parameter shapes differ")
        self.params = {
            n: torch.stack([dict(m.named_parameters())[n].detach() for m in models])
            .to(device)
            .clone()
            .requires_grad_(True)
            for n in self.names
        }
        if self.kind is PaperCNN:
            self.n_ports = first.n_ports
            self.dropouts = [float(first.drop.p)]
        else:
            self.linears = [f"net.{i}" for i, m in enumerate(first.net) if isinstance(m, nn.Linear)]
            self.dropouts = [float(m.p) for m in first.net if isinstance(m, nn.Dropout)]

    def __len__(self) -> int:
        return int(self.params[self.names[0]].shape[0])

    @property
    def row_width(self) -> int:
        """Floats of the widest activation one input row makes in one member (sizes evaluation chunks)."""
        if self.kind is PaperCNN:
            return int(self.params["conv2.weight"].shape[1]) * self.n_ports
        return max(max(self.params[f"{n}.weight"].shape[1:]) for n in self.linears)

    def keep(self, members: list[int] | torch.Tensor) -> None:
        """Keep only these members (new leaf tensors, in the given order)."""
        idx = torch.as_tensor(members, dtype=torch.long, device=self.params[self.names[0]].device)
        self.params = {n: p.detach()[idx].clone().requires_grad_(True) for n, p in self.params.items()}

    def state_dict(self, k: int) -> dict[str, torch.Tensor]:
        """Member ``k``'s weights as its network's ``state_dict`` (detached CPU copies)."""
        return {n: p[k].detach().cpu().clone() for n, p in self.params.items()}

    @staticmethod
    def _linear(h: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """``h`` ``[K, B, in]`` (or ``[B, in]``, shared by every member) -> ``[K, B, out]``."""
        if h.dim() == 2:
            return torch.matmul(h, w.transpose(1, 2)) + b.unsqueeze(1)
        return torch.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2))

    def _dropout(self, h: torch.Tensor, p: float, generators: list[torch.Generator] | None) -> torch.Tensor:
        if generators is None or p == 0.0:
            return h
        if len(generators) != h.shape[0]:
            raise ValueError(f"{len(generators)} dropout generators for {h.shape[0]} members")
        masks = torch.stack(
            [torch.empty(h.shape[1:], device=h.device).bernoulli_(1 - p, generator=g) for g in generators]
        )
        return h * masks.div_(1 - p)

    def forward(
        self,
        x: torch.Tensor,
        generators: list[torch.Generator] | None = None,
        member: int | None = None,
        params: dict[str, torch.Tensor] | None = None,
    ) -> torch.Tensor:
        """Outputs ``[K, B, 2]`` for inputs ``[K, B, C, P, ports]`` (each member its own rows) or
        ``[B, C, P, ports]`` (the same rows for every member). ``generators``: one per member, dropout
        on (training); ``None``: dropout off (evaluation). ``member``: that member alone (output
        ``[1, B, 2]``; evaluation goes member by member, which keeps one member's weights and activations
        in cache: on one CPU core ~1.5x faster than all members' at once). ``params``: these stacked
        weights instead of :attr:`params` (a slice of the members, as training takes them)."""
        p = self.params if params is None else params
        if member is not None:
            p = {n: t[member : member + 1] for n, t in p.items()}
        if self.kind is MLPNet:
            h = torch.flatten(x, -3)
            di = 0
            for i, name in enumerate(self.linears):
                h = self._linear(h, p[f"{name}.weight"], p[f"{name}.bias"])
                if i < len(self.linears) - 1:
                    h = self._dropout(torch.relu(h), self.dropouts[di], generators)
                    di += 1
            return h
        c, pts, q = x.shape[-3:]
        lead = x.shape[:-3]
        xr = x.reshape(*lead, c * pts, q).transpose(-1, -2).reshape(*lead[:-1], lead[-1] * q, c * pts)
        k = p["conv1.weight"].shape[0]
        h = torch.relu(self._linear(xr, p["conv1.weight"].reshape(k, -1, c * pts), p["conv1.bias"]))
        h = torch.relu(self._linear(h, p["conv2.weight"].reshape(k, -1, h.shape[-1]), p["conv2.bias"]))
        b = lead[-1]
        h = h.reshape(k, b, q * h.shape[-1])  # member, row, (port, channel): port-major
        w1 = p["fc1.weight"]
        w1 = w1.reshape(k, w1.shape[1], -1, q).transpose(-1, -2).reshape(k, w1.shape[1], -1)
        h = self._dropout(torch.relu(self._linear(h, w1, p["fc1.bias"])), self.dropouts[0], generators)
        return self._linear(h, p["fc2.weight"], p["fc2.bias"])
