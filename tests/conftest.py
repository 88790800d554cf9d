from __future__ import annotations

import json
import os
from pathlib import Path

# Ray clusters the tests start listen on 127.0.0.1 only; without this Ray swaps a 127.0.0.1 address for the
# machine's network address (it reads it when ray is first imported, by EvoTorch or by workbench.distributed)
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
# and without a token: Ray 2.61 may turn token authentication on, and reads the mode once per process
os.environ["RAY_AUTH_MODE"] = "disabled"  # the tests start and stop their own loopback cluster
# a compare in a test starts from nothing, not from the committed boards' cached parts (a test that wants them
# names the folder)
os.environ["WORKBENCH_COMMITTED_REPORTS"] = ""

import pytest

DATA = Path(__file__).parent / "data"

#: The tests `make test-fast` leaves out: the Ray clusters, headless Chromium, the documentation build, the
#: training smoke runs through the command line and the long grids (each over ~10 s on two cores). File -> test
#: names (with all their parameterisations); None: the whole file. `make test` (CI) runs everything.
SLOW: dict[str, tuple[str, ...] | None] = {
    "test_distributed.py": None,
    "test_site.py": None,
    "test_docs.py": None,
    "test_newcomer_path.py": None,
    "test_api.py": ("test_api_tour_runs", "test_objects_and_factories_go_through_every_verb"),
    "test_training.py": (
        "test_smoke_training_through_the_cli_writes_a_loadable_policy",
        "test_a_sac_run_is_selected_on_the_full_protocols_and_shipped_by_transitions",
        "test_trig_features_train_export_and_match_the_sb3_policy",
        "test_a_run_starts_from_another_runs_networks",
        "test_runs_train_with_fused_adam_also_from_a_zip_saved_without_it",
        "test_a_resumed_sac_run_forgets_the_evaluations_after_its_checkpoint",
    ),
    "test_cartpole_training.py": (
        "test_smoke_rl_training_through_the_cli_saves_loadable_policies_and_resumes",
        "test_snes_fine_tuning_through_the_cli_resumes_and_writes_the_table",
    ),
    "test_evolsac.py": (
        "test_smoke_finetuning_through_the_cli",
        "test_kept_centres_are_selected_on_the_full_protocols_and_shipped_by_generation",
        "test_ship_a_finetuning_run_and_load_it_as_a_controller",
    ),
    "test_compare.py": (
        "test_robustness_columns_are_filled",
        "test_seeds_are_cached_one_by_one_and_ranked_with_intervals",
        "test_cache_hit_miss_failures_and_determinism",
        "test_resume_after_an_interruption",
        "test_paired_difference_on_controllers_that_differ_and_on_a_copy",
    ),
    "test_cli.py": (
        "test_robustness_with_published_profiles",
        "test_trajopt_writes_a_reference_with_gains",
        "test_trajopt_failure_is_one_line",
    ),
    "test_newcomer.py": ("test_a_users_compare_writes_to_its_own_folder_and_leaves_git_clean",),
    "test_suites.py": ("test_compare_on_the_v3_suite_writes_its_own_board_beside_the_published_rows",),
    "test_v3.py": ("test_suite_verbs_and_compare_entry",),
    "test_cartpole_protocol.py": (
        "test_compare_cartpole",
        "test_score_limit_is_a_run_of_the_protocol_and_beats_the_time_optimal_swingups_score",
        "test_a_tvlqr_swings_up_and_stays_above_the_time_optimal_score",
    ),
    "test_combined_protocol.py": ("test_cli_runs_the_combined_protocol",),
    "test_cartpole_calibration.py": ("test_calibrated_plant_limit_is_the_papers_and_is_a_run_of_the_simulator",),
    "test_cartpole_recipe.py": (
        "test_rl_recipe_options_reach_the_run_through_the_cli",
        "test_paper_experiment_on_the_calibrated_plant_through_the_cli",
    ),
}
#: Files whose tests share one expensive fixture (the Ray test cluster): one xdist worker runs them all.
GROUPED = {"test_distributed.py": "ray"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        names = SLOW.get(item.path.name, ())
        if names is None or getattr(item, "originalname", item.name) in names:
            item.add_marker(pytest.mark.slow)
        if item.path.name in GROUPED:
            item.add_marker(pytest.mark.xdist_group(GROUPED[item.path.name]))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session")
def published() -> dict:
    return json.loads((DATA / "published_v2.json").read_text())


@pytest.fixture(scope="session")
def published_robustness() -> dict:
    return json.loads((DATA / "pendubot_riccati_robustness.json").read_text())
