"""Which randomised parameter makes a stage-1 policy fall: one checkpoint evaluated with each parameter of the
run's randomisation table alone at its full range, the others at their nominal values.

    python bench/stage1_randomisation.py RUN [--checkpoint model_399.pt] [--task sit] [--trials 20] [--seed 3000]

Rows: the whole table, none (the nominal robot with a fixed 15 ms delay), then one row per parameter (link masses,
the CoM offset, friction, motor strength, Kp, Kd, action delay). Each row is ``wmtrain eval``'s protocol on the
task's three conditions (falls judged by the robot) for a copy of the run whose ``run.json`` carries that table;
it prints success and mean steps survived per condition.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

NOMINAL = {"link_mass_scale": [1.0, 1.0], "com_offset_m": [0.0, 0.0], "friction": [1.0, 1.0],
           "motor_strength_scale": [1.0, 1.0], "kp_scale": [1.0, 1.0], "kd_scale": [1.0, 1.0],
           "action_delay_ms": [15.0, 15.0]}


def tables(full: dict) -> list[tuple[str, dict]]:
    """(row name, randomisation table) for the whole table, none, and each parameter alone."""
    rows = [("the whole table", full), ("none (nominal, 15 ms delay)", {**full, **NOMINAL})]
    return rows + [(f"only {k}", {**full, **NOMINAL, k: full[k]}) for k in NOMINAL]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--checkpoint", default=None, help="checkpoint file name in RUN (default: the last)")
    p.add_argument("--task", default="sit")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seed", type=int, default=3000)
    a = p.parse_args(argv)
    from wmtrain.evaluate.protocol import ProtocolConfig, evaluate_run
    from wmtrain.ppo import checkpoints

    saved = json.loads((a.run / "run.json").read_text())
    ck = a.run / a.checkpoint if a.checkpoint else checkpoints(a.run)[-1]
    print(f"{ck.name} of {a.run.name}: {a.trials} trials per condition, seeds from {a.seed}")
    print(f"{'randomised in evaluation':<32} {'success per condition':<24} mean steps survived")
    for name, table in tables(dict(saved["env"]["randomization"])):
        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            copy = json.loads(json.dumps(saved))
            copy["env"]["randomization"] = table
            (d / "run.json").write_text(json.dumps(copy))
            os.symlink(ck.resolve(), d / ck.name)
            recs = evaluate_run(d, a.task, ProtocolConfig(trials=a.trials, num_envs=a.trials, seed=a.seed,
                                                          record_trials=0), experiment="probe")
        succ = [np.mean([r.success for r in recs if r.condition_index == i]) for i in range(3)]
        surv = [np.mean([r.steps for r in recs if r.condition_index == i]) for i in range(3)]
        print(f"{name:<32} {' / '.join(f'{x:.2f}' for x in succ):<24} {' / '.join(f'{x:.0f}' for x in surv)}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
