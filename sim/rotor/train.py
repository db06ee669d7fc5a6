"""Train the rotor surrogate (paper Table 1) and write `sim/assets/rotor_surrogate.npz`.

`python -m sim.rotor.train` reproduces the shipped weights: seeded data set
(`sim.rotor.dataset`), seeded Optuna TPE search, seeded torch, one thread.
This is the only module of `sim/` that imports torch.

Procedure:
    1. Features and targets (see `sim.rotor.surrogate`): x = (J / J_0, RPM / 4000),
       y = (C_T / (1 - J / J_0), C_Q) from the raw BEMT, on the 80 % training
       split, restricted to the propulsive state plus a 10 % margin in J
       (outside it the outputs are exactly 0 by rule). Both normalized to
       zero mean, unit variance.
    2. Optuna (TPE, seeded) over depth, width, activation, learning rate and
       batch size; the first trial is the paper's 3 x (16-32-16) ReLU, lr 1e-4.
       Objective: mean validation MSE of 5-fold cross-validation, each fold
       trained with Adam on MSE, learning-rate decay on plateau, early stopping.
    3. The best configuration is retrained on the whole training split (10 %
       of it held back for early stopping) and evaluated on the held-out 20 %
       with SMAPE, RMSE and MAE of T, Q, P (`sim.rotor.metrics`).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna
import torch
from torch import nn

from sim.rotor.bemt import BemtRotor
from sim.rotor.dataset import OUTPUTS, RotorDataset, make_dataset
from sim.rotor.metrics import error_report
from sim.rotor.surrogate import SURROGATE_FILE, SurrogateRotor, save_surrogate
from sim.rotor.table import RPM_MAX, V_MAX

SEED = 7
J_MARGIN = 1.1
N_FOLDS = 5
PAPER_CONFIG = {
    "n_layers": 3, "width": 32, "activation": "relu", "lr": 1e-4, "batch_size": 64, "shape": "paper",
}


@dataclass(frozen=True)
class TrainSettings:
    """Training budget.

    Attributes:
        n_trials: Optuna trials (each a 5-fold CV).
        max_epochs, patience: per training run (CV folds); the final fit gets 3 x max_epochs.
    """

    n_trials: int = 10
    max_epochs: int = 100
    patience: int = 20


def features_targets(
    ds: RotorDataset, idx: np.ndarray, j0: float, diameter: float, rho: float
) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of the samples `idx` inside the training domain (0 < J <= 1.1 J_0, RPM > 0)."""
    rpm, v = ds.rpm[idx], ds.v_inf[idx]
    n = rpm / 60.0
    on = n > 0
    rpm, v, n = rpm[on], v[on], n[on]
    jr = v / (n * diameter) / j0
    keep = (jr <= J_MARGIN) & (np.abs(1.0 - jr) > 1e-3)
    sel = idx[on][keep]
    rpm, n, jr = rpm[keep], n[keep], jr[keep]
    ct = ds.thrust_raw[sel] / (rho * n**2 * diameter**4)
    cq = ds.torque_raw[sel] / (rho * n**2 * diameter**5)
    x = np.stack([jr, rpm / RPM_MAX], axis=1)
    y = np.stack([ct / (1.0 - jr), cq], axis=1)
    return x, y


