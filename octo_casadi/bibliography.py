"""What to cite: BibTeX for the model, the tools and the methods a run used (:func:`citations`,
``octo-arm cite``), in the spirit of PyBaMM's ``print_citations``. The module is not named
``citations`` so that the package can offer ``octo_casadi.citations`` as this function.

Always: the two papers of the model (Yekutieli et al. 2005, parts I and II) and CasADi. Then, by
what was used: SUNDIALS' IDAS or CVODES (the integrator named in each run's metadata; IDAS, the
default, when no run is given), IPOPT for the minimal-amplitude problems (``octo-arm optimize``,
``amplitude-curve``), and Savitzky and Golay for the bend point's tangential velocity (any analysis).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .trajectory import Trajectory

__all__ = ["BIBTEX", "citation_keys", "citations"]

BIBTEX: dict[str, str] = {
    "Yekutieli2005a": """@article{Yekutieli2005a,
  author  = {Yekutieli, Yoram and Sagiv-Zohar, Roni and Aharonov, Ranit and Engel, Yaakov and
             Hochner, Binyamin and Flash, Tamar},
  title   = {Dynamic Model of the Octopus Arm. {I}. Biomechanics of the Octopus Reaching Movement},
  journal = {Journal of Neurophysiology},
  volume  = {94},
  number  = {2},
  pages   = {1443--1458},
  year    = {2005},
  doi     = {10.1152/jn.00684.2004}
}""",
    "Yekutieli2005b": """@article{Yekutieli2005b,
  author  = {Yekutieli, Yoram and Sagiv-Zohar, Roni and Hochner, Binyamin and Flash, Tamar},
  title   = {Dynamic Model of the Octopus Arm. {II}. Control of Reaching Movements},
  journal = {Journal of Neurophysiology},
  volume  = {94},
  number  = {2},
  pages   = {1459--1468},
  year    = {2005},
  doi     = {10.1152/jn.00685.2004}
}""",
    "Andersson2019": """@article{Andersson2019,
  author  = {Andersson, Joel A. E. and Gillis, Joris and Horn, Greg and Rawlings, James B. and Diehl, Moritz},
  title   = {{CasADi}: a software framework for nonlinear optimization and optimal control},
  journal = {Mathematical Programming Computation},
  volume  = {11},
  number  = {1},
  pages   = {1--36},
  year    = {2019},
  doi     = {10.1007/s12532-018-0139-4}
}""",
    "Hindmarsh2005": """@article{Hindmarsh2005,
  author  = {Hindmarsh, Alan C. and Brown, Peter N. and Grant, Keith E. and Lee, Steven L. and
             Serban, Radu and Shumaker, Dan E. and Woodward, Carol S.},
  title   = {{SUNDIALS}: Suite of nonlinear and differential/algebraic equation solvers},
  journal = {ACM Transactions on Mathematical Software},
  volume  = {31},
  number  = {3},
  pages   = {363--396},
  year    = {2005},
  doi     = {10.1145/1089014.1089020}
}""",
    "Gardner2022": """@article{Gardner2022,
  author  = {Gardner, David J. and Reynolds, Daniel R. and Woodward, Carol S. and Balos, Cody J.},
  title   = {Enabling new flexibility in the {SUNDIALS} suite of nonlinear and differential/algebraic equation solvers},
  journal = {ACM Transactions on Mathematical Software},
  volume  = {48},
  number  = {3},
  pages   = {1--24},
  year    = {2022},
  doi     = {10.1145/3539801}
}""",
    "Waechter2006": """@article{Waechter2006,
  author  = {W{\\"a}chter, Andreas and Biegler, Lorenz T.},
  title   = {On the implementation of an interior-point filter line-search algorithm for
             large-scale nonlinear programming},
  journal = {Mathematical Programming},
  volume  = {106},
  number  = {1},
  pages   = {25--57},
  year    = {2006},
  doi     = {10.1007/s10107-004-0559-y}
}""",
    "Savitzky1964": """@article{Savitzky1964,
  author  = {Savitzky, Abraham and Golay, Marcel J. E.},
  title   = {Smoothing and Differentiation of Data by Simplified Least Squares Procedures},
  journal = {Analytical Chemistry},
  volume  = {36},
  number  = {8},
  pages   = {1627--1639},
  year    = {1964},
  doi     = {10.1021/ac60214a047}
}""",
}
"""BibTeX of every work octo_casadi may ask you to cite, by key."""

WHY = {
    "Yekutieli2005a": "the model (Y05 part I)",
    "Yekutieli2005b": "the model's control, the travelling wave (Y05 part II)",
    "Andersson2019": "CasADi: the symbolic model, its derivatives and integrators",
    "Hindmarsh2005": "SUNDIALS ({solvers}): the time integration",
    "Gardner2022": "SUNDIALS ({solvers}): the current suite",
    "Waechter2006": "IPOPT: the minimal-amplitude problems",
    "Savitzky1964": "Savitzky-Golay: the bend point's tangential velocity",
}


def _integrators(runs: Iterable[Trajectory]) -> list[str]:
    found = []
    for run in runs:
        solver = run.metadata.get("solver", {})
        name = str(solver.get("solver", "idas")).upper() if isinstance(solver, dict) else "IDAS"
        if name not in found:
            found.append(name)
    return found


def citation_keys(
    runs: Iterable[Trajectory] = (), *, optimize: bool = False, analysis: bool = False
) -> list[tuple[str, str]]:
    """The (key, why) pairs to cite for ``runs`` (their integrators), IPOPT if ``optimize``, the
    Savitzky-Golay filter if ``analysis``. Without runs the default integrator, IDAS, is named."""
    solvers = _integrators(runs) or ["IDAS"]
    keys = ["Yekutieli2005a", "Yekutieli2005b", "Andersson2019", "Hindmarsh2005", "Gardner2022"]
    if optimize:
        keys.append("Waechter2006")
    if analysis:
        keys.append("Savitzky1964")
    return [(k, WHY[k].format(solvers=", ".join(solvers))) for k in keys]


def citations(runs: Iterable[Trajectory] = (), *, optimize: bool = False, analysis: bool = False) -> str:
    """BibTeX for what a piece of work used (see :func:`citation_keys`), each entry after a comment
    line saying why; print it, or write it to a .bib file."""
    return "\n\n".join(
        f"% {why}\n{BIBTEX[key]}" for key, why in citation_keys(runs, optimize=optimize, analysis=analysis)
    )
