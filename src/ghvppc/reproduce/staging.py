"""All-or-nothing output folders (see :mod:`ghvppc.results.staging`, re-exported here)."""

from __future__ import annotations

from ghvppc.results.staging import (
    OutputError,
    check_output_dir,
    remove_stale_stages,
    staged_output,
    written_files,
)

__all__ = ["OutputError", "check_output_dir", "remove_stale_stages", "staged_output",
           "written_files"]  # fmt: skip
