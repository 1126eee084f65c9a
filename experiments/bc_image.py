"""Image BC-Transformer-GMM (agentview + eye-in-hand at 84x84) on scripted demonstrations: acceptance 3's table.

For each task: record DEMOS scripted demonstrations with both cameras at IMAGE_SIZE (unless
the directory already holds them), train ``learn/configs/bc_transformer_image.yaml`` on them,
evaluate SEEDS x EPISODES closed-loop rollouts (the policy sees the rendered cameras), and
write the table as Markdown (``experiments/results/bc_image.md`` by default). A ResNet-18 per
camera over a history of 10 is a GPU job: on two CPU cores a training step takes seconds.

    python experiments/bc_image.py --demos 50 --steps 20000
"""

from __future__ import annotations

import argparse
import sys

from common import add_arguments, run_task, write_table

CAMERAS = "agentview,eye_in_hand"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    add_arguments(parser, tasks=["pick_place_cube"], demos=50, steps=20000, lr=1e-4, out="bc_image.md")
    parser.add_argument("--image-size", type=int, default=84, help="camera size recorded and trained on")
    args = parser.parse_args(argv)
    args.set = [f"data.image_size={args.image_size}", *args.set]
    record = ["--cameras", CAMERAS, "--image-size", str(args.image_size)]
    rows = [run_task(task, "bc_transformer_image.yaml", args, record, name="bc_transformer") for task in args.tasks]
    write_table(rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
