"""Low-dimensional BC-RNN-GMM on scripted demonstrations: the success-rate table of issue 6's acceptance 1-2.

For each task: record DEMOS scripted demonstrations through the recorder (unless the
directory already holds them), train ``learn/configs/bc_rnn_lowdim.yaml`` (or ``--recipe``) on
them, evaluate SEEDS x EPISODES closed-loop rollouts, and write the table as Markdown
(``experiments/results/bc_lowdim.md`` by default).

    python experiments/bc_lowdim.py --tasks pick_place_cube stack_blocks --perturb 0.003,0.01,0.5
    python experiments/bc_lowdim.py --recipe bc_rnn_lowdim_robomimic.yaml --steps 10000 --perturb 0.003,0.01,0.5
    python experiments/bc_lowdim.py --tasks kitchen --demos 100            # the flat baseline for BUDS
"""

from __future__ import annotations

import argparse
import sys

from common import add_arguments, run_task, write_table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    add_arguments(parser, tasks=["pick_place_cube", "stack_blocks"], demos=50, steps=6000, lr=1e-3, out="bc_lowdim.md")
    parser.add_argument("--recipe", default="bc_rnn_lowdim.yaml", help="a config of learn/configs/")
    args = parser.parse_args(argv)
    name = "bc_rnn" if args.recipe == "bc_rnn_lowdim.yaml" else args.recipe.removesuffix(".yaml")
    write_table([run_task(task, args.recipe, args, name=name) for task in args.tasks], args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
