"""``tvlqr-robust-limit-margin``: its shipped reference (a margined near-limit run) and its nominal performance."""

import numpy as np
import pytest

from workbench.check import check_controller
from workbench.controllers.robust_limit import limit_reference
from workbench.controllers.robust_limit_margin import margin_reference, read_margin_run, tvlqr_robust_limit_margin
from workbench.controllers.v2_score_limit import V2LimitConfig, first_up_sample, read_shipped_limit, upright_target
from workbench.models.systems import get_system
from workbench.suites.v2.performance import run_performance
from workbench.suites.v2.score_limit import replay_stabilised

#: The best published performance per board (spec 6 / issue 35): the entry must beat it.
BEST_PUBLISHED = {"acrobot": 0.655, "pendubot": 0.682}


@pytest.fixture(scope="module", params=["acrobot", "pendubot"])
def margined(request):
    recorded, meta = read_margin_run(request.param)
    return request.param, recorded, meta


def test_margined_run_respects_the_torque_limit_and_its_own_bound(margined):
    system, recorded, meta = margined
    bound = meta["optimiser_torque_limit_nm"]
    assert bound <= 6.0
    # the recording's TVLQR corrects the optimiser's dynamics tolerance only (round-off-sized torques)
    assert np.abs(recorded.u).max() <= bound + 1e-6
    assert np.all(recorded.u[:, 1 - (system == "acrobot")] == 0.0)  # the passive joint gets nothing


def test_margined_run_replays_to_its_score_and_swings_up_at_its_sample(margined):
    system, recorded, meta = margined
    result = replay_stabilised(get_system(system), recorded)
    assert result.score == pytest.approx(meta["score"], abs=1e-8)
    # the height was required from the sample the optimiser was given; the run may be up before it
    j = first_up_sample(V2LimitConfig(system=system), recorded.x)
    assert j <= meta["first_up_samples"][0]
    assert recorded.t[j] == pytest.approx(meta["criteria"]["swingup_time"], abs=1e-9)


def test_margined_run_is_within_3_percent_of_the_limit_and_above_the_published_best(margined):
    system, _, meta = margined
    _, limit = read_shipped_limit(system)
    assert limit["score"] >= meta["score"] >= 0.97 * limit["score"]
    assert meta["score"] > BEST_PUBLISHED[system]


NEAR_LIMIT_REFERENCES = [(read_shipped_limit, limit_reference), (read_margin_run, margin_reference)]


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
@pytest.mark.parametrize(("read", "reference"), NEAR_LIMIT_REFERENCES, ids=["limit", "margin"])
def test_each_near_limit_reference_ends_at_rest_at_the_upright(system, read, reference):
    """``tvlqr-robust-limit``'s and this entry's references: the shipped run cut where it comes to rest."""
    recorded, _ = read(system)
    ref = reference(system)
    assert ref.t.size < recorded.t.size
    np.testing.assert_allclose(ref.x[-1] - upright_target(ref.x[-1]), 0.0, atol=1e-6)
    assert np.abs(recorded.u[ref.t.size :]).max() <= 1e-8


def test_entry_performs_within_3_percent_of_the_limit_above_the_published_best(margined):
    system, _, meta = margined
    result = run_performance(tvlqr_robust_limit_margin(get_system(system)), get_system(system))
    _, limit = read_shipped_limit(system)
    assert meta["score"] + 1e-9 >= result.score >= 0.97 * limit["score"]
    assert result.score > BEST_PUBLISHED[system]


@pytest.mark.parametrize("system", ["acrobot", "pendubot"])
def test_entry_passes_the_contract(system):
    report = check_controller("tvlqr-robust-limit-margin", system)
    assert report.passed, str(report)
