"""## `octo-arm animate`: measured by ``scripts/benchmark_animate.py``, not by this benchmark, and
written by hand. When the benchmark rewrites docs/performance.md it keeps this section as it is
(the JSON does not hold its numbers)."""

from __future__ import annotations

from pathlib import Path

HEADING = "## `octo-arm animate`"


def kept_section(path: Path) -> str:
    """The animate section of the document at ``path``, from the blank line before its heading to the
    next section (or the end); '' if the document or the section is not there."""
    if not Path(path).is_file():
        return ""
    text = Path(path).read_text()
    start = text.find("\n" + HEADING)
    if start < 0:
        return ""
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start : end + 1]
