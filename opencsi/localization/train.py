"""Training with early stopping on the validation set, prediction, and checkpoints.

The paper's recipe (reference.md §1.4): loss (MSE_x + MSE_y)/2, Adam with weight decay, early stopping on the
validation loss; batch 512 here. Inputs are z-scored by the caller (:class:`~opencsi.localization.data.
Standardizer`) and targets scaled by :class:`~opencsi.localization.data.TargetScaler`.

:func:`fit_group` trains K networks that differ only by seed as one batched program
(:class:`~opencsi.localization.models.GroupedNetworks`), each member as :func:`fit` would train it alone:
its own initial weights, batch order, dropout masks, random inputs, Adam state, early stopping and
restarts; a stopped member leaves the batch with its best weights. The project's networks train alone as
a group of one (:meth:`opencsi.localization.methods.Network.fit`), so on a CPU a seed's result is the
same, digit for digit, alone, batched or rerun. Every device-dependent choice (device, the layout of a
group's steps, bf16 / TF32, determinism switches, members' weights on and off the device) is made by
:class:`~opencsi.localization.device.TrainDevice`.

Two modes (:attr:`TrainConfig.mode`):

- ``faithful`` (the default, and what ``--scale paper`` uses): the recipe as the paper gives it: batch 512,
  the raw validation loss, stop after ``patience`` epochs without a new best, the best epoch restored.
- ``robust`` (``--scale smoke`` and ``medium``): the same loss, optimiser, learning rate and weight decay,
  made to survive small maps and small validation sets:

  * batches shrink (never below :data:`opencsi.parts.localizer.MIN_BATCH`) so an epoch has at least
    ``min_steps_per_epoch`` steps (a 100-location map at 5 snapshots a location is one batch of 512: one
    step an epoch);
  * the learning rate warms up linearly over the first ``warmup_epochs`` (Adam's first steps at the
    paper's 1e-2 otherwise throw the network far off: a first-epoch loss of 27 against ~1 afterwards);
  * an epoch whose training loss is not finite or above ``divergence_factor`` times the loss of
    predicting the training centroid restarts training from the initial weights with half the learning
    rate (at most ``max_restarts`` times; each restart is in the history);
  * the stopping criterion is an exponential moving average of the validation loss (weight
    ``smoothing`` on the past), no stop before ``min_epochs``, and patience of at least
    ``patience_fraction`` of ``max_epochs``; the weights of the best smoothed epoch are restored.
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

from opencsi.localization.device import EVAL_BATCH, TrainDevice, resolve_device
from opencsi.localization.models import paper_loss
from opencsi.parts.localizer import TrainConfig

__all__ = ["TrainConfig", "TrainDevice", "resolve_device", "fit", "fit_group", "predict", "predict_group"]

log = logging.getLogger(__name__)


def _on_device(cfg: TrainConfig, tdev: TrainDevice, x_train, y_train, x_val, y_val) -> tuple:
    """The training and validation arrays as float32 tensors on the device, and the run's schedule: batch
    size, steps per epoch, warm-up steps and patience (one lone fit and a group share it)."""
    xt, yt, xv, yv = (tdev.tensor(a) for a in (x_train, y_train, x_val, y_val))
    batch = cfg.effective_batch(xt.shape[0])
    steps_per_epoch = max(1, -(-xt.shape[0] // batch))
    warmup_steps = int(round(cfg.warmup_epochs * steps_per_epoch)) if cfg.robust else 0
    return xt, yt, xv, yv, batch, steps_per_epoch, warmup_steps, cfg.effective_patience()


def robust_config(**kw: Any) -> TrainConfig:
    """The robust mode with the settings ``--scale smoke`` and ``medium`` use; ``kw`` overrides any field."""
    base = {
        "mode": "robust",
        "min_epochs": 10,
        "patience_fraction": 0.25,
        "smoothing": 0.5,
        "warmup_epochs": 1.0,
        "min_steps_per_epoch": 16,
        "max_restarts": 2,
    }
    base.update(kw)
    return TrainConfig(**base)


@dataclass
class TrainResult:
    """What :func:`fit` returns: the best model (weights restored) and the per-epoch history."""

    model: nn.Module
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    best_epoch: int = -1
    samples_seen: int = 0
    #: the criterion early stopping watched (the smoothed validation loss in the robust mode)
    criterion: list[float] = field(default_factory=list)
    #: loss of predicting the training centroid, on the training and the validation targets
    centroid_train_loss: float = float("nan")
    centroid_val_loss: float = float("nan")
    restarts: list[dict[str, float]] = field(default_factory=list)
    batch_size: int = 0
    lr: float = float("nan")
    stopped: str = ""

    def history(self) -> dict[str, Any]:
        b = self.best_epoch
        return {
            "train_loss": self.train_loss,
            "val_loss": self.val_loss,
            "best_epoch": b,
            "epochs": len(self.train_loss),
            "samples_seen": self.samples_seen,
            "criterion": self.criterion,
            "best_train_loss": self.train_loss[b] if 0 <= b < len(self.train_loss) else None,
            "best_val_loss": self.val_loss[b] if 0 <= b < len(self.val_loss) else None,
            "centroid_train_loss": self.centroid_train_loss,
            "centroid_val_loss": self.centroid_val_loss,
            "restarts": self.restarts,
            "batch_size": self.batch_size,
            "lr": self.lr,
            "stopped": self.stopped,
        }


def _evaluate_loss(
    model: nn.Module,
    x: torch.Tensor,
    y: torch.Tensor,
    batch: int,
    gen: torch.Generator | None,
    tdev: TrainDevice,
) -> float:
    """Mean loss of ``model`` over ``x`` in batches (N(0, 1) inputs from ``gen`` when given), fp32."""
    model.eval()
    total, n = 0.0, 0
    with torch.inference_mode():
        for i in range(0, x.shape[0], batch):
            xb = x[i : i + batch]
            if gen is not None:
                xb = torch.randn(xb.shape, generator=gen, device=xb.device)
            with tdev.autocast():
                out = model(xb)
            total += float(paper_loss(out.float(), y[i : i + batch])) * xb.shape[0]
            n += xb.shape[0]
    return total / max(n, 1)


def _centroid_loss(y: torch.Tensor) -> float:
    """(MSE_x + MSE_y)/2 of predicting 0 (the training centroid in scaled-target units)."""
    if y.shape[0] == 0:
        return float("nan")
    return float(paper_loss(torch.zeros_like(y), y))


@dataclass
class _LoneRun:
    """The state of one :func:`fit`: data on the device, optimiser, generators and stopping state."""

    model: nn.Module
    cfg: TrainConfig
    tdev: TrainDevice
    seed: int
    data: tuple
    res: TrainResult = field(init=False)

    def __post_init__(self) -> None:
        cfg, tdev = self.cfg, self.tdev
        self.model = self.model.to(tdev.device)
        self.xt, self.yt, self.xv, self.yv, batch, _, self.warmup_steps, self.patience = _on_device(
            cfg, tdev, *self.data
        )
        self.batch, self.n = batch, int(self.xt.shape[0])
        self.res = TrainResult(model=self.model, batch_size=batch, lr=cfg.lr)
        self.res.centroid_train_loss = _centroid_loss(self.yt)
        self.res.centroid_val_loss = _centroid_loss(self.yv)
        self.diverged_above = cfg.divergence_factor * self.res.centroid_train_loss
        keep_init = cfg.robust and cfg.max_restarts
        self.init_state = copy.deepcopy(self.model.state_dict()) if keep_init else None
        self.gen = tdev.order_generator(self.seed)
        self.noise_gen = tdev.generator(self.seed + 1) if cfg.random_inputs else None
        self.lr = cfg.lr
        self.reset()

    def reset(self) -> None:
        """A fresh optimiser at the current lr and a fresh stopping state (start, or a restart)."""
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.lr, weight_decay=self.cfg.weight_decay)
        self.best, self.best_state, self.bad, self.smooth, self.step, self.epoch = (
            float("inf"),
            None,
            0,
            None,
            0,
            0,
        )

    def train_epoch(self) -> float:
        """One epoch; its mean training loss."""
        model, opt, dev = self.model, self.opt, self.tdev.device
        model.train()
        perm = torch.randperm(self.n, generator=self.gen).to(dev)
        total = 0.0
        for i in range(0, self.n, self.batch):
            if self.warmup_steps:
                for g in opt.param_groups:
                    g["lr"] = self.lr * min(1.0, (self.step + 1) / self.warmup_steps)
            idx = perm[i : i + self.batch]
            xb = self.xt[idx]
            if self.noise_gen is not None:
                xb = torch.randn(xb.shape, generator=self.noise_gen, device=dev)
            with self.tdev.autocast():
                out = model(xb)
            loss = paper_loss(out.float(), self.yt[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            self.step += 1
            total += float(loss.detach()) * idx.shape[0]
        self.res.samples_seen += self.n
        return total / max(self.n, 1)

    def validate(self) -> float:
        vgen = self.tdev.generator(self.seed + 2) if self.cfg.random_inputs else None
        return _evaluate_loss(self.model, self.xv, self.yv, EVAL_BATCH, vgen, self.tdev)

    def restart(self, train_loss: float) -> None:
        """From the initial weights at half the learning rate (a divergent epoch in the robust mode)."""
        res = self.res
        self.lr *= 0.5
        res.restarts.append({"epoch": len(res.train_loss), "train_loss": train_loss, "lr": self.lr})
        log.info(
            "epoch %d diverged (training loss %.3g); restarting at lr %.3g", self.epoch, train_loss, self.lr
        )
        self.model.load_state_dict(self.init_state)
        res.train_loss.clear()
        res.val_loss.clear()
        res.criterion.clear()
        self.reset()

    def judge(self, train_loss: float, v: float) -> bool:
        """Record the epoch's losses (``train_loss`` finite here); whether training stops."""
        res, cfg = self.res, self.cfg
        a = cfg.smoothing if cfg.robust else 0.0
        self.smooth = (
            v if self.smooth is None or not np.isfinite(self.smooth) else a * self.smooth + (1 - a) * v
        )
        res.criterion.append(self.smooth)
        if self.smooth < self.best:
            self.best, self.bad, res.best_epoch = self.smooth, 0, self.epoch
            self.best_state = copy.deepcopy(self.model.state_dict())
        else:
            self.bad += 1
            if self.bad >= self.patience and self.epoch + 1 >= (cfg.min_epochs if cfg.robust else 0):
                res.stopped = "early"
                return True
        self.epoch += 1
        return False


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
        cfg: hyper-parameters (``cfg.mode`` picks the paper's recipe or the robust one; ``cfg.device`` and
            ``cfg.precision`` where and how: :class:`~opencsi.localization.device.TrainDevice`).
        seed: seeds the batch order and the random inputs.
    Returns:
        The model with the best validation epoch's weights, and the loss history (scaled-target units).
    """
    tdev = TrainDevice.for_config(cfg)
    with tdev.session():
        run = _LoneRun(model, cfg, tdev, int(seed), (x_train, y_train, x_val, y_val))
        res = run.res
        while run.epoch < cfg.max_epochs:
            train_loss = run.train_epoch()
            diverged = not np.isfinite(train_loss) or (cfg.robust and train_loss > run.diverged_above)
            if diverged and run.init_state is not None and len(res.restarts) < cfg.max_restarts:
                run.restart(train_loss)
                continue
            res.train_loss.append(train_loss)
            res.val_loss.append(run.validate())
            if not np.isfinite(train_loss):
                log.warning(
                    "training diverged at epoch %d (loss %s); keeping the best epoch", run.epoch, train_loss
                )
                res.criterion.append(float("nan"))
                res.stopped = "diverged"
                break
            if run.judge(train_loss, res.val_loss[-1]):
                break
    res.stopped = res.stopped or "max_epochs"
    res.lr = run.lr
    if run.best_state is not None:
        run.model.load_state_dict(run.best_state)
    return res


#: members one CPU training step computes at once (:meth:`~opencsi.localization.device.TrainDevice.
#: members_per_step`). Measured on this project's 2-core machine, one thread, 10 members, per-model
#: training samples per CPU second: 4000 training rows 4742 / 4623 / 3809 / 3160 at 1 / 2 / 5 / 10 members
#: a step (lone fit 3511); 1060 training + 23.5 k validation rows 661 / 669 / 645 / 628 (lone 541). One
#: core gains nothing from computing members together (a step is already a large product); a GPU does,
#: and there a step takes every member.
TRAIN_MEMBERS = 1
#: Adam's defaults (torch.optim.Adam: betas, eps), which :func:`fit` uses
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def seeded_networks(
    build, seeds: list[int], device: str | TrainDevice = "cpu"
) -> tuple[list[nn.Module], list[Any]]:
    """One network per seed built as a lone run builds it (``torch.manual_seed(seed)``, then ``build()``),
    and for each its dropout generator (:meth:`~opencsi.localization.device.TrainDevice.dropout_generator`:
    in the CPU layout the lone run's masks, mask for mask)."""
    tdev = device if isinstance(device, TrainDevice) else TrainDevice.of(device)
    models, gens = [], []
    for s in seeds:
        torch.manual_seed(int(s))
        models.append(build())
        gens.append(tdev.dropout_generator(int(s)))
    return models, gens


def _adam_step(
    params: dict[str, torch.Tensor],
    m1: dict[str, torch.Tensor],
    m2: dict[str, torch.Tensor],
    lrs: list[float],
    steps: list[int],
    weight_decay: float,
) -> None:
    """One Adam step on stacked members (the arithmetic of ``torch.optim.Adam``'s single-tensor update,
    L2 weight decay added to the gradient), member ``j`` at learning rate ``lrs[j]`` and step ``steps[j]``
    (1-based)."""
    b1, b2 = ADAM_BETAS
    uniform = len(set(lrs)) == 1 and len(set(steps)) == 1
    with torch.no_grad():
        for name, p in params.items():
            g = p.grad
            if weight_decay:
                g = g.add(p, alpha=weight_decay)
            m1[name].lerp_(g, 1 - b1)
            m2[name].mul_(b2).addcmul_(g, g, value=1 - b2)
            rows = [slice(None)] if uniform else [slice(j, j + 1) for j in range(len(lrs))]
            for j, sl in enumerate(rows):
                step = float(steps[j])
                step_size = lrs[j] / (1 - b1**step)
                denom = (m2[name][sl].sqrt() / (1 - b2**step) ** 0.5).add_(ADAM_EPS)
                p[sl].addcdiv_(m1[name][sl], denom, value=-step_size)


def _member_loss(out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(MSE_x + MSE_y)/2 of each member in fp32: ``out``, ``y`` ``[K, B, 2]`` -> ``[K]``."""
    out = out.float()
    return 0.5 * (((out[..., 0] - y[..., 0]) ** 2).mean(1) + ((out[..., 1] - y[..., 1]) ** 2).mean(1))


def _group_outputs(net, x, tdev: TrainDevice, random_seeds: list[int] | None, each) -> None:
    """Evaluation of every member of ``net`` over the rows of ``x`` (a tensor on the device or a numpy
    array) in inference mode, chunk by chunk (:meth:`~opencsi.localization.device.TrainDevice.eval_rows`)
    and, in the CPU layout, member by member in a chunk (the chunk's input prepared once); ``each(start,
    out [K, c, 2] fp32)`` is called per chunk. ``random_seeds``: N(0, 1) inputs instead, member ``j``
    drawing them from a generator seeded ``random_seeds[j]`` in chunks of :data:`EVAL_BATCH` rows as a
    lone run does."""
    k, n = len(net), int(x.shape[0])
    rows = tdev.eval_rows(k, net.row_width)

    def run(xb: torch.Tensor) -> torch.Tensor:
        with tdev.autocast():
            if not tdev.eval_per_member:
                return net.forward(xb).float()
            if xb.dim() == 4:
                return torch.cat([net.forward(xb, member=j) for j in range(k)]).float()
            return torch.cat([net.forward(xb[j], member=j) for j in range(k)]).float()

    with torch.inference_mode():
        if random_seeds is None:
            for i in range(0, n, rows):
                each(i, run(tdev.tensor(x[i : i + rows])))
            return
        gens = [tdev.generator(s) for s in random_seeds]
        shape = tuple(x.shape[1:])
        for i in range(0, n, EVAL_BATCH):
            c = min(EVAL_BATCH, n - i)
            noise = torch.stack([torch.randn((c, *shape), generator=g, device=tdev.device) for g in gens])
            for j in range(0, c, rows):
                each(i + j, run(noise[:, j : j + rows]))


@dataclass
class _Member:
    """One member's place in a group's training: its result so far and its stopping state."""

    k: int
    seed: int
    result: TrainResult
    lr: float
    step: int = 0
    epoch: int = 0
    bad: int = 0
    best: float = float("inf")
    best_state: dict[str, torch.Tensor] | None = None
    smooth: float | None = None


class _GroupRun:
    """The state of one :func:`fit_group`: the data on the device, the stacked members, their Adam
    moments and generators, and the members still training (``active``, in the order of ``net``)."""

    def __init__(self, models, data, cfg: TrainConfig, seeds, gens, per_step, tdev: TrainDevice) -> None:
        from opencsi.localization.models import GroupedNetworks

        self.cfg, self.dev = cfg, tdev
        self.xt, self.yt, self.xv, self.yv, batch, _, self.warmup_steps, self.patience = _on_device(
            cfg, tdev, *data
        )
        self.batch, self.n = batch, int(self.xt.shape[0])
        self.net = GroupedNetworks(models, tdev.device)
        self.per_step = tdev.members_per_step(len(models), per_step)
        self.gens = gens or [tdev.generator(s) for s in seeds]
        self.perm_gens = [tdev.order_generator(s) for s in seeds]
        self.noise_gens = [tdev.generator(int(s) + 1) for s in seeds] if cfg.random_inputs else None
        c_train, c_val = _centroid_loss(self.yt), _centroid_loss(self.yv)
        self.members = []
        for k, (m, s) in enumerate(zip(models, seeds, strict=True)):
            r = TrainResult(model=m, batch_size=batch, lr=cfg.lr)
            r.centroid_train_loss, r.centroid_val_loss = c_train, c_val
            self.members.append(_Member(k, int(s), r, cfg.lr))
        self.diverged_above = cfg.divergence_factor * c_train
        self.min_epochs = cfg.min_epochs if cfg.robust else 0
        params = self.net.params
        keep_init = cfg.robust and cfg.max_restarts
        self.init = {nm: p.detach().clone() for nm, p in params.items()} if keep_init else None
        self.m1 = {nm: torch.zeros_like(p) for nm, p in params.items()}
        self.m2 = {nm: torch.zeros_like(p) for nm, p in params.items()}
        self.active: list[_Member] = list(self.members) if cfg.max_epochs > 0 else []

    def train_epoch(self) -> list[float]:
        """One epoch of every active member; their mean training losses."""
        act = self.active
        perms = torch.stack([torch.randperm(self.n, generator=self.perm_gens[m.k]) for m in act])
        perms = perms.to(self.dev.device)
        totals = [0.0] * len(act)
        for i in range(0, self.n, self.batch):
            idx = perms[:, i : i + self.batch]
            w = self.warmup_steps
            lrs = [m.lr * (min(1.0, (m.step + 1) / w) if w else 1.0) for m in act]
            for m in act:
                m.step += 1
            steps = [m.step for m in act]
            # per_step members at a time, each slice its own leaf tensors: one slice's weights,
            # activations, gradients and Adam moments stay within cache on a CPU (all 10 at once ran at
            # 0.6x a lone run's rate there); Adam updates the slice in place
            for a in range(0, len(act), self.per_step):
                b = min(len(act), a + self.per_step)
                per = self._train_slice(a, b, idx[a:b], lrs[a:b], steps[a:b])
                for j, v in enumerate(per):
                    totals[a + j] += v * idx.shape[1]
        return [t / max(self.n, 1) for t in totals]

    def _train_slice(self, a: int, b: int, idx: torch.Tensor, lrs, steps) -> list[float]:
        """One step of active members ``a:b`` on their rows ``idx`` ``[b - a, B]``; their losses."""
        sub = {nm: p.detach()[a:b].requires_grad_(True) for nm, p in self.net.params.items()}
        act = self.active[a:b]
        if self.noise_gens is not None:
            shape = (idx.shape[1], *self.xt.shape[1:])
            dev = self.dev.device
            xb = torch.stack([torch.randn(shape, generator=self.noise_gens[m.k], device=dev) for m in act])
        else:
            xb = self.xt[idx]
        with self.dev.autocast():
            out = self.net.forward(xb, [self.gens[m.k] for m in act], params=sub)
        per = _member_loss(out, self.yt[idx])
        per.sum().backward()
        m1 = {nm: t[a:b] for nm, t in self.m1.items()}
        m2 = {nm: t[a:b] for nm, t in self.m2.items()}
        _adam_step(sub, m1, m2, lrs, steps, self.cfg.weight_decay)
        return per.detach().tolist()

    def validate(self) -> list[float]:
        """Every active member's validation loss, each summed over the chunks alone (its sum the same in
        a group of any size)."""
        k = len(self.active)
        val = [0.0] * k

        def add(start: int, out: torch.Tensor) -> None:
            c = out.shape[1]
            y = self.yv[start : start + c][None]
            for j in range(k):
                val[j] += float(_member_loss(out[j : j + 1], y)) * c

        vseeds = [m.seed + 2 for m in self.active] if self.cfg.random_inputs else None
        _group_outputs(self.net, self.xv, self.dev, vseeds, add)
        return [v / max(int(self.yv.shape[0]), 1) for v in val]

    def judge(self, train_losses: list[float], val_losses: list[float]) -> None:
        """Record the epoch of every active member; restart, stop or keep each; drop the stopped."""
        keep = [
            j
            for j, (m, t, v) in enumerate(zip(self.active, train_losses, val_losses, strict=True))
            if self._judge_one(j, m, t, v)
        ]
        if len(keep) < len(self.active):
            if keep:
                self.net.keep(keep)
                self.m1 = {nm: t[keep].clone() for nm, t in self.m1.items()}
                self.m2 = {nm: t[keep].clone() for nm, t in self.m2.items()}
            self.active = [self.active[j] for j in keep]

    def _judge_one(self, j: int, m: _Member, train_loss: float, v: float) -> bool:
        """Member ``m`` (row ``j`` of the stack) after an epoch; whether it trains on."""
        r, cfg = m.result, self.cfg
        r.samples_seen += self.n
        diverged = not np.isfinite(train_loss) or (cfg.robust and train_loss > self.diverged_above)
        if diverged and self.init is not None and len(r.restarts) < cfg.max_restarts:
            self._restart(j, m, train_loss)
            return True
        r.train_loss.append(train_loss)
        r.val_loss.append(v)
        if not np.isfinite(train_loss):
            log.warning(
                "member %d (seed %s) diverged at epoch %d; keeping its best epoch", m.k, m.seed, m.epoch
            )
            r.criterion.append(float("nan"))
            return self._finish(j, m, "diverged")
        a = cfg.smoothing if cfg.robust else 0.0
        m.smooth = v if m.smooth is None or not np.isfinite(m.smooth) else a * m.smooth + (1 - a) * v
        r.criterion.append(m.smooth)
        if m.smooth < m.best:
            m.best, m.bad, r.best_epoch = m.smooth, 0, m.epoch
            m.best_state = self.dev.member_state(self.net.params, j)
        else:
            m.bad += 1
            if m.bad >= self.patience and m.epoch + 1 >= self.min_epochs:
                return self._finish(j, m, "early")
        m.epoch += 1
        if m.epoch >= cfg.max_epochs:
            return self._finish(j, m, "max_epochs")
        return True

    def _restart(self, j: int, m: _Member, train_loss: float) -> None:
        """Member ``m`` from its initial weights at half its learning rate, its Adam moments zeroed."""
        r = m.result
        m.lr *= 0.5
        r.restarts.append({"epoch": len(r.train_loss), "train_loss": train_loss, "lr": m.lr})
        log.info("member %d (seed %s): epoch %d diverged; restarting at lr %.3g", m.k, m.seed, m.epoch, m.lr)
        with torch.no_grad():
            for nm, p in self.net.params.items():
                p[j].copy_(self.init[nm][m.k])
                self.m1[nm][j].zero_()
                self.m2[nm][j].zero_()
        r.train_loss.clear()
        r.val_loss.clear()
        r.criterion.clear()
        m.best, m.best_state, m.smooth = float("inf"), None, None
        m.bad = m.step = m.epoch = 0

    def _finish(self, j: int, m: _Member, why: str) -> bool:
        """Member ``m`` stops: its own module gets its best epoch's weights (its last ones when it had no
        best), on the device. Returns ``False`` (it leaves the batch)."""
        r = m.result
        r.stopped, r.lr = why, m.lr
        state = m.best_state if m.best_state is not None else self.dev.member_state(self.net.params, j)
        self.dev.restore(r.model, state)
        return False


def fit_group(
    models: list[nn.Module],
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_val: np.ndarray,
    y_val: np.ndarray,
    cfg: TrainConfig,
    seeds: list[int],
    dropout_generators: list[Any] | None = None,
    train_members: int | None = None,
    device: TrainDevice | None = None,
) -> list[TrainResult]:
    """Train K networks of one architecture on the same data as one batched program, each as :func:`fit`
    would train it alone with its seed.

    Args:
        models: the members (:class:`~opencsi.localization.models.PaperCNN` or ``MLPNet``, one kind), their
            initial weights from their seeds (:func:`seeded_networks`).
        x_train, y_train, x_val, y_val: as :func:`fit`; held once, every member reads the same tensors.
        cfg: hyper-parameters, the same for every member.
        seeds: member ``k``'s seed: its batch order, random inputs and validation noise as in :func:`fit`.
        dropout_generators: member ``k``'s dropout masks come from ``dropout_generators[k]``
            (:func:`seeded_networks` gives the lone runs' ones); ``None``: generators seeded by the seeds.
        train_members: members a training step computes at once (default: the device's layout, 1 on a
            CPU, all of them on a GPU).
        device: where and how to train (default :meth:`TrainDevice.for_config` of ``cfg``; a test may
            give the CUDA layout on a CPU).
    Returns:
        One :class:`TrainResult` per member, its ``model`` (the member's own module) holding its best
        epoch's weights. A member that stops (early, diverged, at ``max_epochs``) is frozen and leaves the
        batch; the others go on.

    In the CPU layout a member computes exactly what it computes in a group of one, whatever the group
    (every step, evaluation and reduction is the member's own): a batched member's result is its lone
    run's, bit for bit. Against :func:`fit` (``torch.nn`` layers) it matches up to floating-point
    summation order in the batched products (relative 1e-7 a step on CPU).
    """
    if len(seeds) != len(models):
        raise ValueError(f"fit_group: {len(seeds)} seeds for {len(models)} networks")
    tdev = device or TrainDevice.for_config(cfg)
    data = (x_train, y_train, x_val, y_val)
    with tdev.session():
        run = _GroupRun(models, data, cfg, seeds, dropout_generators, train_members, tdev)
        while run.active:
            train_losses = run.train_epoch()
            run.judge(train_losses, run.validate())
    for m in run.members:
        if not m.result.stopped:  # max_epochs == 0
            m.result.stopped = "max_epochs"
            m.result.model.to(tdev.device)
    return [m.result for m in run.members]


def _as_device(device: str | TrainDevice, precision: str = "fp32") -> TrainDevice:
    return device if isinstance(device, TrainDevice) else TrainDevice.of(device, precision)


def predict_group(
    models: list[nn.Module],
    x: np.ndarray,
    device: str | TrainDevice = "cpu",
    random_seeds: list[int] | None = None,
    precision: str = "fp32",
) -> np.ndarray:
    """Outputs float32 ``[K, N, 2]`` of K networks of one architecture on the same inputs ``[N, C, 39, 4]``
    (one batched program in inference mode; member ``k`` as :func:`predict` of ``models[k]``, and in the
    CPU layout exactly what a group of one gives it). ``random_seeds``: the random-input baseline, member
    ``k`` on N(0, 1) inputs drawn as :func:`predict` with ``seed=random_seeds[k]`` draws them."""
    from opencsi.localization.models import GroupedNetworks

    tdev = _as_device(device, precision)
    net = GroupedNetworks(models, tdev.device)
    out = np.zeros((len(models), int(x.shape[0]), 2), np.float32)

    def put(start: int, o: torch.Tensor) -> None:
        out[:, start : start + o.shape[1]] = o.cpu().numpy()

    with tdev.session():
        _group_outputs(net, x, tdev, random_seeds, put)
    return out


def predict(
    model: nn.Module,
    x: np.ndarray,
    device: str | TrainDevice = "cpu",
    batch: int = EVAL_BATCH,
    random_inputs: bool = False,
    seed: int = 0,
    precision: str = "fp32",
) -> np.ndarray:
    """Network outputs float32 ``[N, 2]`` (scaled-target units) for inputs ``[N, C, 39, 4]``."""
    tdev = _as_device(device, precision)
    model = model.to(tdev.device).eval()
    out = []
    gen = tdev.generator(seed) if random_inputs else None
    with tdev.session(), torch.inference_mode():
        for i in range(0, x.shape[0], batch):
            xb = tdev.tensor(x[i : i + batch])
            if random_inputs:
                xb = torch.randn(xb.shape, generator=gen, device=tdev.device)
            with tdev.autocast():
                out.append(model(xb).float().cpu().numpy())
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
