"""Benchmark of the learned conflict resolution (CR-S): inference latency and separation rate.

Measures:

* batch-1 CPU inference of each network (``torch.inference_mode()``, 1 torch thread):
  the bare forward pass and the policy's whole ``decide(case)`` (validation + forward +
  argmax), p50 / p99 over ``--reps`` calls, for the paper's 3 x 128 LSTM and the
  bidirectional variant (the given model files, else untrained networks of the same
  shape: latency does not depend on the weights);
* with ``--quality``: the separation rate of pipelines (default ``greedy``, ``lstm``,
  ``lstm-plus``) on ``--cases`` freshly generated held-out conflicts per family (seed
  ``--seed``, not a dataset seed) at each rho/delta of ``--ratios``, through
  :func:`l2f_deconflict.evaluate.evaluate` (independent verifier included).

Target (issue "Learned conflict resolution"): the paper's 3 x 128 LSTM batch-1 inference
p50 <= ~1 ms on this CPU (``notes/measured-costs.md``: 0.95 ms).

Usage::

    python benchmarks/bench_lstm.py [--model paper=PATH] [--model bilstm=PATH] \
        [--reps 300] [--quality --families paper,hard_inline --cases 200] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

import torch  # noqa: E402

from l2f_deconflict.lstm_model import CrsNet, bilstm_config, load_model, paper_config  # noqa: E402
from l2f_deconflict.scenarios import generate  # noqa: E402

TARGETS = {"paper_forward_p50_ms": 1.0}


def _stats(values_s) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    return {
        "n": int(v.size),
        "p50_ms": float(np.median(v)),
        "p99_ms": float(np.percentile(v, 99)),
        "mean_ms": float(v.mean()),
        "max_ms": float(v.max()),
    }


def _latency(name: str, net: CrsNet, cases, reps: int) -> dict:
    from l2f_deconflict.lstm_policy import LstmPolicy

    pol = LstmPolicy(net=net, threads=1)
    x = net.scale_inputs(cases.case(0).z)[None]
    with torch.inference_mode():
        for _ in range(20):  # warm-up
            net(x)
        fwd = []
        for _ in range(reps):
            t0 = time.perf_counter()
            net(x)
            fwd.append(time.perf_counter() - t0)
    dec = []
    for i in range(reps):
        c = cases.case(i % cases.n_cases)
        t0 = time.perf_counter()
        pol.decide(c)
        dec.append(time.perf_counter() - t0)
    return {"arch": name, "forward": _stats(fwd), "decide": _stats(dec)}


def main(argv=None) -> int:
    """Run the benchmark; writes JSON to ``--out`` and prints a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", action="append", default=[], metavar="ARCH=PATH")
    p.add_argument("--reps", type=int, default=300)
    p.add_argument("--quality", action="store_true")
    p.add_argument("--families", default="paper,crossing,head_on,hard_inline")
    p.add_argument("--cases", type=int, default=200)
    p.add_argument("--ratios", default="0.5,0.95,1.15")
    p.add_argument("--pipelines", default="greedy,lstm,lstm-plus")
    p.add_argument("--quality-model", default=None, help="model file of the lstm pipelines")
    p.add_argument("--seed", type=int, default=777)
    p.add_argument("--out", default="runs/bench/lstm.json")
    args = p.parse_args(argv)

    import l2f_deconflict.lstm_policy as lp

    models = dict(m.split("=", 1) for m in args.model)
    cases = generate("paper", 50, args.seed)
    out = {
        "benchmark": "lstm",
        "host": platform.node(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "targets": TARGETS,
        "latency": [],
        "quality": [],
    }
    for name, cfg in (("paper", paper_config()), ("bilstm", bilstm_config())):
        if name in models:
            net, _ = load_model(models[name])
            src = models[name]
        else:
            torch.manual_seed(0)
            net, src = CrsNet(cfg).eval(), "untrained"
        rec = _latency(name, net, cases, args.reps)
        rec["model"] = src
        out["latency"].append(rec)
    print(f"{'arch':<8} {'fwd p50 ms':>10} {'fwd p99 ms':>10} {'decide p50':>10} {'p99':>8}")
    for r in out["latency"]:
        f, d = r["forward"], r["decide"]
        print(
            f"{r['arch']:<8} {f['p50_ms']:10.3f} {f['p99_ms']:10.3f} {d['p50_ms']:10.3f} "
            f"{d['p99_ms']:8.3f}"
        )
    paper = next(r for r in out["latency"] if r["arch"] == "paper")
    out["meets_targets"] = {"paper_forward_p50_ms": paper["forward"]["p50_ms"] <= 1.0}

    if args.quality:
        from l2f_deconflict.evaluate import evaluate

        mp = args.quality_model or str(lp.resolve_model_path())
        out["quality_model"] = mp
        ratios = [float(r) for r in args.ratios.split(",")]
        print(f"\nseparation rate on {args.cases} held-out cases per family (model {mp})")
        print(f"{'family':<16} {'pipeline':<14} " + " ".join(f"{r:>7}" for r in ratios))
        for fam in args.families.split(","):
            s = generate(fam, args.cases, args.seed)
            for pipe in args.pipelines.split(","):
                opts = {"model_path": mp} if pipe.startswith("lstm") else {}
                rates = []
                for ratio in ratios:
                    run = evaluate(s, pipe, rho_over_delta=ratio, progress=False,
                                   pipeline_options=opts)  # fmt: skip
                    sm = run.summary
                    rates.append(sm.separation_rate)
                    out["quality"].append({
                        "family": fam, "pipeline": pipe, "rho_over_delta": ratio,
                        "n": sm.n_cases, "separation_rate": sm.separation_rate,
                        "verified_rate": sm.verified_rate,
                        "n_disagreements": sm.n_disagreements,
                        "time_p50_ms": 1e3 * sm.time_p50_s, "time_p99_ms": 1e3 * sm.time_p99_s,
                    })  # fmt: skip
                print(f"{fam:<16} {pipe:<14} " + " ".join(f"{r:7.3f}" for r in rates),
                      flush=True)  # fmt: skip
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
