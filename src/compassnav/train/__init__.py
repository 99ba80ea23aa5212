"""Training: SFT then RFT (GRPO with the gap-aware reward) on TRL + PEFT, and configs for
EasyR1 / LLaMA-Factory at scale (paper §4.3 and Appendix "Training Configurations").

One concept per module: :mod:`.config` (typed configs, no torch), :mod:`.tiny` (an offline
tiny Qwen2.5-VL), :mod:`.models` (LoRA targets, merge; loading and generation are
:mod:`compassnav.models`), :mod:`.datasets`
(Compass-Data as trainer rows), :mod:`.sft`, :mod:`.rft`, :mod:`.metrics`
(``metrics.jsonl``), :mod:`.runs` (run directories, resume), :mod:`.evaluate` (offline
decision evaluation), :mod:`.heldout` (what a checkpoint trained on; held-out by scene),
:mod:`.export` (cluster configs), :mod:`.plot`, :mod:`.toy`,
:mod:`.demo`, :mod:`.presets` (model sizes: ``tiny``, ``small``), :mod:`.control` and
:mod:`.control_run` (the control task only the image answers), :mod:`.probes` (what an
answer depends on). Importing this package imports nothing heavy; the modules that need torch
import it themselves.
"""
