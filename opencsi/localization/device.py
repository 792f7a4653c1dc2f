"""Where and how training runs: the one place every device-dependent choice of training is made.

:class:`TrainDevice` holds the torch device and two choices made from it:

- the **layout** (``cpu`` or ``cuda``): how a batched group computes its members. ``cpu``: a training step
  computes one member at a time and evaluation goes member by member (one member's weights and activations
  stay in cache; a step is already one large product for one core), dropout masks come from the global
  RNG state a lone run would have; ``cuda``: a step computes every member at once, evaluation takes every
  member per chunk, dropout generators are seeded by the members' seeds on the device. The layout is the
  device's own by default; a CPU test may ask for the ``cuda`` layout on the CPU, so that every branch a
  GPU takes runs in the test suite.
- the **precision**: ``fp32`` (the default, as the paper), ``tf32`` (TF32 tensor-core products on CUDA,
  fp32 storage; on CPU the same as fp32) or ``bf16`` (``torch.autocast`` in bfloat16 around the forward
  passes: products in bf16, weights, gradients, Adam moments, the loss and every reduction in fp32;
  bfloat16 has fp32's exponent range, so no loss scaling is needed, unlike float16).

It also moves arrays onto the device (float32), makes the generators every random draw takes (seeded,
on the device or, for batch orders, on the CPU as a lone run), copies a member's weights off the device
and back, and, in :meth:`TrainDevice.session`, sets the process-wide switches (TF32, deterministic cuDNN
and cuBLAS) for the length of one training and restores them after.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from opencsi.parts.localizer import PRECISIONS

LAYOUTS = ("cpu", "cuda")
#: cuBLAS's deterministic workspace (NVIDIA cuBLAS docs, "Results reproducibility"): set before the
#: first CUDA product so that a rerun of a task computes the same sums in the same order
CUBLAS_WORKSPACE = ":4096:8"
#: float32 elements the widest activation of one evaluation chunk may hold in the ``cuda`` layout (128 MiB)
EVAL_ELEMENTS = 1 << 25
#: rows of an evaluation chunk in the ``cpu`` layout, member by member: one member's activations of the
#: paper CNN (4000 floats a row) stay within a few MiB of cache (measured on this project's 2-core
#: machine: 23.5 k rows in ~1.3 s at 256-512 rows against ~2.2 s in chunks of 4096)
EVAL_ROWS = 512
#: rows of an evaluation batch of N(0, 1) inputs (the random-input baseline draws its noise in chunks of
#: this many rows, the same in every layout)
EVAL_BATCH = 4096


def resolve_device(device: str | torch.device) -> torch.device:
    """``cuda`` only when asked for and present; otherwise an error that says so."""
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        from opencsi.errors import DependencyNotInstalled

        raise DependencyNotInstalled(
            "--device cuda: no CUDA device visible to torch (torch "
            f"{torch.__version__}); use --device cpu or install a CUDA build"
        )
    return dev


@dataclass(frozen=True)
class TrainDevice:
    """The device, layout and precision of one training (see the module docstring)."""

    device: torch.device
    layout: str
    precision: str = "fp32"

    @classmethod
    def of(cls, device: str | torch.device = "cpu", precision: str = "fp32", layout: str | None = None):
        """The device by name (``cpu``, ``cuda``, ``cuda:1``), its own layout unless ``layout`` is given."""
        if precision not in PRECISIONS:
            raise ValueError(f"precision {precision!r}: known are {', '.join(PRECISIONS)}")
        dev = resolve_device(device)
        lay = layout or ("cuda" if dev.type == "cuda" else "cpu")
        if lay not in LAYOUTS:
            raise ValueError(f"layout {lay!r}: known are {', '.join(LAYOUTS)}")
        return cls(dev, lay, precision)

    @classmethod
    def for_config(cls, cfg: Any) -> TrainDevice:
        """The device of a :class:`~opencsi.parts.localizer.TrainConfig` (its ``device``, ``precision``)."""
        return cls.of(cfg.device, getattr(cfg, "precision", "fp32"))

    # ----------------------------------------------------------------------------- layout

    def members_per_step(self, k: int, asked: int | None = None) -> int:
        """Members one training step computes at once: ``asked``, else 1 (``cpu``) or all ``k``."""
        if asked is not None:
            return max(1, int(asked))
        return 1 if self.layout == "cpu" else max(1, k)

    @property
    def eval_per_member(self) -> bool:
        return self.layout == "cpu"

    def eval_rows(self, k: int, row_width: int) -> int:
        """Rows of one evaluation chunk for ``k`` members whose widest activation is ``row_width`` floats."""
        if self.eval_per_member:
            return EVAL_ROWS
        return int(max(1, min(EVAL_BATCH, EVAL_ELEMENTS // max(1, k * row_width))))

    # ----------------------------------------------------------------------------- data and randomness

    def tensor(self, a: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``a`` as a contiguous float32 tensor on the device."""
        if isinstance(a, torch.Tensor):
            return a.to(self.device, torch.float32)
        return torch.from_numpy(np.ascontiguousarray(a, np.float32)).to(self.device)

    def generator(self, seed: int) -> torch.Generator:
        """A generator on the device seeded with ``seed`` (random inputs, CUDA dropout masks)."""
        return torch.Generator(device=self.device).manual_seed(int(seed))

    @staticmethod
    def order_generator(seed: int) -> torch.Generator:
        """The batch order's generator: on the CPU in every layout, so the order is a lone run's."""
        return torch.Generator(device="cpu").manual_seed(int(seed))

    def dropout_generator(self, seed: int) -> torch.Generator:
        """Member ``seed``'s dropout generator, made right after its network is built: in the ``cpu``
        layout one holding the global RNG state (a lone run's masks, mask for mask); in the ``cuda`` layout
        one seeded with ``seed`` on the device (the fused CUDA dropout kernel draws differently, so there
        members match lone runs in distribution)."""
        if self.layout == "cpu" and self.device.type == "cpu":
            g = torch.Generator()
            g.set_state(torch.get_rng_state())
            return g
        return self.generator(seed)

    # ----------------------------------------------------------------------------- precision

    def autocast(self) -> contextlib.AbstractContextManager:
        """The forward passes' context: bf16 autocast on the device, or nothing."""
        if self.precision == "bf16":
            return torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    @contextlib.contextmanager
    def session(self) -> Iterator[TrainDevice]:
        """Set TF32 (on for ``tf32`` only) and deterministic cuDNN / cuBLAS for one training; the process'
        previous settings come back after it."""
        matmul, cudnn = torch.backends.cuda.matmul, torch.backends.cudnn
        saved = (matmul.allow_tf32, cudnn.allow_tf32, cudnn.deterministic, cudnn.benchmark)
        if self.device.type == "cuda":
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)
        tf32 = self.precision == "tf32"
        matmul.allow_tf32, cudnn.allow_tf32 = tf32, tf32
        cudnn.deterministic, cudnn.benchmark = True, False
        try:
            yield self
        finally:
            matmul.allow_tf32, cudnn.allow_tf32, cudnn.deterministic, cudnn.benchmark = saved

    # ----------------------------------------------------------------------------- weights

    @staticmethod
    def member_state(params: dict[str, torch.Tensor], j: int) -> dict[str, torch.Tensor]:
        """Member ``j``'s weights of stacked parameters ``[K, ...]`` as detached CPU copies (a best epoch
        kept, a result handed back: off the device, so a finished member frees its memory there)."""
        return {n: p[j].detach().cpu().clone() for n, p in params.items()}

    def restore(self, model: torch.nn.Module, state: dict[str, torch.Tensor]) -> torch.nn.Module:
        """``model`` with ``state``'s weights, on the device."""
        model.load_state_dict(state)
        return model.to(self.device)
