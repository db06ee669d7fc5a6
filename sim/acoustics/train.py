"""Train both emission models on the M300 measurements: ``python -m sim.acoustics.train``.

For each of the two seeded splits (``sim.acoustics.data``): a small Optuna search (TPE,
seeded) over the DNN structure (``joint`` MLP or ``additive`` directivity + operating-state
MLPs, see ``emission.py``), depth, width, learning rate and weight decay, scored by 5-fold
cross-validation on the training rows (folds by flight instant for the instant split);
then the best DNN is refitted on the training rows with early stopping on the validation
rows, and scored on the test rows. The Wunderli regression is fitted on train + validation
(the paper's 178 rows) and scored on the same test rows. The model the simulator ships
(``sim/assets/emission_dnn.npz``) is the row split's best architecture refitted on
train + validation for the early-stopped number of epochs.

Only this module imports torch (and optuna); run time uses numpy (``emission.py``).
Deterministic: seeds for the splits, the search and every fit; one thread.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.acoustics.bands import ASSETS_DIR
from sim.acoustics.data import EmissionData, Split, instant_split, load_emission_data, row_split
from sim.acoustics.emission import DEFAULT_DNN_FILE, DnnEmission
from sim.acoustics.metrics import all_metrics
from sim.acoustics.wunderli import fit_wunderli

SEED = 7
N_TRIALS = 16
N_FOLDS = 5
MAX_EPOCHS = 8000
PATIENCE = 300
EVAL_EVERY = 10
SLOPE = 0.01
WIDTHS = {1: [64, 128, 256, 512], 2: [32, 64, 128, 256], 3: [32, 64, 128]}
"""Hidden widths searched per depth: deeper nets get narrower layers, which bounds the cost of
the search (a few CPU minutes on one thread)."""
DIRECTIVITY_WIDTH = 32
"""Hidden width of the g(zeta) MLP of the additive structure (one layer: zeta has 7 values)."""
SPLIT_FILES = {"row": "emission_dnn_row_split.npz", "by_instant": "emission_dnn_by_instant.npz"}
WUNDERLI_FILES = {"row": "wunderli_row_split.npz", "by_instant": "wunderli_by_instant.npz"}
REPORT_FILE = "emission_training_report.json"


def _inputs(data: EmissionData) -> np.ndarray:
    """DNN inputs (n, 5): zeta [rad] and RPM1..RPM4."""
    return np.column_stack([data.zeta, data.rpm])


@dataclass
class _Fit:
    model: DnnEmission
    best_epoch: int
    best_val_mse: float


def _fit(x_tr: np.ndarray, y_tr: np.ndarray, x_va: np.ndarray | None, y_va: np.ndarray | None,
         params: dict, seed: int, epochs: int = MAX_EPOCHS) -> _Fit:
    """Full-batch Adam on the MSE of standardised targets; early stopping if a val set is given."""
    import torch

    torch.manual_seed(seed)
    x_mean, x_std = x_tr.mean(0), x_tr.std(0)
    y_mean, y_std = y_tr.mean(0), y_tr.std(0)

    def t(a: np.ndarray) -> torch.Tensor:
        return torch.tensor(a, dtype=torch.float32)

    xt, yt = t((x_tr - x_mean) / x_std), t((y_tr - y_mean) / y_std)

    def mlp(n_in: int, n_layers: int, width: int) -> torch.nn.Sequential:
        layers: list[torch.nn.Module] = []
        for _ in range(n_layers):
            layers += [torch.nn.Linear(n_in, width), torch.nn.LeakyReLU(SLOPE)]
            n_in = width
        layers.append(torch.nn.Linear(n_in, y_tr.shape[1]))
        return torch.nn.Sequential(*layers)

    additive = params.get("structure", "joint") == "additive"
    main = mlp(x_tr.shape[1] - (1 if additive else 0), params["n_layers"], params["width"])
    directivity = mlp(1, 1, DIRECTIVITY_WIDTH) if additive else None

    def net(x: torch.Tensor) -> torch.Tensor:
        if directivity is None:
            return main(x)
        return main(x[:, 1:]) + directivity(x[:, :1])

    modules = [main] if directivity is None else [main, directivity]
    parameters = [p for m in modules for p in m.parameters()]
    opt = torch.optim.Adam(parameters, lr=params["lr"], weight_decay=params["weight_decay"])
    if x_va is not None:
        xv, yv = t((x_va - x_mean) / x_std), t((y_va - y_mean) / y_std)
    best_val, best_epoch = np.inf, epochs - 1
    best_state = None
    for epoch in range(epochs):
        opt.zero_grad()
        loss = torch.mean((net(xt) - yt) ** 2)
        loss.backward()
        opt.step()
        if x_va is not None and epoch % EVAL_EVERY == 0:
            with torch.no_grad():
                val = float(torch.mean((net(xv) - yv) ** 2))
            if val < best_val:
                best_val, best_epoch = val, epoch
                best_state = [p.detach().clone() for p in parameters]
            elif epoch - best_epoch > PATIENCE:
                break
    if best_state is not None:
        with torch.no_grad():
            for p, b in zip(parameters, best_state, strict=True):
                p.copy_(b)

    def arrays(m: torch.nn.Sequential) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        linears = [layer for layer in m if isinstance(layer, torch.nn.Linear)]
        return (tuple(layer.weight.detach().double().numpy().T.copy() for layer in linears),
                tuple(layer.bias.detach().double().numpy().copy() for layer in linears))

    weights, biases = arrays(main)
    g_weights, g_biases = arrays(directivity) if directivity is not None else ((), ())
    model = DnnEmission(
        weights=weights, biases=biases,
        x_mean=x_mean, x_std=x_std, y_mean=y_mean, y_std=y_std, slope=SLOPE,
        meta={"params": params, "seed": seed, "inputs": ["zeta_rad", "rpm1", "rpm2", "rpm3", "rpm4"]},
        directivity_weights=g_weights, directivity_biases=g_biases,
    )
    return _Fit(model, best_epoch, float(best_val))


def _folds(n: int, groups: np.ndarray | None, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """K-fold index pairs over n rows; whole groups stay together when groups are given."""
    rng = np.random.default_rng(seed)
    if groups is None:
        parts = np.array_split(rng.permutation(n), N_FOLDS)
        return [(np.setdiff1d(np.arange(n), p), np.sort(p)) for p in parts]
    uniq = rng.permutation(np.unique(groups))
    out = []
    for gpart in np.array_split(uniq, N_FOLDS):
        held = np.isin(groups, gpart)
        out.append((np.flatnonzero(~held), np.flatnonzero(held)))
    return out


def _search(x: np.ndarray, y: np.ndarray, groups: np.ndarray | None, seed: int) -> tuple[dict, float]:
    """Optuna TPE over architecture, lr and weight decay; objective = mean CV validation MSE."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    folds = _folds(len(x), groups, seed)

    def objective(trial: optuna.Trial) -> float:
        n_layers = trial.suggest_int("n_layers", 1, 3)
        params = {
            "structure": trial.suggest_categorical("structure", ["joint", "additive"]),
            "n_layers": n_layers,
            "width": trial.suggest_categorical(f"width_{n_layers}", WIDTHS[n_layers]),
            "lr": trial.suggest_float("lr", 3e-4, 1e-2, log=True),
            "weight_decay": trial.suggest_float("weight_decay", 1e-7, 1e-2, log=True),
        }
        trial.set_user_attr("params", params)
        scores = [_fit(x[a], y[a], x[b], y[b], params, seed + k).best_val_mse
                  for k, (a, b) in enumerate(folds)]
        return float(np.mean(scores))

    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    # NOTE: close to the paper's architecture (two hidden layers, lr 1e-4..3e-4, Table 2) first.
    study.enqueue_trial({"structure": "joint", "n_layers": 2, "width_2": 32, "lr": 3e-4,
                         "weight_decay": 1e-7})
    # NOTE: and the additive structure with one hidden layer, so both are in the search's start.
    study.enqueue_trial({"structure": "additive", "n_layers": 1, "width_1": 64, "lr": 3e-3,
                         "weight_decay": 1e-4})
    study.optimize(objective, n_trials=N_TRIALS)
    return dict(study.best_trial.user_attrs["params"]), float(study.best_value)


