"""Run directories (contract) and self-contained HTML reports linking PNG/MP4 artifacts."""

from dexforge.report.html import Section, write_report
from dexforge.report.rundir import RunDir

__all__ = ["RunDir", "Section", "write_report"]
