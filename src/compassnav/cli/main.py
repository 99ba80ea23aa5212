"""The ``compassnav`` command. Each group lives in its own module and imports its layer
lazily, so ``compassnav --help`` stays fast and needs no optional dependency."""

from __future__ import annotations

import typer

from compassnav.cli import data as data_cli
from compassnav.cli import decide as decide_cli
from compassnav.cli import demo as demo_cli
from compassnav.cli import eval as eval_cli
from compassnav.cli import relay as relay_cli
from compassnav.cli import reward as reward_cli
from compassnav.cli import serve as serve_cli
from compassnav.cli import sim as sim_cli
from compassnav.cli import study as study_cli
from compassnav.cli import train as train_cli

app = typer.Typer(
    name="compassnav",
    help="CompassNav: Compass-Data generation, gap-aware RFT, ObjectNav/IIN evaluation.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(sim_cli.app, name="sim", help="The embedded simulator: previews and episode sets.")
app.add_typer(reward_cli.app, name="reward", help="The gap-aware hybrid reward: scoring and analysis.")
app.add_typer(data_cli.app, name="data", help="Compass-Data: generate, distill, export, stats.")
app.add_typer(train_cli.app, name="train", help="Training: tiny model, SFT, RFT (GRPO), evaluation, configs.")
app.add_typer(eval_cli.app, name="eval", help="Evaluation: policies over episodes (SR/SPL), offline decisions, the report.")
app.add_typer(study_cli.app, name="study", help="The learning study: the paper's training ablations at CPU scale.")
app.command("decide", help="Run the oracle-greedy agent and dump each decision.")(decide_cli.decide)
app.command("serve", help="The navigation server: a robot's frames in, the paper's decisions out.")(serve_cli.serve)
app.command("demo", help="The main job on the embedded default, end to end.")(demo_cli.demo)
app.command("relay", help="Drive a robot (ROS 2 or HTTP) with the navigation server's decisions.")(relay_cli.relay)
app.command("sim-robot", help="A simulated robot on the embedded simulator, for the relay.")(relay_cli.sim_robot)

if __name__ == "__main__":
    app()