def _train_split(data: EmissionData, split: Split, seed: int, out: Path) -> dict:
    """Search, refit and score both models on one split; write its assets to ``out``."""
    x, y = _inputs(data), data.lw_db
    t0 = time.perf_counter()
    groups = None if split.groups is None else data.instant[split.train]
    params, cv_mse = _search(x[split.train], y[split.train], groups, seed)
    fit = _fit(x[split.train], y[split.train], x[split.val], y[split.val], params, seed)
    te = split.test
    result = {
        "split": split.name,
        "sizes": [len(split.train), len(split.val), len(split.test)],
        "best_params": params,
        "cv_val_mse_standardised": cv_mse,
        "best_epoch": fit.best_epoch,
        "dnn_test": all_metrics(y[te], fit.model.predict(data.zeta[te], data.rpm[te])),
        "dnn_val": all_metrics(y[split.val], fit.model.predict(data.zeta[split.val], data.rpm[split.val])),
    }
    fit.model.meta.update({"split": split.name, "trained_on": "train", "best_epoch": fit.best_epoch})
    fit.model.to_npz(out / SPLIT_FILES[split.name])
    trva = np.concatenate([split.train, split.val])
    wm = fit_wunderli(data.delta_zeta[trva], data.delta_rpm[trva], data.c_proc[trva], y[trva])
    wm.to_npz(str(out / WUNDERLI_FILES[split.name]))
    result["wunderli_test"] = all_metrics(y[te], wm.predict(data.delta_zeta[te], data.delta_rpm[te],
                                                            data.c_proc[te]))
    if split.name == "row":
        # The shipped model: same architecture, train + validation rows, early-stopped epoch count.
        ship = _fit(x[trva], y[trva], None, None, params, seed, epochs=fit.best_epoch + 1)
        ship.model.meta.update({"split": "row", "trained_on": "train+val", "epochs": fit.best_epoch + 1})
        ship.model.to_npz(out / DEFAULT_DNN_FILE)
        result["shipped_dnn_test"] = all_metrics(y[te], ship.model.predict(data.zeta[te], data.rpm[te]))
    result["train_seconds"] = time.perf_counter() - t0
    return result


def main(argv: list[str] | None = None) -> int:
    """Train, print the test metrics table, write the assets and a JSON report."""
    import torch

    parser = argparse.ArgumentParser(prog="python -m sim.acoustics.train", description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--out-dir", type=Path, default=ASSETS_DIR, help="output folder (default sim/assets)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    data = load_emission_data()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    results = [_train_split(data, s, args.seed, args.out_dir) for s in (row_split(data), instant_split(data))]
    print(f"{'split':<11} {'model':<13} {'SMAPE %':>8} {'RMSE dB':>8} {'MAE dB':>7}")
    labels = (("dnn_test", "dnn"), ("shipped_dnn_test", "dnn shipped"), ("wunderli_test", "wunderli"))
    for r in results:
        for key, label in labels:
            if key in r:
                m = r[key]
                print(f"{r['split']:<11} {label:<13} {m['smape_pct']:8.2f} {m['rmse_db']:8.2f} "
                      f"{m['mae_db']:7.2f}")
        print(f"{r['split']:<11} best {r['best_params']} epoch {r['best_epoch']} "
              f"({r['train_seconds']:.0f} s)")
    report = {"seed": args.seed, "splits": results}
    (args.out_dir / REPORT_FILE).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
