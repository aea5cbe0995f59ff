"""The hand-written sections of docs/performance.md: measurements this benchmark does not make
(``octo-arm animate``, by ``scripts/benchmark_animate.py``; the before/after rounds of the startup
work, interleaved old and new code), whose numbers the JSON does not hold. When the benchmark
rewrites the document it keeps them as they are, after the generated sections."""

from __future__ import annotations

from pathlib import Path

HEADINGS = ("## `octo-arm animate`", "## Startup, cold first run and sweeps")
"""The start of each kept section's heading (the rest of the line, e.g. a date, may change)."""


def kept_section(path: Path) -> str:
    """Every kept section of the document at ``path``, each from the blank line before its heading
    to the next section (or the end), in the document's order; '' if the document or none is there."""
    if not Path(path).is_file():
        return ""
    text = Path(path).read_text()
    found = []
    for heading in HEADINGS:
        start = text.find("\n" + heading)
        if start < 0:
            continue
        end = text.find("\n## ", start + 1)
        found.append((start, text[start:] if end < 0 else text[start:end] + "\n"))
    # each cut section ends with the newline before the next heading; between two kept ones it is that heading's own
    sections = [section for _, section in sorted(found)]
    return "".join(s[:-1] if s.endswith("\n") and i + 1 < len(sections) else s for i, s in enumerate(sections))
