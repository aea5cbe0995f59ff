"""What is not the arm: the activation command (:class:`WaveParameters`), how the model is
integrated (:class:`SolverOptions`) and how the optimal-control problems are posed
(:class:`AmplitudeOptions`, whose one home this is)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from ..constants import DEFAULT_STRAIGHTNESS_THRESHOLD
from .fields import ParameterError, Validated, param

__all__ = ["MAX_OUTPUT_TIMES", "AmplitudeOptions", "SolverOptions", "WaveParameters"]


@dataclass(frozen=True)
class WaveParameters(Validated):
    """The travelling activation command, Y05 Eqs. 12-13 and footnote 7.

    a(t, i) = ac_a / 2 (1 + tanh(beta (xi(t) - i + i0))) for segment i = 1..n (1 proximal),
    where xi(t) is the front's position in segments: t / tau with tau = ac_t / n for the
    constant-velocity front, n * (10 u^3 - 15 u^4 + 6 u^5), u = min(t / ac_t, 1), for the
    bell-shaped (minimum-jerk) front.
    """

    error_name: ClassVar[str] = "TravellingWave"  # what users construct (oc.TravellingWave(ac_a=...)): one name

    ac_a: float = param(0.625, "-", "Y05 Fig. 8C: ac_a = 0.625", low=0.0, high=1.0)
    ac_t: float = param(1.0, "s", "Y05 Fig. 7: 1.0 s travelling time", low=0.0, low_open=True)
    profile: Literal["constant", "bell"] = param(
        "constant", "-", "Y05 Fig. 5C: constant or bell-shaped front velocity", choices=("constant", "bell")
    )
    beta: float = param(
        1.0,
        "1/segment",
        "our choice (Y05 gives no value): the front rises from 12% to 88% over 2 segments",
        low=0.0,
        low_open=True,
    )
    i0: float = param(1.0, "segments", "Y05 Eq. 12: i0 = 1", low=-1000.0, high=1000.0)
    termination_position: float | None = param(
        None,
        "arm length",
        "Y05 Fig. 8F: where a terminated wave's amplitude reaches zero; None: no termination",
        low=0.0,
        high=1.0,
        optional=True,
    )
    termination_length: float = param(
        0.4,
        "arm length",
        "Y05 Fig. 8F: amplitude falls to zero over about 0.4 of the arm",
        low=0.0,
        high=1.0,
        low_open=True,
    )


@dataclass(frozen=True)
class SolverOptions(Validated):
    """How the model is integrated."""

    solver: Literal["idas", "cvodes"] = param(
        "idas",
        "-",
        "IDAS integrates the index-1 DAE with the pressures as algebraic states; CVODES the "
        "ODE with the pressures eliminated",
        choices=("idas", "cvodes"),
    )
    duration: float = param(1.5, "s", "our choice: the standard reach is over by 1.5 s", low=0.0, low_open=True)
    output_step: float = param(
        0.01,
        "s",
        "our choice: 100 frames per second. The frames are equally spaced (the bend's velocity "
        "filter needs that) and end at duration: a step that does not divide the duration is "
        "shortened to duration / ceil(duration / output_step), and the simulate summary says so",
        low=0.0,
        low_open=True,
    )
    rtol: float = param(1.0e-6, "-", "our choice", low=1.0e-14, high=1.0e-1)
    atol: float = param(1.0e-8, "m", "our choice: absolute tolerance on positions (10 nm)", low=1.0e-16, high=1.0e-1)
    velocity_time_scale: float = param(
        0.1,
        "s",
        "our choice: the absolute tolerance on velocities is atol / this (1e-7 m/s by default; "
        "arm speeds are 0.1-1 m/s). Using atol itself (1e-8 m/s, a time scale of 1 s) costs a "
        "third more steps for the same accuracy in position (docs/performance.md)",
        low=1.0e-6,
        high=10.0,
    )
    restart_every: float = param(
        0.0,
        "s",
        "our choice: 0 integrates the whole run in one piece (the fastest). A positive value integrates "
        "it in pieces of about this much simulated time, each a fresh start of the integrator, so that "
        "a run can show its progress and a Ctrl-C keeps the finished pieces. Each restart costs some "
        "100-300 right-hand-side evaluations (standard reach: 4% more in 3 pieces of 0.5 s, 8% in 6 of "
        "0.25 s) and changes the step sequence, so results agree with one piece's to the integration "
        "error. The octo-arm command line's default is 0.5 s",
        low=0.0,
    )
    max_num_steps: int = param(100000, "-", "our choice", low=1, integer=True)
    max_order: int = param(5, "-", "BDF order limit of SUNDIALS", low=1, high=5, integer=True)
    linear_solver: Literal["auto", "csparse", "qr", "lapacklu"] = param(
        "auto",
        "-",
        "our choice: 'auto' takes CasADi's sparse LU (csparse) with the nested-dissection state_order "
        "at every resolution (at 80 segments 0.82 of the sparse QR's instructions per step), and, in the "
        "model's state order, the sparse QR (qr) from 60 segments on, where the LU's factors fill in "
        "(docs/performance.md). 'lapacklu' is the dense LU",
        choices=("auto", "csparse", "qr", "lapacklu"),
    )
    state_order: Literal["nested_dissection", "model"] = param(
        "nested_dissection",
        "-",
        "our choice: the order in which the integrator sees the state (octo_casadi.integration.ordering). The "
        "sparse LU factors in the order given; nested dissection of the mass pairs (each half of the "
        "arm before the pair between them) leaves 15% fewer nonzeros in its factors at 20 segments and "
        "47% fewer at 80, and an IDAS step executes 10%, 23% and 40% fewer instructions at 20, 40 and 80 "
        "segments (docs/performance.md). 'model': base to tip, as x = (q, v) is stored. Only the "
        "roundoff differs, and with it the step sequence: results agree to the integration error",
        choices=("nested_dissection", "model"),
    )
    backend: Literal["vm", "compiled", "auto"] = param(
        "vm",
        "-",
        "'vm': CasADi's SX virtual machine, no compiler needed; 'compiled': the equations and "
        "their Jacobian as C, compiled once per model and cached on disk (about 3 times faster "
        "runs, seconds to minutes to compile a new model); 'auto': the compiled model if it is "
        "cached, else the virtual machine while the model compiles in the background for later "
        "runs (the default of octo-arm simulate). Our choice: 'vm' by default in "
        "the API, so that a library call never starts a compiler or another process",
        choices=("vm", "compiled", "auto"),
    )

    def _check_relations(self) -> None:
        if self.output_step > self.duration:
            raise ParameterError(
                f"SolverOptions.duration = {self.duration:g} s is out of range for output_step = "
                f"{self.output_step:g} s: use a duration >= output_step, or a smaller output_step"
            )
        frames = self.duration / self.output_step
        if frames > MAX_OUTPUT_TIMES:
            raise ParameterError(
                f"SolverOptions.output_step = {self.output_step:g} s is out of range for duration = "
                f"{self.duration:g} s: it asks for {frames:.3g} output times, more than the {MAX_OUTPUT_TIMES:,} "
                "a run keeps (some 100 bytes each per segment): use a larger output_step or a shorter duration"
            )


MAX_OUTPUT_TIMES = 1_000_000
"""The most output times a run keeps (our choice: 100 s at 0.1 ms; at 20 segments some 2 GB of
trajectory; checked before anything is built, where arrays that cannot be allocated would fail
after minutes)."""


@dataclass(frozen=True)
class AmplitudeOptions(Validated):
    """How the optimal-control problems (minimal amplitude, free form) are posed, solved and verified."""

    threshold: float = param(
        DEFAULT_STRAIGHTNESS_THRESHOLD,
        "-",
        "our choice, as the reach metrics' default: straightness (base-to-tip over centre-line length) >= 0.95",
        low=0.0,
        high=1.0,
        low_open=True,
        high_open=True,
    )
    ac_t_ratio: float = param(
        1.0,
        "-",
        "our choice: without a given ac_t, ac_t = ratio * T*, i.e. the wave's front reaches the tip at the "
        "target time (the kinematic plan); the arm then straightens by T* only if the amplitude suffices",
        low=0.0,
        low_open=True,
        high=10.0,
    )
    ac_a_min: float = param(0.0, "-", "Y05 Eq. 12: activations lie in [0, 1]", low=0.0, high=1.0)
    ac_a_max: float = param(1.0, "-", "Y05 Eq. 12: activations lie in [0, 1]", low=0.0, high=1.0, low_open=True)
    ac_t_min: float = param(
        0.2, "s", "our choice: bounds of ac_t when it is a decision variable", low=0.0, low_open=True
    )
    ac_t_max: float = param(
        3.0, "s", "our choice: bounds of ac_t when it is a decision variable", low=0.0, low_open=True
    )
    constraint_margin: float = param(
        1.0e-5,
        "-",
        "our choice: IPOPT asks for S >= threshold + margin, above the integration error of S (~1e-6 at "
        "rtol 1e-6), so that the plain simulation at a* is extended",
        low=0.0,
        high=0.01,
    )
    tol: float = param(1.0e-6, "-", "our choice: IPOPT's convergence tolerance", low=1e-12, high=1e-1)
    max_iter: int = param(60, "-", "our choice: IPOPT iteration limit", low=1, high=10000, integer=True)
    verify_tolerance: float = param(
        2.0e-3,
        "-",
        "our choice: bisection on plain simulations and IPOPT must agree on ac_a to this (absolute)",
        low=1e-6,
        high=0.5,
    )
    margin: float = param(
        5.0e-3,
        "-",
        "our choice: a* - margin must not extend the arm by T* (the minimality check)",
        low=1e-6,
        high=0.5,
    )

    def _check_relations(self) -> None:
        if self.ac_a_min >= self.ac_a_max:
            raise ParameterError(
                f"AmplitudeOptions.ac_a_min = {self.ac_a_min:g} is out of range: use a value < ac_a_max = "
                f"{self.ac_a_max:g}"
            )
        if self.ac_t_min >= self.ac_t_max:
            raise ParameterError(
                f"AmplitudeOptions.ac_t_min = {self.ac_t_min:g} s is out of range: use a value < ac_t_max = "
                f"{self.ac_t_max:g} s"
            )
