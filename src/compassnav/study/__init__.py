"""The learning study: the paper's training ablations at CPU scale, resumable, with seeds,
bootstrap intervals, offline and closed-loop evaluation, and a report
(``compassnav study run`` / ``compassnav study report``).

:mod:`.config` (the typed study config and its ``quick`` / ``full`` presets), :mod:`.plan`
(the jobs and their order), :mod:`.store` (the study directory), :mod:`.jobs` (what each
job runs), :mod:`.runner` (resume, locks, several processes, failures), :mod:`.stats`
(figures over seeds), :mod:`.tables` and :mod:`.report`. Importing this package imports
nothing heavy.
"""

from compassnav.study.config import PRESETS, StudyConfig, preset_config
from compassnav.study.plan import Job, build_plan
from compassnav.study.report import write_report
from compassnav.study.runner import StudyOutcome, run_study
from compassnav.study.store import StudyDir, StudyDirError

__all__ = ["PRESETS", "Job", "StudyConfig", "StudyDir", "StudyDirError", "StudyOutcome", "build_plan",
           "preset_config", "run_study", "write_report"]
