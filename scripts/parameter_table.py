"""Print the Markdown table of every model parameter, its default, unit and source.

The parameter table of docs/parameters.md is this script's output (a test checks it is current):

    python scripts/parameter_table.py > /tmp/table.md
"""

from __future__ import annotations

import argparse

from octo_casadi.parameters import (
    AmplitudeOptions,
    ArmParameters,
    SolverOptions,
    WaveParameters,
    describe_parameters,
)


def markdown_table() -> str:
    """All parameters of the arm, the command, the solver and the optimal-control problem as one Markdown table."""
    rows = ["| parameter | default | unit | source |", "| --- | --- | --- | --- |"]
    groups = [
        ("", ArmParameters()),
        ("activation.", WaveParameters()),
        ("solver.", SolverOptions()),
        ("optimize.", AmplitudeOptions()),
    ]
    for prefix, obj in groups:
        for row in describe_parameters(obj, prefix):
            value = row["value"]
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            source = str(row["source"]).replace("|", "/")
            rows.append(f"| `{row['name']}` | {text} | {row['unit']} | {source} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    print(markdown_table(), end="")
