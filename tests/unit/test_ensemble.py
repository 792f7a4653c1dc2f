"""Seeds trained as one: a batched group's members against the same networks trained alone.

A task's result is the same alone, batched or rerun, digit for digit: a network method trains alone as a
group of one, and in the CPU layout each member's steps, evaluation and sums are its own whatever the
group (:func:`test_a_batched_sweep_gives_each_task_the_result_it_has_alone`).

Tolerance, against :func:`~opencsi.localization.train.fit` (``torch.nn`` layers, what a network outside
the grouped architectures trains with). A member and such a lone run compute the same arithmetic except
the summation order inside the batched products (``torch.baddbmm`` over members against ``conv2d`` /
``linear``): about 1e-7 relative a
step. At the learning rates used here (1e-3, the paper's holes and the project's own networks; 1e-4 is
tamer still) that stays below 1e-4 relative in every training and validation loss over the epochs of
these tests, so the tests ask for the same epochs, stops and best epoch, losses within 1e-4 relative and
predictions within 1e-3 of the target scale (targets are positions over their RMS spread about the
centroid: 1e-3 is about 1.5 mm on the paper's map; the random-input baseline, fitting noise, drifts the
most, ~6e-4). At lr 1e-2 with a warm-up (the robust mode of random TP) training is
chaotic enough that the difference grows to ~1e-3 of the loss in a few epochs, as a 1e-7 perturbation of
a lone run's gradients grows: members then agree with lone runs in distribution, not digit for digit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from opencsi.experiments import splits as S
from opencsi.experiments.tasks import group_tasks, run_task, sweep_tasks, task_id
from opencsi.localization.data import load_features, save_features
from opencsi.localization.models import GroupedNetworks, MLPNet, PaperCNN
from opencsi.localization.synthetic import synthetic_feature_set
from opencsi.localization.train import (
    TrainConfig,
    fit,
    fit_group,
    predict,
    predict_group,
    robust_config,
    seeded_networks,
)

REL = 1e-4
#: predictions, in target units (positions over their RMS spread)
PRED_ATOL = 1e-3


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def data():
    """A learnable toy problem: 240 training and 160 validation rows of the features' shape."""
    rng = np.random.default_rng(0)
    n = 400
    pos = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    ramp = np.arange(39, dtype=np.float32)[None, None, :, None] / 39
    x = rng.standard_normal((n, 2, 39, 4)).astype(np.float32) * 0.5
    x[:, 0] += pos[:, :1, None] * ramp[0]
    x[:, 1] += pos[:, 1:, None] * ramp[0]
    return x[:240], pos[:240], x[240:], pos[240:]


@pytest.mark.parametrize("kind", ["paper-cnn", "mlp"])
def test_grouped_layers_give_each_networks_outputs(kind):
    build = (lambda: PaperCNN(2)) if kind == "paper-cnn" else (lambda: MLPNet(2))
    models = []
    for s in range(3):
        torch.manual_seed(s)
        models.append(build().eval())
    g = GroupedNetworks(models)
    x = torch.randn(3, 5, 2, 39, 4)
    shared = torch.randn(5, 2, 39, 4)
    with torch.no_grad():
        each = torch.stack([m(x[i]) for i, m in enumerate(models)])
        same = torch.stack([m(shared) for m in models])
        assert torch.allclose(g.forward(x), each, atol=1e-5, rtol=1e-5)
        assert torch.allclose(g.forward(shared), same, atol=1e-5, rtol=1e-5)
    assert not torch.allclose(each[0], each[1])  # the members are different networks


def test_grouped_dropout_draws_the_lone_runs_masks():
    models, gens = seeded_networks(lambda: PaperCNN(2), [4])
    g = GroupedNetworks(models)
    x = torch.randn(7, 2, 39, 4)
    torch.manual_seed(4)
    PaperCNN(2)  # the lone run: the global RNG where its training starts
    lone = models[0].train()(x)
    assert torch.allclose(g.forward(x[None], gens)[0], lone, atol=1e-5)
    assert not torch.allclose(g.forward(x[None], None)[0], lone, atol=1e-3)  # dropout off differs


def _lone(seeds, cfg, data, build):
    out = []
    for s in seeds:
        torch.manual_seed(s)
        out.append(fit(build(), *data, cfg, s))
    return out