def hidden_sizes(cfg: dict) -> list[int]:
    """Hidden layer widths: the paper's (16-32-16) shape scaled to `width`, or uniform."""
    n, w = cfg["n_layers"], cfg["width"]
    if cfg.get("shape") == "paper" and n == 3:
        return [w // 2, w, w // 2]
    return [w] * n


def build_mlp(cfg: dict) -> nn.Sequential:
    """torch MLP 2 -> hidden -> 2 with the configured activation."""
    activations: dict[str, Callable[[], nn.Module]] = {
        "relu": nn.ReLU, "leaky_relu": lambda: nn.LeakyReLU(0.01), "hardtanh": nn.Hardtanh,
    }
    act = activations[cfg["activation"]]
    layers: list[nn.Module] = []
    width_in = 2
    for w in hidden_sizes(cfg):
        layers += [nn.Linear(width_in, w), act()]
        width_in = w
    layers.append(nn.Linear(width_in, 2))
    return nn.Sequential(*layers).double()


def fit(
    cfg: dict, x_tr: np.ndarray, y_tr: np.ndarray, x_va: np.ndarray, y_va: np.ndarray, max_epochs: int,
    patience: int, seed: int,
) -> tuple[nn.Sequential, float, int]:
    """Adam on MSE with plateau LR decay and early stopping; returns (best model, best val MSE, epochs)."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = build_mlp(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg["lr"])
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=max(3, patience // 3))
    xt, yt = torch.from_numpy(x_tr), torch.from_numpy(y_tr)
    xv, yv = torch.from_numpy(x_va), torch.from_numpy(y_va)
    loss_fn = nn.MSELoss()
    best, best_state, best_epoch, epoch = math.inf, copy.deepcopy(model.state_dict()), 0, 0
    bs = int(cfg["batch_size"])
    for epoch in range(1, max_epochs + 1):
        model.train()
        perm = torch.randperm(len(xt), generator=gen)
        for start in range(0, len(xt), bs):
            b = perm[start:start + bs]
            opt.zero_grad()
            loss = loss_fn(model(xt[b]), yt[b])
            loss.backward()
            opt.step()
        model.eval()
        with torch.no_grad():
            val = float(loss_fn(model(xv), yv))
        sched.step(val)
        if val < best * (1 - 1e-4):
            best, best_state, best_epoch = val, copy.deepcopy(model.state_dict()), epoch
        elif epoch - best_epoch >= patience:
            break
    model.load_state_dict(best_state)
    return model, best, epoch


def cross_validate(cfg: dict, x: np.ndarray, y: np.ndarray, settings: TrainSettings, seed: int) -> float:
    """Mean validation MSE over 5 seeded folds."""
    folds = np.array_split(np.random.default_rng(seed).permutation(len(x)), N_FOLDS)
    losses = []
    for k in range(N_FOLDS):
        va = folds[k]
        tr = np.concatenate([folds[i] for i in range(N_FOLDS) if i != k])
        _, loss, _ = fit(cfg, x[tr], y[tr], x[va], y[va], settings.max_epochs, settings.patience, seed + k)
        losses.append(loss)
    return float(np.mean(losses))


def suggest(trial: optuna.Trial) -> dict:
    """The search space: small, piecewise-linear MLPs.

    Why small: the network runs 4 times per simulated step for every candidate
    and must beat the BEMT by >= 1,900 x (issue 2), so widths stop at 16
    (the paper's 16-32-16 is trained as a reference baseline, not shipped).
    Why piecewise-linear activations: see `sim.rotor.surrogate._mlp`.
    """
    return {
        "n_layers": trial.suggest_int("n_layers", 1, 3),
        "width": trial.suggest_categorical("width", [8, 12, 16]),
        "activation": trial.suggest_categorical("activation", ["relu", "leaky_relu", "hardtanh"]),
        "lr": trial.suggest_float("lr", 3e-4, 1e-2, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [32, 64, 128]),
        "shape": trial.suggest_categorical("shape", ["paper", "uniform"]),
    }


def export(
    model: nn.Sequential, cfg: dict, stats: dict, j0: float, bemt: BemtRotor, path: Path, metadata: dict
) -> None:
    """Write the torch model as the numpy `.npz` the in-loop surrogate reads."""
    linears = [m for m in model if isinstance(m, nn.Linear)]
    save_surrogate(
        path,
        [m.weight.detach().numpy().copy() for m in linears],
        [m.bias.detach().numpy().copy() for m in linears],
        cfg["activation"], stats["x_mean"], stats["x_std"], stats["y_mean"], stats["y_std"], j0,
        bemt.geometry.rho, bemt.geometry.diameter, RPM_MAX, V_MAX, metadata,
    )


def validation_report(surrogate: SurrogateRotor, ds: RotorDataset) -> dict:
    """Errors of the surrogate against the BEMT on the held-out 20 % (all six outputs)."""
    idx = ds.val_idx
    pred = surrogate.evaluate(ds.rpm[idx], ds.v_inf[idx])
    truth = {k: ds.outputs[k][idx] for k in OUTPUTS}
    return error_report(truth, pred, keys=("T", "Q", "P")) | {
        "coefficients": error_report(truth, pred, keys=("CT", "CQ", "CP"))["smape_pct"],
        "n_validation": len(idx),
        "n_both_zero_skipped": int(np.sum((truth["T"] == 0) & (pred["T"] == 0))),
    }


def train(settings: TrainSettings, out: Path, dataset: Path | None = None, seed: int = SEED) -> dict:
    """Run the whole procedure and write the weights; returns the metrics printed by `main`."""
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    t_start = time.perf_counter()
    ds = RotorDataset.load(dataset) if dataset is not None else make_dataset()
    bemt = BemtRotor()
    g = bemt.geometry
    j0 = bemt.zero_thrust_advance_ratio()
    x_all, y_all = features_targets(ds, ds.train_idx, j0, g.diameter, g.rho)
    stats = {
        "x_mean": x_all.mean(0), "x_std": x_all.std(0), "y_mean": y_all.mean(0), "y_std": y_all.std(0),
    }
    xn = (x_all - stats["x_mean"]) / stats["x_std"]
    yn = (y_all - stats["y_mean"]) / stats["y_std"]

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    # Start from the paper's shape and training setup (Table 1) at the in-loop width budget.
    study.enqueue_trial(PAPER_CONFIG | {"width": 16, "lr": 1e-3})

    def objective(trial: optuna.Trial) -> float:
        cfg = suggest(trial)
        t0 = time.perf_counter()
        loss = cross_validate(cfg, xn, yn, settings, seed)
        print(f"  trial {trial.number:2d}: cv_mse={loss:.3e} ({time.perf_counter() - t0:5.1f} s) {cfg}",
              flush=True)
        return loss

    t0 = time.perf_counter()
    paper_cv = cross_validate(PAPER_CONFIG, xn, yn, settings, seed)
    print(f"  paper Table 1 baseline 16-32-16 ReLU lr 1e-4: cv_mse={paper_cv:.3e} "
          f"({time.perf_counter() - t0:5.1f} s)", flush=True)
    study.optimize(objective, n_trials=settings.n_trials)
    best_cfg = dict(study.best_trial.params)

    # Final fit on the whole training split; 10 % of it (seeded) decides early stopping.
    perm = np.random.default_rng(seed + 100).permutation(len(xn))
    n_es = len(xn) // 10
    model, es_mse, epochs = fit(best_cfg, xn[perm[n_es:]], yn[perm[n_es:]], xn[perm[:n_es]], yn[perm[:n_es]],
                                3 * settings.max_epochs, 2 * settings.patience, seed + 1000)
    metadata = {
        "config": best_cfg, "hidden": hidden_sizes(best_cfg), "cv_mse": study.best_value,
        "paper_cv_mse": paper_cv, "final_early_stop_mse": es_mse, "final_epochs": epochs,
        "n_trials": settings.n_trials, "n_train_in_domain": len(xn), "seed": seed, "dataset_seed": ds.seed,
        "n_samples": len(ds.rpm), "j0": j0,
    }
    export(model, best_cfg, stats, j0, bemt, out, metadata)
    report = validation_report(SurrogateRotor(out), ds)
    metadata |= {"validation": report, "train_wall_time_s": time.perf_counter() - t_start}
    export(model, best_cfg, stats, j0, bemt, out, metadata)
    return metadata


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: train and write the weights; prints the search and the held-out metrics."""
    parser = argparse.ArgumentParser(prog="python -m sim.rotor.train", description="Train the surrogate.")
    parser.add_argument("--quick", action="store_true", help="3 trials, short epochs (a smoke run)")
    parser.add_argument("--trials", type=int, default=None, help="override the number of Optuna trials")
    parser.add_argument("--out", type=Path, default=SURROGATE_FILE, help="weights file to write")
    parser.add_argument("--dataset", type=Path, default=None, help="data set .npz (default: regenerate)")
    args = parser.parse_args(argv)
    settings = TrainSettings(n_trials=3, max_epochs=40, patience=10) if args.quick else TrainSettings()
    if args.trials is not None:
        if args.trials < 1:
            print("sim.rotor.train: error: --trials: must be >= 1", file=sys.stderr)
            return 2
        settings = TrainSettings(args.trials, settings.max_epochs, settings.patience)
    meta = train(settings, args.out, args.dataset)
    val = meta["validation"]
    print(f"best config: {meta['config']} hidden={meta['hidden']} cv_mse={meta['cv_mse']:.3e} "
          f"(paper config cv_mse={meta['paper_cv_mse']:.3e})")
    print("held-out 20 %: SMAPE [%] " + json.dumps({k: round(v, 4) for k, v in val["smape_pct"].items()}))
    print("               RMSE      " + json.dumps({k: float(f"{v:.4g}") for k, v in val["rmse"].items()}))
    print("               MAE       " + json.dumps({k: float(f"{v:.4g}") for k, v in val["mae"].items()}))
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes) in {meta['train_wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
