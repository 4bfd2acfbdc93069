"""Reports: the paper's tables and figures, regenerated from the tracked MLflow runs alone.

``write_report(tracking_uri, out_dir)`` reads the runs docs/tracking.md describes, picks one
run per cell (rule: ``store``), and writes ``table1``/``table2`` as Markdown, LaTeX and CSV,
figs. 4, 6 and 7, the volume pictures, the robustness study's and the learning curve's tables and
figures (``robustness``, ``learning_curve``, where the store holds their runs) and ``index.md``.
``mvvbench report [TRACKING_URI]`` is its command.
"""

from mvvbench.report.errors import ReportError
from mvvbench.report.write import write_report

__all__ = ["ReportError", "write_report"]
