r"""Command line of CR-S training (``./l2f train``).

    python -m l2f_deconflict.train_cli --data runs/dataset/paper --arch paper \
        --out runs/models/paper --max-minutes 15

Trains on the dataset's training split (a part held out for validation), then scores the
kept model's per-step accuracy on the dataset's test split (if it has one) and writes
``OUT/model.pt``, ``OUT/train_log.json``, ``OUT/learning_curves.png`` and
``OUT/summary.json``. Exit status 0 on success, 2 on bad usage or a bad dataset.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``./l2f train``."""
    p = argparse.ArgumentParser(
        prog="l2f train", description="Train the learned conflict resolution on MILP labels."
    )
    p.add_argument(
        "--data",
        required=True,
        help="dataset folder (./l2f dataset --out), or a comma-separated list of folders "
        "whose training splits are joined (the test split is the first folder's)",
    )
    p.add_argument("--arch", default="paper", choices=("paper", "bilstm"), help="network")
    p.add_argument("--out", required=True, help="output folder of the model")
    p.add_argument("--hidden", type=int, default=128, help="LSTM units per layer (128)")
    p.add_argument("--layers", type=int, default=3, help="stacked LSTM layers (3)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (1e-3)")
    p.add_argument("--batch-size", type=int, default=256, help="sequences per step (256)")
    p.add_argument("--epochs", type=int, default=2000, help="epoch limit (2000)")
    p.add_argument("--max-minutes", type=float, default=15.0, help="time budget (15)")
    p.add_argument("--patience", type=int, default=25, help="early stopping (25 epochs)")
    p.add_argument("--val-fraction", type=float, default=0.1, help="held out (0.1)")
    p.add_argument("--sep-cases", type=int, default=200, help="Algorithm 1 checks (200)")
    p.add_argument("--sep-every", type=int, default=1, help="check every N epochs (1)")
    p.add_argument(
        "--threads", type=int, default=1, help="torch threads (1: fastest on a shared 2-core host)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed (0)")
    p.add_argument(
        "--augment",
        action="store_true",
        help="random symmetry augmentation (axis sign flips, x <-> y) of every batch",
    )
    p.add_argument(
        "--binding-weight",
        type=float,
        default=1.0,
        help="loss weight of binding steps (1: the paper's equal weights)",
    )
    p.add_argument(
        "--sep-rho",
        type=float,
        default=None,
        help="tube radius [m] of the per-epoch separation check (default: the labelled one)",
    )
    p.add_argument(
        "--flip-weight",
        type=float,
        default=0.0,
        help="penalty on opposite-face switches between steps (0: the paper's loss)",
    )
    p.add_argument("--init", default=None, help="start from this model file (fine-tuning)")
    p.add_argument("--limit", type=int, default=None, help="first M training samples only")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument(
        "--allow-partial", action="store_true", help="use the shards present (build stopped)"
    )
    p.add_argument("--quiet", action="store_true", help="no per-epoch lines")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    import torch

    from l2f_deconflict.dataset import concat_sets, load_split, read_manifest
    from l2f_deconflict.lstm_model import load_model
    from l2f_deconflict.training import TrainConfig, evaluate_labels, json_safe, train

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        folders = [f for f in args.data.split(",") if f]
        if not folders:
            raise ValueError(f"--data names no folder: {args.data!r}")
        dcfgs = [read_manifest(f) for f in folders]
        data = concat_sets(
            load_split(f, "train", allow_partial=args.allow_partial) for f in folders
        )
        if args.limit is not None:
            data = data.subset(slice(0, args.limit))
        config = TrainConfig(
            arch=args.arch, hidden=args.hidden, layers=args.layers, lr=args.lr,
            batch_size=args.batch_size, max_epochs=args.epochs,
            max_time_s=60.0 * args.max_minutes, patience=args.patience,
            val_fraction=args.val_fraction, sep_cases=args.sep_cases,
            sep_every=args.sep_every, threads=args.threads, seed=args.seed,
            augment=args.augment, binding_weight=args.binding_weight,
            sep_rho=args.sep_rho, flip_weight=args.flip_weight, init_model=args.init,
        )  # fmt: skip
    except ValueError as exc:
        print(f"l2f train: error: {exc}", file=sys.stderr)
        return 2
    meta = {"dataset": folders[0] if len(folders) == 1 else folders,
            "dataset_config": dcfgs[0].to_dict() if len(folders) == 1 else
            [c.to_dict() for c in dcfgs],
            "n_train_samples": data.n_samples, "partial": bool(args.allow_partial)}  # fmt: skip
    try:
        res = train(data, config, args.out, meta=meta, resume=args.resume, progress=not args.quiet)
    except ValueError as exc:
        print(f"l2f train: error: {exc}", file=sys.stderr)
        return 2
    summary = {
        "model": str(res.model_path),
        "best_epoch": res.best_epoch,
        "validation": res.best.__dict__,
        "greedy_val_sep_rate": res.greedy_sep_rate,
        "epochs_run": res.epochs_run,
        "wall_s": res.wall_s,
        "stop_reason": res.stop_reason,
    }
    try:
        test = load_split(folders[0], "test", allow_partial=args.allow_partial)
    except ValueError:
        test = None
    if test is not None:
        net, _ = load_model(res.model_path)
        s = float(net.config.input_scale)
        x = torch.as_tensor((test.z / s).astype("float32"))
        y = torch.as_tensor(test.labels)
        b = torch.as_tensor(test.binding)
        loss, acc, acc_b = evaluate_labels(net, x, y, b)
        summary["test"] = {"n": test.n_samples, "loss": loss, "acc": acc, "acc_binding": acc_b}
    Path(args.out, "summary.json").write_text(json.dumps(json_safe(summary), indent=2))
    print(json.dumps(json_safe(summary), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
