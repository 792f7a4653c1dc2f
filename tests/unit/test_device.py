"""The training device path: one place (:class:`~opencsi.localization.device.TrainDevice`) for the device,
the layout a GPU takes (every member in one step, evaluation of every member at once, seeded dropout
generators), bf16 autocast, the TF32 and determinism switches, and moving members' weights.

Every layout runs here on the CPU, so the branches a GPU takes are exercised without one; with a CUDA
device visible the same checks run on it too.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from opencsi.experiments.tasks import MAX_GROUP, group_tasks
from opencsi.localization.device import TrainDevice
from opencsi.localization.models import PaperCNN
from opencsi.localization.train import TrainConfig, fit, fit_group, predict_group, seeded_networks

DEVICES = [
    "cpu",
    pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no GPU")),
]


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def data():
    """A learnable toy problem: 192 training and 96 validation rows of the features' shape."""
    rng = np.random.default_rng(1)
    n = 288
    pos = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    ramp = np.arange(39, dtype=np.float32)[None, :, None] / 39
    x = rng.standard_normal((n, 2, 39, 4)).astype(np.float32) * 0.5
    x[:, 0] += pos[:, :1, None] * ramp
    x[:, 1] += pos[:, 1:, None] * ramp
    return x[:192], pos[:192], x[192:], pos[192:]


def _train(data, tdev: TrainDevice, cfg: TrainConfig, seeds=(0, 1, 2), masks: TrainDevice | None = None):
    """Train and predict three seeds; ``masks``: the layout whose dropout generators to take."""
    models, gens = seeded_networks(lambda: PaperCNN(2), list(seeds), masks or tdev)
    res = fit_group(models, *data, cfg, list(seeds), gens, device=tdev)
    pred = predict_group([r.model for r in res], data[2], device=tdev)
    return res, pred


CFG = TrainConfig(lr=1e-3, batch_size=64, max_epochs=4, patience=2)


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("layout", ["cpu", "cuda"])
@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_every_layout_and_precision_trains_reproducibly_and_hands_back_its_members(
    data, device, layout, precision
):
    tdev = TrainDevice.of(device, precision, layout=layout)
    res, pred = _train(data, tdev, CFG)
    again, pred2 = _train(data, tdev, CFG)
    np.testing.assert_array_equal(pred, pred2)  # seeded: a rerun is the same run
    assert [r.val_loss for r in res] == [r.val_loss for r in again]
    for r in res:
        assert r.stopped in ("early", "max_epochs") and len(r.train_loss) >= 2
        assert r.val_loss[r.best_epoch] < r.centroid_val_loss  # it learned, in every precision
        assert all(isinstance(v, float) and np.isfinite(v) for v in r.train_loss + r.val_loss)
        p = next(r.model.parameters())
        assert p.device.type == tdev.device.type and p.dtype == torch.float32  # weights stay fp32
    assert pred.dtype == np.float32 and np.isfinite(pred).all()
    assert not np.array_equal(pred[0], pred[1])  # the members are different networks


def test_the_gpu_layout_matches_the_cpu_layout_and_bf16_stays_near_fp32(data):
    """The GPU layout computes every member in one step and every member's evaluation at once: given the
    same dropout masks, the same arithmetic up to summation order; bf16 autocast keeps a network's
    predictions within a few per cent of the target scale of fp32's."""
    on_cpu = TrainDevice.of("cpu", layout="cpu")
    cpu, p_cpu = _train(data, on_cpu, CFG)
    gpu, p_gpu = _train(data, TrainDevice.of("cpu", layout="cuda"), CFG, masks=on_cpu)
    for a, b in zip(cpu, gpu, strict=True):
        assert (a.best_epoch, len(a.train_loss)) == (b.best_epoch, len(b.train_loss))
        np.testing.assert_allclose(b.val_loss, a.val_loss, rtol=1e-4)
    np.testing.assert_allclose(p_gpu, p_cpu, atol=1e-3)
    _, p_bf16 = _train(data, TrainDevice.of("cpu", "bf16"), TrainConfig(lr=1e-3, batch_size=64, max_epochs=1))
    _, p_fp32 = _train(data, TrainDevice.of("cpu"), TrainConfig(lr=1e-3, batch_size=64, max_epochs=1))
    assert 0 < np.abs(p_bf16 - p_fp32).max() < 0.05


def test_bf16_autocast_computes_the_loss_and_its_reductions_in_fp32(data):
    from opencsi.localization.train import _member_loss

    tdev = TrainDevice.of("cpu", "bf16")
    w = torch.randn(3, 5, 8)
    with tdev.autocast():
        out = torch.baddbmm(torch.zeros(3, 1, 8), torch.randn(3, 4, 5), w)
    assert out.dtype == torch.bfloat16  # the products run in bf16 ...
    assert _member_loss(out[..., :2], torch.zeros(3, 4, 2)).dtype == torch.float32  # ... the loss in fp32
    assert TrainDevice.of("cpu").autocast().__class__.__name__ == "nullcontext"


