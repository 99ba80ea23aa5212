"""Navigation evaluation (docs/architecture.md, "Layers": ``eval/``): episodes run on the shared runner
with a policy and a Stop Agent, SR / SPL and the evaluation measures, offline decision
evaluation over Compass-Data, results tables, trajectory maps, videos and the HTML report.

Entry points: :func:`compassnav.eval.run.run_eval`, :func:`compassnav.eval.decisions.evaluate_decisions`,
:func:`compassnav.eval.report.write_report`, :func:`compassnav.eval.demo.run_eval_demo`.
"""
