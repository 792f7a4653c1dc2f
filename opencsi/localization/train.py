"""Training with early stopping on the validation set, prediction, and checkpoints.

The paper's recipe (reference.md §1.4): loss (MSE_x + MSE_y)/2, Adam with weight decay, early stopping on the
validation loss; batch 512 here. Inputs are z-scored by the caller (:class:`~opencsi.localization.data.
Standardizer`) and targets scaled by :class:`~opencsi.localization.data.TargetScaler`.

:func:`fit_group` trains K networks that differ only by seed as one batched program
(:class:`~opencsi.localization.models.GroupedNetworks`), each member exactly as :func:`fit` would train
it alone: its own initial weights, batch order, dropout masks, random inputs, Adam state, early stopping
and restarts; a stopped member leaves the batch with its best weights.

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

from opencsi.localization.models import paper_loss
from opencsi.parts.localizer import TrainConfig

log = logging.getLogger(__name__)


def _on_device(cfg: TrainConfig, dev, x_train, y_train, x_val, y_val) -> tuple:
    """The training and validation arrays as float32 tensors on ``dev``, and the run's schedule: batch
    size, steps per epoch, warm-up steps and patience (one lone fit and a group share it)."""
    xt = torch.from_numpy(np.ascontiguousarray(x_train, np.float32)).to(dev)
    yt = torch.from_numpy(np.ascontiguousarray(y_train, np.float32)).to(dev)
    xv = torch.from_numpy(np.ascontiguousarray(x_val, np.float32)).to(dev)
    yv = torch.from_numpy(np.ascontiguousarray(y_val, np.float32)).to(dev)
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
    with torch.inference_mode():
        for i in range(0, x.shape[0], batch):
            xb = x[i : i + batch]
            if random_inputs:
                xb = torch.randn(xb.shape, generator=gen, device=xb.device)
            yb = y[i : i + batch]
            total += float(paper_loss(model(xb), yb)) * xb.shape[0]
            n += xb.shape[0]
    return total / max(n, 1)


def _centroid_loss(y: torch.Tensor) -> float:
    """(MSE_x + MSE_y)/2 of predicting 0 (the training centroid in scaled-target units)."""
    if y.shape[0] == 0:
        return float("nan")
    return float(paper_loss(torch.zeros_like(y), y))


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
        cfg: hyper-parameters (``cfg.mode`` picks the paper's recipe or the robust one).
        seed: seeds the batch order and the random inputs.
    Returns:
        The model with the best validation epoch's weights, and the loss history (scaled-target units).
    """
    dev = resolve_device(cfg.device)
    model = model.to(dev)
    xt, yt, xv, yv, batch, steps_per_epoch, warmup_steps, patience = _on_device(
        cfg, dev, x_train, y_train, x_val, y_val
    )
    n = xt.shape[0]
    res = TrainResult(model=model, batch_size=batch, lr=cfg.lr)
    res.centroid_train_loss = _centroid_loss(yt)
    res.centroid_val_loss = _centroid_loss(yv)
    diverged_above = cfg.divergence_factor * res.centroid_train_loss
    init_state = copy.deepcopy(model.state_dict()) if cfg.robust and cfg.max_restarts else None
    gen = torch.Generator(device="cpu").manual_seed(seed)
    noise_gen = torch.Generator(device=dev).manual_seed(seed + 1) if cfg.random_inputs else None
    val_gen_seed = seed + 2
    lr = cfg.lr
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=cfg.weight_decay)
    best, best_state, bad, smooth, step = float("inf"), None, 0, None, 0
    epoch = 0
    while epoch < cfg.max_epochs:
        model.train()
        perm = torch.randperm(n, generator=gen).to(dev)
        total = 0.0
        for i in range(0, n, batch):
            if warmup_steps:
                for g in opt.param_groups:
                    g["lr"] = lr * min(1.0, (step + 1) / warmup_steps)
            idx = perm[i : i + batch]
            xb = xt[idx]
            if cfg.random_inputs:
                xb = torch.randn(xb.shape, generator=noise_gen, device=dev)
            loss = paper_loss(model(xb), yt[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            total += float(loss.detach()) * idx.shape[0]
        res.samples_seen += n
        train_loss = total / max(n, 1)
        diverged = not np.isfinite(train_loss) or (cfg.robust and train_loss > diverged_above)
        if diverged and init_state is not None and len(res.restarts) < cfg.max_restarts:
            lr *= 0.5
            res.restarts.append({"epoch": len(res.train_loss), "train_loss": train_loss, "lr": lr})
            log.info("epoch %d diverged (training loss %.3g); restarting at lr %.3g", epoch, train_loss, lr)
            model.load_state_dict(init_state)
            opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=cfg.weight_decay)
            res.train_loss.clear()
            res.val_loss.clear()
            res.criterion.clear()
            best, best_state, bad, smooth, step, epoch = float("inf"), None, 0, None, 0, 0
            continue
        res.train_loss.append(train_loss)
        vgen = torch.Generator(device=dev).manual_seed(val_gen_seed) if cfg.random_inputs else None
        v = _evaluate_loss(model, xv, yv, 4096, cfg.random_inputs, vgen)
        res.val_loss.append(v)
        if not np.isfinite(train_loss):
            log.warning("training diverged at epoch %d (loss %s); keeping the best epoch", epoch, train_loss)
            res.criterion.append(float("nan"))
            res.stopped = "diverged"
            break
        a = cfg.smoothing if cfg.robust else 0.0
        smooth = v if smooth is None or not np.isfinite(smooth) else a * smooth + (1 - a) * v
        res.criterion.append(smooth)
        if smooth < best:
            best, bad, res.best_epoch = smooth, 0, epoch
            best_state = copy.deepcopy(model.state_dict())
        else:
            bad += 1
            if bad >= patience and epoch + 1 >= (cfg.min_epochs if cfg.robust else 0):
                res.stopped = "early"
                break
        epoch += 1
    if not res.stopped:
        res.stopped = "max_epochs"
    res.lr = lr
    if best_state is not None:
        model.load_state_dict(best_state)
    return res


#: float32 elements the widest activation of one grouped evaluation chunk may hold on a GPU (128 MiB)
EVAL_ELEMENTS = 1 << 25
#: rows of a grouped evaluation chunk on CPU, evaluated member by member: one member's activations of
#: the paper CNN (4000 floats a row) stay within a few MiB of cache (measured on this project's 2-core
#: machine: 23.5 k rows in ~1.3 s at 256-512 rows against ~2.2 s in chunks of 4096)
EVAL_ROWS = 512
#: members one CPU training step computes at once (see :func:`fit_group`). Measured on this project's
#: 2-core machine, one thread, 10 members, per-model training samples per CPU second: 4000 training rows
#: 4742 / 4623 / 3809 / 3160 at 1 / 2 / 5 / 10 members a step (lone fit 3511); 1060 training + 23.5 k
#: validation rows 661 / 669 / 645 / 628 (lone 541). One core gains nothing from computing members
#: together (a step is already a large product); a GPU does, and there a step takes every member.
TRAIN_MEMBERS = 1
#: rows of a lone run's evaluation / prediction batch; the random-input baseline's N(0, 1) inputs are drawn
#: in chunks of this many rows, so a grouped member draws the same numbers
EVAL_BATCH = 4096
#: Adam's defaults (torch.optim.Adam: betas, eps), which :func:`fit` uses
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def seeded_networks(build, seeds: list[int], device: str = "cpu") -> tuple[list[nn.Module], list[Any]]:
    """One network per seed built as a lone run builds it (``torch.manual_seed(seed)``, then ``build()``),
    and for each a dropout generator in the state the lone run's dropout draws from: on CPU the global
    RNG state right after the build, so :func:`fit_group` gives the lone run's masks; on CUDA a generator
    seeded with ``seed`` (the fused CUDA dropout kernel draws its masks differently, so there the members
    match lone runs in distribution, not mask for mask)."""
    dev = resolve_device(device)
    models, gens = [], []
    for s in seeds:
        torch.manual_seed(int(s))
        models.append(build())
        if dev.type == "cpu":
            g = torch.Generator()
            g.set_state(torch.get_rng_state())
        else:
            g = torch.Generator(device=dev).manual_seed(int(s))
        gens.append(g)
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
    """(MSE_x + MSE_y)/2 of each member: ``out``, ``y`` ``[K, B, 2]`` -> ``[K]``."""
    return 0.5 * (((out[..., 0] - y[..., 0]) ** 2).mean(1) + ((out[..., 1] - y[..., 1]) ** 2).mean(1))


def _group_outputs(net, x, dev, random_seeds: list[int] | None, each) -> None:
    """Evaluation of every member of ``net`` over the rows of ``x`` (a tensor on ``dev`` or a numpy array)
    in inference mode, chunk by chunk of :data:`EVAL_ROWS` rows and, on CPU, member by member in a chunk
    (the chunk's input prepared once); ``each(start, out [K, c, 2])`` is called per chunk.
    ``random_seeds``: N(0, 1) inputs instead, member ``j`` drawing them from a generator seeded
    ``random_seeds[j]`` in chunks of :data:`EVAL_BATCH` rows as a lone run does."""
    k = len(net)
    n = int(x.shape[0])
    per_member = dev.type == "cpu"
    # on a GPU all members at once, as many rows as EVAL_ELEMENTS allows
    rows = (
        EVAL_ROWS if per_member else int(max(1, min(EVAL_BATCH, EVAL_ELEMENTS // max(1, k * net.row_width))))
    )

    def run(xb: torch.Tensor) -> torch.Tensor:
        if not per_member:
            return net.forward(xb)
        if xb.dim() == 4:
            return torch.cat([net.forward(xb, member=j) for j in range(k)])
        return torch.cat([net.forward(xb[j], member=j) for j in range(k)])

    with torch.inference_mode():
        if random_seeds is None:
            for i in range(0, n, rows):
                xb = x[i : i + rows]
                if not isinstance(xb, torch.Tensor):
                    xb = torch.from_numpy(np.ascontiguousarray(xb, np.float32))
                each(i, run(xb.to(dev)))
            return
        gens = [torch.Generator(device=dev).manual_seed(int(s)) for s in random_seeds]
        shape = tuple(x.shape[1:])
        for i in range(0, n, EVAL_BATCH):
            c = min(EVAL_BATCH, n - i)
            noise = torch.stack([torch.randn((c, *shape), generator=g, device=dev) for g in gens])
            for j in range(0, c, rows):
                each(i + j, run(noise[:, j : j + rows]))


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
        train_members: members a training step computes at once (default :data:`TRAIN_MEMBERS` on CPU,
            all of them on a GPU).
    Returns:
        One :class:`TrainResult` per member, its ``model`` (the member's own module) holding its best
        epoch's weights. A member that stops (early, diverged, at ``max_epochs``) is frozen and leaves the
        batch; the others go on.

    Member ``k`` matches a lone :func:`fit` of ``models[k]`` up to floating-point summation order in the
    batched products (relative 1e-7 a step on CPU; the test suite checks the best epochs and predictions).
    """
    from opencsi.localization.models import GroupedNetworks

    k_all = len(models)
    if len(seeds) != k_all:
        raise ValueError(f"fit_group: {len(seeds)} seeds for {k_all} networks")
    dev = resolve_device(cfg.device)
    xt, yt, xv, yv, batch, steps_per_epoch, warmup_steps, patience = _on_device(
        cfg, dev, x_train, y_train, x_val, y_val
    )
    n = xt.shape[0]
    min_epochs = cfg.min_epochs if cfg.robust else 0
    net = GroupedNetworks(models, dev)
    if train_members is None:
        train_members = TRAIN_MEMBERS if dev.type == "cpu" else k_all
    train_members = max(1, int(train_members))
    gens = dropout_generators or [torch.Generator(device=dev).manual_seed(int(s)) for s in seeds]
    perm_gens = [torch.Generator(device="cpu").manual_seed(int(s)) for s in seeds]
    noise_gens = (
        [torch.Generator(device=dev).manual_seed(int(s) + 1) for s in seeds] if cfg.random_inputs else None
    )
    res = [TrainResult(model=m, batch_size=batch, lr=cfg.lr) for m in models]
    c_train, c_val = _centroid_loss(yt), _centroid_loss(yv)
    for r in res:
        r.centroid_train_loss, r.centroid_val_loss = c_train, c_val
    diverged_above = cfg.divergence_factor * c_train
    init = (
        {nm: p.detach().clone() for nm, p in net.params.items()} if cfg.robust and cfg.max_restarts else None
    )
    lr = [cfg.lr] * k_all
    step, epoch, bad = [0] * k_all, [0] * k_all, [0] * k_all
    best = [float("inf")] * k_all
    best_state: list[dict[str, torch.Tensor] | None] = [None] * k_all
    smooth: list[float | None] = [None] * k_all
    active = list(range(k_all)) if cfg.max_epochs > 0 else []
    m1 = {nm: torch.zeros_like(p) for nm, p in net.params.items()}
    m2 = {nm: torch.zeros_like(p) for nm, p in net.params.items()}
    shape = tuple(xt.shape[1:])

    def finish(k: int, j: int) -> None:
        res[k].model.load_state_dict(net.state_dict(j))
        if best_state[k] is not None:
            res[k].model.load_state_dict(best_state[k])
        res[k].model.to(dev)
        res[k].lr = lr[k]

    while active:
        perms = torch.stack([torch.randperm(n, generator=perm_gens[k]) for k in active]).to(dev)
        totals = [0.0] * len(active)
        for i in range(0, n, batch):
            idx = perms[:, i : i + batch]
            lrs = [lr[k] * (min(1.0, (step[k] + 1) / warmup_steps) if warmup_steps else 1.0) for k in active]
            for k in active:
                step[k] += 1
            steps = [step[k] for k in active]
            # train_members members at a time, each slice its own leaf tensors: one slice's weights,
            # activations, gradients and Adam moments stay within cache (all 10 at once ran at 0.6x a lone
            # run's rate on CPU); Adam updates the slice in place
            for a in range(0, len(active), train_members):
                b = min(len(active), a + train_members)
                sub = {nm: p.detach()[a:b].requires_grad_(True) for nm, p in net.params.items()}
                if noise_gens is not None:
                    xb = torch.stack(
                        [
                            torch.randn((idx.shape[1], *shape), generator=noise_gens[k], device=dev)
                            for k in active[a:b]
                        ]
                    )
                else:
                    xb = xt[idx[a:b]]
                out = net.forward(xb, [gens[k] for k in active[a:b]], params=sub)
                per = _member_loss(out, yt[idx[a:b]])
                per.sum().backward()
                _adam_step(
                    sub,
                    {nm: t[a:b] for nm, t in m1.items()},
                    {nm: t[a:b] for nm, t in m2.items()},
                    lrs[a:b],
                    steps[a:b],
                    cfg.weight_decay,
                )
                for j, v in enumerate(per.detach().tolist()):
                    totals[a + j] += v * idx.shape[1]
        val = [0.0] * len(active)

        def add_val(start: int, out: torch.Tensor, val: list[float] = val) -> None:
            c = out.shape[1]
            for j, v in enumerate(_member_loss(out, yv[start : start + c].expand(out.shape)).tolist()):
                val[j] += v * c

        vseeds = [int(seeds[k]) + 2 for k in active] if cfg.random_inputs else None
        _group_outputs(net, xv, dev, vseeds, add_val)
        val = [v / max(int(yv.shape[0]), 1) for v in val]
        keep: list[int] = []
        for j, k in enumerate(active):
            r = res[k]
            r.samples_seen += n
            train_loss = totals[j] / max(n, 1)
            diverged = not np.isfinite(train_loss) or (cfg.robust and train_loss > diverged_above)
            if diverged and init is not None and len(r.restarts) < cfg.max_restarts:
                lr[k] *= 0.5
                r.restarts.append({"epoch": len(r.train_loss), "train_loss": train_loss, "lr": lr[k]})
                log.info(
                    "member %d (seed %s): epoch %d diverged; restarting at lr %.3g",
                    k,
                    seeds[k],
                    epoch[k],
                    lr[k],
                )
                with torch.no_grad():
                    for nm, p in net.params.items():
                        p[j].copy_(init[nm][k])
                        m1[nm][j].zero_()
                        m2[nm][j].zero_()
                r.train_loss.clear()
                r.val_loss.clear()
                r.criterion.clear()
                best[k], best_state[k], smooth[k] = float("inf"), None, None
                bad[k] = step[k] = epoch[k] = 0
                keep.append(j)
                continue
            r.train_loss.append(train_loss)
            v = val[j]
            r.val_loss.append(v)
            if not np.isfinite(train_loss):
                log.warning(
                    "member %d (seed %s) diverged at epoch %d; keeping its best epoch", k, seeds[k], epoch[k]
                )
                r.criterion.append(float("nan"))
                r.stopped = "diverged"
                finish(k, j)
                continue
            a = cfg.smoothing if cfg.robust else 0.0
            s_prev = smooth[k]
            smooth[k] = v if s_prev is None or not np.isfinite(s_prev) else a * s_prev + (1 - a) * v
            r.criterion.append(smooth[k])
            if smooth[k] < best[k]:
                best[k], bad[k], r.best_epoch = smooth[k], 0, epoch[k]
                best_state[k] = net.state_dict(j)
            else:
                bad[k] += 1
                if bad[k] >= patience and epoch[k] + 1 >= min_epochs:
                    r.stopped = "early"
                    finish(k, j)
                    continue
            epoch[k] += 1
            if epoch[k] >= cfg.max_epochs:
                r.stopped = "max_epochs"
                finish(k, j)
                continue
            keep.append(j)
        if len(keep) < len(active):
            if keep:
                net.keep(keep)
                m1 = {nm: t[keep].clone() for nm, t in m1.items()}
                m2 = {nm: t[keep].clone() for nm, t in m2.items()}
            active = [active[j] for j in keep]
    for r in res:
        if not r.stopped:  # max_epochs == 0
            r.stopped = "max_epochs"
            r.model.to(dev)
    return res


def predict_group(
    models: list[nn.Module],
    x: np.ndarray,
    device: str = "cpu",
    random_seeds: list[int] | None = None,
) -> np.ndarray:
    """Outputs float32 ``[K, N, 2]`` of K networks of one architecture on the same inputs ``[N, C, 39, 4]``
    (one batched program in inference mode; member ``k`` as :func:`predict` of ``models[k]``).
    ``random_seeds``: the random-input baseline, member ``k`` on N(0, 1) inputs drawn as :func:`predict`
    with ``seed=random_seeds[k]`` draws them."""
    from opencsi.localization.models import GroupedNetworks

    dev = resolve_device(device)
    net = GroupedNetworks(models, dev)
    out = np.zeros((len(models), int(x.shape[0]), 2), np.float32)

    def put(start: int, o: torch.Tensor) -> None:
        out[:, start : start + o.shape[1]] = o.cpu().numpy()

    _group_outputs(net, x, dev, random_seeds, put)
    return out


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
    with torch.inference_mode():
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