def _assert_members_match(lone, grouped, x_val, random_inputs, seeds):
    for a, b in zip(lone, grouped, strict=True):
        assert (b.best_epoch, len(b.train_loss), b.stopped) == (a.best_epoch, len(a.train_loss), a.stopped)
        assert len(b.restarts) == len(a.restarts)
        np.testing.assert_allclose(b.val_loss, a.val_loss, rtol=REL)
        np.testing.assert_allclose(b.train_loss, a.train_loss, rtol=REL)
    kw = [{"random_inputs": random_inputs, "seed": s + 3} for s in seeds]
    pl = np.stack([predict(r.model, x_val, **k) for r, k in zip(lone, kw, strict=True)])
    pg = predict_group(
        [r.model for r in grouped], x_val, random_seeds=[s + 3 for s in seeds] if random_inputs else None
    )
    np.testing.assert_allclose(pg, pl, atol=PRED_ATOL)


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
@pytest.mark.parametrize(("random_inputs", "train_members"), [(False, 1), (False, 3), (True, 2)])
def test_members_of_a_group_train_as_they_would_alone(data, random_inputs, train_members):
    """The paper's recipe (batch 64 here, patience 2): the three seeds stop at different epochs, so the
    group shrinks as they stop; each member keeps its best epoch. A step computes one member at a time
    (the CPU default), all three (a GPU's) or two and one."""
    cfg = TrainConfig(
        lr=1e-3, weight_decay=1e-3, batch_size=64, max_epochs=10, patience=2, random_inputs=random_inputs
    )
    seeds = [0, 1, 2]
    lone = _lone(seeds, cfg, data, lambda: PaperCNN(2))
    models, gens = seeded_networks(lambda: PaperCNN(2), seeds)
    grouped = fit_group(models, *data, cfg, seeds, gens, train_members=train_members)
    _assert_members_match(lone, grouped, data[2], random_inputs, seeds)
    if not random_inputs:
        assert len({len(r.train_loss) for r in lone}) > 1, "the members should stop at different epochs"


def test_robust_members_restart_and_stop_as_they_would_alone(data):
    """The robust mode: smaller batches, warm-up, smoothing, min_epochs; a divergence threshold under the
    first epochs' loss makes members restart at half the learning rate."""
    cfg = robust_config(lr=1e-3, max_epochs=12, patience=3, divergence_factor=0.65)
    seeds = [3, 7]  # 3 restarts twice, 7 never: the members run at different steps and rates
    lone = _lone(seeds, cfg, data, lambda: MLPNet(2))
    assert [len(r.restarts) for r in lone] == [2, 0]
    models, gens = seeded_networks(lambda: MLPNet(2), seeds)
    grouped = fit_group(models, *data, cfg, seeds, gens, train_members=2)
    _assert_members_match(lone, grouped, data[2], False, seeds)
    assert [r.lr for r in grouped] == [r.lr for r in lone]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("ensemble")
    path = save_features(
        d / "features.h5", synthetic_feature_set(n_lines=3, n_points=40, snapshots=3, seed=2)
    )
    fs = load_features(path)
    sp = S.random_tp(fs.locations(), 0, sha=fs.sha256)
    sp_path = sp.save(d / "splits")
    tasks = []
    for method in ("paper-cnn", "random-input", "knn"):
        for seed in range(1 if method == "knn" else 3):
            t = {
                "experiment": "random-tp",
                "features": str(path),
                "features_sha256": fs.sha256,
                "split_path": str(sp_path),
                "split_name": sp.name,
                "split_hash": sp.hash,
                "method": method,
                "seed": seed,
                "train": {"lr": 1e-3, "weight_decay": 1e-3, "batch_size": 64, "max_epochs": 4, "patience": 2},
                "snapshots_per_location": 2,
                "checkpoint_dir": str(d / "ckpt"),
            }
            t["task_id"] = task_id(t)
            tasks.append(t)
    return {"dir": d, "tasks": tasks}


