"""Training with early stopping on the validation set, prediction, and checkpoints.

The paper's recipe (REFERENCE §1): loss (MSE_x + MSE_y)/2, Adam with weight decay, early stopping on the
validation loss; batch 512 here. Inputs are z-scored by the caller (:class:`~opencsi.localization.data.
Standardizer`) and targets scaled by :class:`~opencsi.localization.data.TargetScaler`.
"""

from __future__ import annotations

import copy
import logging
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from opencsi.localization.models import paper_loss

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of one training run.

    Attributes:
        lr: Adam learning rate.
        weight_decay: Adam weight decay (L2, as ``torch.optim.Adam``).
        batch_size: samples per step (512).
        max_epochs: upper bound on epochs.
        patience: stop after this many epochs without a better validation loss; the best epoch's
            weights are restored.
        random_inputs: train (and validate) on fresh N(0, 1) inputs of the same shape instead of the
            features: the paper's no-information baseline.
        device: ``cpu`` or ``cuda``.
    """

    lr: float = 1e-3
    weight_decay: float = 1e-3
    batch_size: int = 512
    max_epochs: int = 100
    patience: int = 10
    random_inputs: bool = False
    device: str = "cpu"


@dataclass
class TrainResult:
    """What :func:`fit` returns: the best model (weights restored) and the per-epoch history."""

    model: nn.Module
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    best_epoch: int = -1
    samples_seen: int = 0

    def history(self) -> dict[str, Any]:
        return {
            "train_loss": self.train_loss,
            "val_loss": self.val_loss,
            "best_epoch": self.best_epoch,
            "epochs": len(self.train_loss),
            "samples_seen": self.samples_seen,
        }


def resolve_device(device: str) -> torch.device:
    """``cuda`` only when asked for and present; otherwise an error that says so."""
    if device == "cuda" and not torch.cuda.is_available():
        from opencsi.errors import DependencyNotInstalled

        raise DependencyNotInstalled(
            "--device cuda: no CUDA device visible to torch (torch "
            f"{torch.__version__}); use --device cpu or install a CUDA build"
        )
    return torch.device(device)


def _evaluate_loss(
    model: nn.Module,
    x: torch.Tensor,
    y: torch.Tensor,
    batch: int,
    random_inputs: bool,
    gen: torch.Generator | None,
) -> float:
    model.eval()
    total, n = 0.0, 0
    with torch.no_grad():
        for i in range(0, x.shape[0], batch):
            xb = x[i : i + batch]
            if random_inputs:
                xb = torch.randn(xb.shape, generator=gen, device=xb.device)
            yb = y[i : i + batch]
            total += float(paper_loss(model(xb), yb)) * xb.shape[0]
            n += xb.shape[0]
    return total / max(n, 1)


def fit(
    model: nn.Module,
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_val: np.ndarray,
    y_val: np.ndarray,
    cfg: TrainConfig,
    seed: int,
) -> TrainResult:
    """Train ``model`` with Adam on (MSE_x + MSE_y)/2, early stopping on the validation loss.

    Args:
        model: the network; its initial weights should already come from ``torch.manual_seed(seed)``.
        x_train: float32 ``[N, C, 39, 4]`` standardised inputs; y_train float32 ``[N, 2]`` scaled targets.
        x_val, y_val: the same for the validation set.
        cfg: hyper-parameters.
        seed: seeds the batch order and the random inputs.
    Returns:
        The model with the best validation epoch's weights, and the loss history (scaled-target units).
    """
    dev = resolve_device(cfg.device)
    model = model.to(dev)
    xt = torch.from_numpy(np.ascontiguousarray(x_train, np.float32)).to(dev)
    yt = torch.from_numpy(np.ascontiguousarray(y_train, np.float32)).to(dev)
    xv = torch.from_numpy(np.ascontiguousarray(x_val, np.float32)).to(dev)
    yv = torch.from_numpy(np.ascontiguousarray(y_val, np.float32)).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    gen = torch.Generator(device="cpu").manual_seed(seed)
    noise_gen = torch.Generator(device=dev).manual_seed(seed + 1) if cfg.random_inputs else None
    val_gen_seed = seed + 2
    res = TrainResult(model=model)
    best, best_state, bad = float("inf"), None, 0
    n = xt.shape[0]
    for epoch in range(cfg.max_epochs):
        model.train()
        perm = torch.randperm(n, generator=gen).to(dev)
        total = 0.0
        for i in range(0, n, cfg.batch_size):
            idx = perm[i : i + cfg.batch_size]
            xb = xt[idx]
            if cfg.random_inputs:
                xb = torch.randn(xb.shape, generator=noise_gen, device=dev)
            loss = paper_loss(model(xb), yt[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * idx.shape[0]
        res.samples_seen += n
        res.train_loss.append(total / max(n, 1))
        vgen = torch.Generator(device=dev).manual_seed(val_gen_seed) if cfg.random_inputs else None
        v = _evaluate_loss(model, xv, yv, 4096, cfg.random_inputs, vgen)
        res.val_loss.append(v)
        if not np.isfinite(res.train_loss[-1]):
            log.warning(
                "training diverged at epoch %d (loss %s); keeping the best epoch", epoch, res.train_loss[-1]
            )
            break
        if v < best:
            best, bad, res.best_epoch = v, 0, epoch
            best_state = copy.deepcopy(model.state_dict())
        else:
            bad += 1
            if bad >= cfg.patience:
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    return res


def predict(
    model: nn.Module,
    x: np.ndarray,
    device: str = "cpu",
    batch: int = 4096,
    random_inputs: bool = False,
    seed: int = 0,
) -> np.ndarray:
    """Network outputs float32 ``[N, 2]`` (scaled-target units) for inputs ``[N, C, 39, 4]``."""
    dev = resolve_device(device)
    model = model.to(dev).eval()
    out = []
    gen = torch.Generator(device=dev).manual_seed(seed) if random_inputs else None
    with torch.no_grad():
        for i in range(0, x.shape[0], batch):
            xb = torch.from_numpy(np.ascontiguousarray(x[i : i + batch], np.float32)).to(dev)
            if random_inputs:
                xb = torch.randn(xb.shape, generator=gen, device=dev)
            out.append(model(xb).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, 2), np.float32)


def save_checkpoint(path: str | os.PathLike, model: nn.Module, config: dict[str, Any]) -> Path:
    """Save weights and their config (JSON-like: str, numbers, lists, dicts) in one torch file that
    :func:`load_checkpoint` reads with ``weights_only=True``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    torch.save({"state_dict": state, "config": config}, path)
    return path


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Load a checkpoint safely (``torch.load(..., weights_only=True)``: tensors and plain containers only,
    never arbitrary pickled objects). Returns ``(state_dict, config)``."""
    blob = torch.load(Path(path), map_location="cpu", weights_only=True)
    return blob["state_dict"], blob["config"]


def config_dict(cfg: TrainConfig) -> dict[str, Any]:
    return asdict(cfg)
