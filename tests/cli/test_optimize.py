"""``octo-arm optimize`` (octo_casadi.cli.optimize): the settings reach the problem (its solutions are
tested in tests/optimal_control/test_amplitude.py)."""

from __future__ import annotations

from octo_casadi.cli import main


def test_optimize_uses_the_backend_of_the_config(tmp_path, monkeypatch, capsys) -> None:
    """[solver] backend = 'vm' reaches the optimal-control problem (it used to compile regardless)."""
    from octo_casadi.optimal_control import AmplitudeProblem, AmplitudeResult

    seen = []

    def solve(self, initial_guess=None, *, verify=True, keep_trajectory=True):
        seen.append((self.backend, self.simulator.options.backend))
        return AmplitudeResult("optimal", self.target_time, 0.3, self.wave.ac_t, 0.95)

    monkeypatch.setattr(AmplitudeProblem, "solve", solve)
    cfg = tmp_path / "vm.toml"
    cfg.write_text('[geometry]\nn_segments = 4\n[solver]\nbackend = "vm"\n')
    assert main(["optimize", "--target-time", "0.5", "--config", str(cfg)]) == 0
    assert seen == [("vm", "vm")]