@pytest.mark.parametrize("precision", ["fp32", "tf32", "bf16"])
def test_a_session_sets_tf32_and_determinism_for_one_training_only(precision):
    matmul, cudnn = torch.backends.cuda.matmul, torch.backends.cudnn
    before = (matmul.allow_tf32, cudnn.allow_tf32, cudnn.deterministic, cudnn.benchmark)
    with TrainDevice.of("cpu", precision).session():
        assert matmul.allow_tf32 is (precision == "tf32") and cudnn.allow_tf32 is (precision == "tf32")
        assert cudnn.deterministic and not cudnn.benchmark
    assert (matmul.allow_tf32, cudnn.allow_tf32, cudnn.deterministic, cudnn.benchmark) == before


def test_a_lone_fit_takes_the_device_path_too(data):
    cfg = TrainConfig(lr=1e-3, batch_size=64, max_epochs=2, precision="bf16")
    torch.manual_seed(0)
    r = fit(PaperCNN(2), *data, cfg, 0)
    assert len(r.train_loss) == 2 and all(np.isfinite(r.val_loss))


def test_member_weights_leave_the_device_as_copies_and_come_back():
    tdev = TrainDevice.of("cpu")
    params = {"w": torch.arange(6.0).reshape(3, 2).requires_grad_(True)}
    state = tdev.member_state(params, 1)
    assert state["w"].tolist() == [2.0, 3.0] and not state["w"].requires_grad
    params["w"].data.zero_()
    assert state["w"].tolist() == [2.0, 3.0]  # a copy, not a view of the stack
    lin = torch.nn.Linear(2, 1, bias=False)
    tdev.restore(lin, {"weight": state["w"][None]})
    assert lin.weight.tolist() == [[2.0, 3.0]]


def test_unknown_precision_or_layout_and_a_missing_gpu_are_refused():
    with pytest.raises(ValueError, match="precision 'fp16'"):
        TrainDevice.of("cpu", "fp16")
    with pytest.raises(ValueError, match="precision 'fp8'"):
        TrainConfig(precision="fp8")
    with pytest.raises(ValueError, match="layout 'tpu'"):
        TrainDevice.of("cpu", layout="tpu")
    if not torch.cuda.is_available():
        from opencsi.errors import DependencyNotInstalled

        with pytest.raises(DependencyNotInstalled, match="no CUDA device"):
            TrainDevice.of("cuda")


def test_groups_hold_up_to_30_members_on_a_gpu_and_5_on_a_cpu():
    base = {"experiment": "x", "method": "paper-cnn", "method_spec": "paper-cnn", "train": {"device": "cuda"}}
    gpu = [dict(base, seed=s, task_id=f"t{s}") for s in range(MAX_GROUP + 1)]
    assert MAX_GROUP == 30 and [len(g) for g in group_tasks(gpu)] == [30, 1]
    cpu = [dict(t, train={"device": "cpu"}) for t in gpu[:7]]
    assert [len(g) for g in group_tasks(cpu)] == [5, 2]


def test_on_a_gpu_a_task_id_names_its_group_and_a_broken_group_trains_again_whole():
    from opencsi.experiments.tasks import pin_groups, task_id, tasks_to_run

    base = {"experiment": "x", "split_name": "s", "method": "paper-cnn", "method_spec": "paper-cnn"}
    tasks = [dict(base, seed=s, train={"device": "cuda"}) for s in range(4)]
    for t in tasks:
        t["task_id"] = task_id(t)
    alone = task_id(dict(tasks[0], trained_with=[0]))
    pin_groups(tasks)
    assert all(t["trained_with"] == [0, 1, 2, 3] for t in tasks)
    assert len({t["task_id"] for t in tasks}) == 4 and tasks[0]["task_id"] != alone
    assert pin_groups([dict(t) for t in tasks])[0]["task_id"] == tasks[0]["task_id"]  # the plan is stable
    done = {t["task_id"] for t in tasks[:3]}
    assert tasks_to_run(tasks, done) == tasks  # one missing: the group again, whole
    assert tasks_to_run(tasks, done | {tasks[3]["task_id"]}) == []
    cpu = [dict(base, seed=s, train={"device": "cpu"}) for s in range(3)]
    for t in cpu:
        t["task_id"] = task_id(t)
    ids = [t["task_id"] for t in cpu]
    pin_groups(cpu)  # on a CPU a member's result is its lone run's: ids stay
    assert [t["task_id"] for t in cpu] == ids and tasks_to_run(cpu, {ids[0]}) == cpu[1:]
