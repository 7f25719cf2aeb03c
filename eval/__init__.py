"""``epizoo-bench``: benchmark sweeps of epizoo policies, resumable, with reports.

    epizoo-bench list
    epizoo-bench run eval/studies/multi_task.yaml --workers 2
    epizoo-bench report results/multi_task

A *study* (YAML, see :mod:`eval.study`) names a scenario preset, the grid to
sweep, the policies and the seeds; :mod:`eval.runner` runs its episodes in
worker processes (or on Ray) and appends one JSONL row per finished episode;
:mod:`eval.report` turns result directories into ``report.md`` with tables and
box plots.
"""
