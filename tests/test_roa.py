"""Region of attraction: grid points, success maps, heat maps and the catch boundary (slow: 18 runs)."""

import pytest

from pendubot.cli import main
from pendubot.studies import roa
from pendubot.studies import robustness as rb


def test_points_span_the_grid_and_slices():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.005])
    grid = roa.Grid(n_phi=3, n_phid=4, psi=(0.0, 0.3), psid=(0.0,))
    points = roa.points(configs, grid)
    assert len(points) == 3 * 4 * 2
    states = {(p.params["phi0"], p.params["phid0"], p.params["psi0"]) for p in points}
    assert (-0.6, -3.0, 0.3) in states and (0.6, 3.0, 0.0) in states
    assert points[0].overrides["nodes"]["plant"]["parameters"]["psid0"] == 0.0


@pytest.mark.slow
def test_roa_of_nlc_and_lqr_on_a_3x3_grid(tmp_path, capsys):
    out = tmp_path / "roa"
    assert main(["roa", "nlc", "lqr", "--grid", "3", "--out", str(out), "--workers", "2"]) == 0
    assert "| NLC | 0.005 | 0 | 0 |" in capsys.readouterr().out
    grid = roa.Grid(n_phi=3, n_phid=3)
    configs = rb.select(rb.load_controllers(), ["nlc", "lqr"], [0.005])
    from pendubot.studies.sweep_results import read_results

    maps = roa.success_maps(read_results(out / "runs"), configs, grid)
    for controller in ("nlc", "lqr"):
        values = maps[(controller, 0.005, 0.0, 0.0)]
        # Upright at rest is caught; (0.6 rad, 3 rad/s) falls away from upright too fast for either
        # (measured on a 7 x 7 grid: both lose every point with phi0 * phid0 > 0 and |phid0| = 3 rad/s).
        assert values[1, 1] == 1.0 and values[2, 2] == 0.0
    assert (out / "boundary_psi0_psid0.png").stat().st_size > 0
    assert (out / "roa_nlc_0.005_psi0_psid0.png").stat().st_size > 0