def test_tasks_that_differ_only_by_seed_form_one_group(sweep):
    tasks = sweep["tasks"]
    groups = group_tasks(tasks)
    assert [[t["method"] for t in g] for g in groups] == [["paper-cnn"] * 3, ["random-input"] * 3, ["knn"]]
    knn_cnn = [dict(t, method="knn-cnn", method_spec="knn-cnn") for t in tasks[:2]]
    assert [len(g) for g in group_tasks(knn_cnn)] == [1, 1]  # its own fit: task by task, over the workers
    assert [len(g) for g in group_tasks(tasks, max_size=2)] == [2, 1, 2, 1, 1]
    many = [dict(tasks[0], seed=s, task_id=f"t{s}") for s in range(12)]
    assert [len(g) for g in group_tasks(many)] == [5, 5, 2]  # CPU: small groups
    gpu = [dict(t, train=dict(t["train"], device="cuda")) for t in many]
    assert [len(g) for g in group_tasks(gpu)] == [12]
    budget = [dict(t, budget_s=60.0) for t in tasks[:3]]
    assert [len(g) for g in group_tasks(budget)] == [1, 1, 1]  # a task with its own budget runs alone


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_a_batched_sweep_gives_each_task_the_result_it_has_alone(sweep):
    tasks = sweep["tasks"]
    seen = []
    batched = sweep_tasks(tasks, workers=1, on_result=lambda t, r: seen.append(t["task_id"]))
    assert sorted(seen) == sorted(t["task_id"] for t in tasks)
    for t, b in zip(tasks, batched, strict=True):
        assert "error" not in b, b.get("error")
        a = run_task(t)
        assert b["task_id"] == a["task_id"] == t["task_id"] and b["seed"] == a["seed"]
        ha, hb = a["history"], b["history"]
        assert (hb.get("best_epoch"), hb.get("epochs"), hb.get("stopped")) == (
            ha.get("best_epoch"),
            ha.get("epochs"),
            ha.get("stopped"),
        )
        # same task, same result: a member of a batch is its lone run, digit for digit (a lone network
        # trains as a group of one, and a member's every step, evaluation and sum is its own)
        assert b["test"] == a["test"] and ha.get("val_loss") == hb.get("val_loss")
        assert ha.get("train_loss") == hb.get("train_loss")
        assert b["config"] == a["config"] and b["n_rows"] == a["n_rows"]
        assert ("batched" in b) == (t["method"] != "knn")
        if "checkpoint" in b:
            assert b["checkpoint"] == a["checkpoint"]
    json.dumps(batched)  # results stay JSON
    again = run_task(tasks[1])  # a rerun of a task id reproduces its result
    assert again["test"] == batched[1]["test"] and again["history"] == batched[1]["history"]
    members = {json.dumps(b["test"]["pred_mean_m"]) for b in batched if b["method"] == "paper-cnn"}
    assert len(members) == 3  # three seeds, three different networks


def test_no_batch_seeds_runs_every_task_alone(sweep):
    tasks = sweep["tasks"][:2]
    res = sweep_tasks(tasks, batch_seeds=False, workers=1)
    assert all("batched" not in r and "error" not in r for r in res)


@pytest.mark.slow  # a local Ray takes seconds to start (44 s of this test at load 15 on 2 cores)
def test_a_batched_sweep_on_local_ray_matches_the_process_pool(sweep):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'opencsi-twin[distributed]')")
    tasks = sweep["tasks"][:3]  # one group of three seeds
    local = sweep_tasks(tasks, workers=1)
    ray_res = sweep_tasks(tasks, executor="ray", workers=2)
    for a, b in zip(local, ray_res, strict=True):
        assert "error" not in b, b.get("error")
        assert b["task_id"] == a["task_id"] and b["batched"]["members"] == 3
        assert b["history"]["best_epoch"] == a["history"]["best_epoch"]
        np.testing.assert_allclose(b["test"]["pred_mean_m"], a["test"]["pred_mean_m"], atol=1e-6)


@pytest.mark.parametrize("flag", [[], ["--no-batch-seeds"]])
def test_the_experiment_command_batches_seeds_unless_told_not_to(sweep, tmp_path, flag):
    from opencsi.commands.cli import main

    features = sweep["tasks"][0]["features"]
    argv = ["experiment", "random-tp", "--features", features, "--out", str(tmp_path), "--scale", "smoke"]
    argv += ["--model", "paper-cnn", "--seeds", "2", "--epochs", "2", "--workers", "1", "--no-plots", *flag]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["run"]["batch_seeds"] is (not flag)
    res = [json.loads(p.read_text()) for p in sorted((tmp_path / "results").glob("*paper-cnn*.json"))]
    assert len(res) == 2 and all(("batched" in r) is (not flag) for r in res)
