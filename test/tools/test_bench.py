"""``hybrid-nav bench --quick`` writes a report with the expected tables; bench helpers."""

import math
import re

import numpy as np
import pytest

from hybrid_nav_ros.baselines import CONTROLLERS
from hybrid_nav_ros.bench.compute import NOISY_PIPELINE, bare_hybrid_flow
from hybrid_nav_ros.bench.report import _goal_text
from hybrid_nav_ros.bench.runner import RunSpec, run_one
from hybrid_nav_ros.bench.suites import MC_NOISE, MC_PROFILE
from hybrid_nav_ros.cli import main
from hybrid_nav_ros.control.automaton import HybridController, Mode
from hybrid_nav_ros.sim.worlds import load_world


def table_rows(text, first_header):
    """Rows (lists of cells) of the markdown table whose header starts with first_header."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(f'| {first_header} |'))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith('|'):
            break
        rows.append([c.strip() for c in line.strip('|').split('|')])
    return lines[start], rows


def test_quick_bench_writes_tables_with_numbers(tmp_path):
    for suite in ('scenarios', 'montecarlo', 'hysteresis'):
        assert main(['bench', suite, '--quick', '--n', '3', '--seeds', '1',
                     '--out', str(tmp_path / suite)]) == 0
    mc = (tmp_path / 'montecarlo' / 'benchmarks.md').read_text()
    header, rows = table_rows(mc, 'family')
    assert 'ratio median' in header and 'reached' in header and 'collided' in header
    assert '| ratio p90 | ratio worst |' in header
    assert {r[0] for r in rows} == {'a2', 'hard'} and len(rows) == 12
    for row in rows:
        assert re.fullmatch(r'\d+%', row[3])
        assert row[8] == '–' or float(row[8]) >= 1.0 - 1e-9      # ratio never below 1
        assert row[10] == '–' or float(row[8]) <= float(row[9]) <= float(row[10])
    assert (tmp_path / 'montecarlo' / 'bench_montecarlo.png').stat().st_size > 0
    sc = (tmp_path / 'scenarios' / 'benchmarks.md').read_text()
    header, rows = table_rows(sc, 'world')
    assert 'σ [m]' in header and 'min clearance [m]' in header
    apf = [r for r in rows if r[0] == 'paper_1_single' and r[1] == '`apf`' and r[2] == '0']
    assert apf and apf[0][3] == '0/1'                            # the controller.md §6.1 saddle
    hy = (tmp_path / 'hysteresis' / 'benchmarks.md').read_text()
    header, rows = table_rows(hy, 'h = μ − λ')
    no_hysteresis = [r for r in rows if r[0] == '1' and r[1] == '0'][0]
    with_hysteresis = [r for r in rows if r[0] == '1.1' and r[1] == '0'][0]
    assert float(no_hysteresis[4]) > 10 and float(with_hysteresis[4]) == 0.0


def test_quick_unicycle_suite_reports_both_mappings_with_body_clearance(tmp_path):
    assert main(['bench', 'unicycle', '--quick', '--out', str(tmp_path)]) == 0
    text = (tmp_path / 'benchmarks.md').read_text()
    assert 'Suite 6: differential drive' in text
    header, rows = table_rows(text, 'world')
    assert 'min body clearance [m]' in header
    assert {r[1] for r in rows} == {'lookahead', 'heading'}
    for row in rows:
        assert row[3] == '100%' and float(row[4]) > 0.0     # reached, body kept clear


def test_bad_counts_are_rejected(tmp_path, capsys):
    assert main(['bench', 'montecarlo', '--n', '0', '--out', str(tmp_path)]) == 2
    assert '--n' in capsys.readouterr().err


def test_stall_guard_cuts_the_apf_saddle_and_records_the_ratio():
    stuck = run_one(RunSpec('paper_1_single', 'apf'))
    assert stuck.stuck and stuck.outcome == 'stuck' and math.isnan(stuck.ratio)
    assert stuck.time_s < load_world('paper_1_single').max_time_s
    ok = run_one(RunSpec('paper_1_single', 'hybrid'))
    assert ok.reached and not ok.stuck and ok.ratio >= 1.0


#: The five worst `hard` Monte Carlo worlds (suite 2 seeds) while the barrier kept L_b0 at a
#: reduced c: ratios 1.62–1.66 from AVOIDING ↔ GO_TO_GOAL at the hold band (issue 15).
WORST_HARD_SEEDS = (955, 651, 578, 466, 407)


def test_worst_hard_worlds_no_longer_dither_their_way_through():
    for seed in WORST_HARD_SEEDS:
        rec = run_one(RunSpec(f'random:hard:{MC_PROFILE}:{seed}', 'hybrid', MC_NOISE, seed))
        assert rec.reached and not rec.collided
        assert rec.ratio < 1.45, (seed, rec.ratio)          # 1.17–1.31 with L_b(c)


#: The four worst `hard` worlds (suite 2 seeds) while the wedge kept δ at every c: ratios
#: 1.32–1.47 from ESCAPE between the disks of a gap narrower than 2(δ + ε_ℓ) (issue 15).
NARROW_GAP_HARD_SEEDS = (88, 555, 936, 403)


def test_narrow_gap_hard_worlds_pass_with_the_wedge_margin_of_a_reduced_c():
    for seed in NARROW_GAP_HARD_SEEDS:
        rec = run_one(RunSpec(f'random:hard:{MC_PROFILE}:{seed}', 'hybrid', MC_NOISE, seed))
        assert rec.reached and not rec.collided
        assert rec.ratio < 1.2, (seed, rec.ratio)           # 1.07–1.13 with δ(c)


def test_quick_compute_bench_times_every_case_in_interleaved_passes(tmp_path):
    assert main(['bench', 'compute', '--quick', '--out', str(tmp_path)]) == 0
    text = (tmp_path / 'benchmarks.md').read_text()
    header, rows = table_rows(text, 'controller')
    assert 'best pass [µs]' in header and 'median [µs]' in header
    cases = {(r[0].strip('`'), r[1]) for r in rows}
    for name in CONTROLLERS:
        assert {(name, 'truth'), (name, 'scan360'), (name, 'scan1440')} <= cases
    assert {('hybrid', 'pipeline360'), ('hybrid', NOISY_PIPELINE),
            ('bare-numpy', 'truth')} <= cases
    for row in rows:
        calls, median, best, p99 = int(row[2]), float(row[3]), float(row[4]), float(row[5])
        assert calls == 300                              # quick: 5 passes of 60 poses
        assert 0.0 < best <= median <= p99               # a pass median never beats them all
    assert 'calibration loop took' in text and 'Goal median < 100 µs' in text


def test_goal_verdict_separates_idle_core_from_all_calls():
    assert _goal_text(80.0, 95.0, 85.0, 99.0).startswith('met, noise-free and noisy')
    assert _goal_text(80.0, 120.0, 85.0, 99.0).startswith('met on an idle core')
    assert _goal_text(80.0, 120.0, 105.0, 130.0) == 'met noise-free on an idle core only'
    assert _goal_text(101.0, 120.0, 85.0, 99.0) == 'NOT met'


def test_bare_numpy_flow_computes_the_hybrid_command():
    world = load_world('paper_1_single')
    ctl = HybridController(world.params, world.target)
    x = np.array(world.start)
    compared = 0
    for _ in range(700):
        res = ctl.tick(tuple(x), world.obstacles)
        if res.mode == Mode.REACHED:
            break
        s = ctl.state
        ell = None if s.ell is None else np.asarray(s.ell)
        u = bare_hybrid_flow(x, np.asarray(world.target), world.obstacles.centres,
                             world.obstacles.radii, ell, s.ell_radius, s.q, s.c, world.params)
        if res.mode in (Mode.AVOIDING, Mode.GO_TO_GOAL):
            np.testing.assert_allclose(u, res.u, rtol=1e-9, atol=1e-12)
            compared += res.mode == Mode.AVOIDING
        x = x + world.params.dt * np.asarray(res.u)
    assert compared > 50


@pytest.mark.ros
def test_quick_latency_bench_reports_a_ratio_against_the_echo_node(tmp_path):
    assert main(['bench', 'latency', '--quick', '--out', str(tmp_path)]) == 0
    text = (tmp_path / 'benchmarks.md').read_text()
    header, rows = table_rows(text, 'mode')
    assert 'ratio (median)' in header and rows[0][0] == 'in-process'
    cells = dict(zip([h.strip() for h in header.strip('|').split('|')], rows[0]))
    assert float(cells['ratio (median)']) > 0.0
    assert float(cells['controller median [ms]']) > 0.0


def test_quick_realworld_suite_runs_the_scenes_through_the_scan_and_reports(tmp_path):
    from hybrid_nav_ros.bench.realworld import run_realworld, summary_rows
    from hybrid_nav_ros.bench.report import BenchResults, write_report
    records = run_realworld(1, quick=True, workers=1)
    rows = summary_rows(records)
    assert {r['world'] for r in rows} == {'tb_phys_2_two', 'tb_wall_2m'}
    assert {(r['controller'], r['model']) for r in rows} >= {('hybrid', 'holonomic'),
                                                             ('hybrid', 'unicycle')}
    hybrid = [r for r in rows if r['controller'] == 'hybrid']
    assert all(r['reached'] == 1.0 and r['contacts'] == 0 for r in hybrid)
    assert all(r['recoveries'] >= 0.0 for r in rows)
    path = write_report(BenchResults('test', {}, realworld=records), tmp_path)
    text = path.read_text()
    assert 'Suite 7' in text and '| tb_wall_2m | hybrid | unicycle | 100% | 0 |' in text
    assert '| gate | recoveries |' in text
    assert (tmp_path / 'bench_realworld.png').stat().st_size > 1000
