"""Shared test set-up: headless rendering and modest thread counts on 2-core CI, one local
Ray instance for the tests of the Ray backend, and how the suite is spread over processes.

The suite runs on pytest-xdist workers, one per core, unless the command line says otherwise
(``-n 0`` runs it in one process, as do ``-p no:xdist`` and ``--pdb``): an ``addopts`` of
``-n auto`` would break ``-p no:xdist``. Every test module that starts Ray (it uses
:func:`local_ray` or imports ray) is one ``xdist_group``: its tests run one after another on
one worker, so that no two Ray instances share the two cores, and a module's Ray instance is
started once. The slow tier is listed in :data:`SLOW_TESTS`.
"""

import functools
import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

TESTS = Path(__file__).resolve().parent
RAY_GROUP = "ray"

# The slow tier (``-m slow``; ``-m "not slow"`` is the fast one): per test module (path under
# tests/), the tests, every parametrization included, that took more than about 4 s on the
# loaded 2-core machine in a full run (``--durations``), kept in one place rather than as
# decorators in each module; so are the tests of the module fixtures that cost that much
# (:data:`SLOW_FIXTURES`). A test may also carry ``@pytest.mark.slow`` itself.
SLOW_TESTS = {
    "agents/evaluators/test_sae.py": (
        "test_shipped_weights_of_every_size_load_score_and_round_trip",
    ),
    "agents/learning/test_dataset.py": (
        "test_a_truncated_shard_is_made_again_on_resume",
        "test_clutter_scenes_are_labelled_with_their_kind_and_grasped_object",
        "test_resume_completes_a_partial_run_without_duplicates",
        "test_shards_hold_labelled_simulator_trials",
        "test_train_on_simulator_data_then_load_and_score",
    ),
    "agents/learning/test_dataset_backends.py": (
        "test_an_interrupted_ray_run_resumes_on_either_backend",
        "test_ray_writes_the_local_backends_dataset",
    ),
    "agents/learning/test_dataset_on_a_cluster.py": (
        "test_a_dataset_on_two_nodes_survives_a_killed_worker",
    ),
    "agents/learning/test_sae_training.py": (
        "test_early_stopping_keeps_the_best_epoch_of_an_overfitting_model",
        "test_finetuning_separates_a_learnable_problem_with_imbalanced_labels",
        "test_pretraining_reduces_reconstruction_error_of_both_layers",
        "test_same_seed_gives_same_model_and_history",
        "test_sparsity_penalty_makes_codes_sparser",
    ),
    "agents/learning/test_train.py": (
        "test_cli_trains_end_to_end_and_writes_model_report_and_curves",
    ),
    "agents/perception/test_fast_patches.py": (
        "test_dense_groups_use_grids_and_sparse_ones_point_sampling",
        "test_fast_path_matches_reference_on_dense_and_sparse_groups",
    ),
    "agents/perception/test_patches.py": (
        "test_patch_features_is_normalize_of_extract_for_mixed_groups",
    ),
    "agents/search/test_agents_in_env.py": (
        "test_a_rectangle_scores_alike_in_the_pyramid_window_and_in_global_search",
        "test_agent_returns_an_action_the_env_executes",
        "test_plain_gymnasium_loop",
        "test_pyramid_evaluates_far_fewer_candidates_than_global",
    ),
    "agents/search/test_clearance.py": (
        "test_blocked_grasps_collide_in_the_simulator_and_clear_ones_do_not",
        "test_grid_rectangles_on_pixel_ties_read_the_envs_pixels",
        "test_the_pads_height_follows_the_strips_high_percentile_not_its_median",
    ),
    "agents/search/test_registry.py": (
        "test_a_plugin_file_path_resolves",
        "test_a_plugin_module_in_the_working_directory_resolves",
        "test_the_readme_plugin_resolves_from_the_repository_root",
    ),
    "agents/search/test_warm_up.py": (
        "test_first_search_after_load_compiles_nothing",
    ),
    "agents/test_backends.py": (
        "test_a_ray_folder_in_the_working_directory_is_named",
        "test_a_scripts_function_is_found_under_its_package_name",
        "test_a_task_whose_worker_died_is_run_again",
        "test_local_backend_yields_every_result_once",
    ),
    "agents/test_kernel_cache.py": (
        "test_without_writable_folders_numba_refuses_and_the_fallback_caches",
    ),
    "agents/test_threads.py": (
        "test_both_orders_search_with_the_same_thread_settings",
    ),
    "benchmarks/test_compare_search.py": (
        "test_a_resume_with_other_agents_or_seeds_reports_only_those",
        "test_a_resumed_run_equals_a_fresh_one_even_for_a_stateful_agent",
        "test_a_second_run_on_the_same_out_fails_at_once_and_loses_nothing",
        "test_rerun_resumes_without_duplicates",
        "test_results_json_follows_the_schema",
        "test_the_clutter_comparison_plays_rounds_and_resumes",
        "test_videos_of_a_mesh_path_object_stay_under_out",
    ),
    "benchmarks/test_compare_search_backends.py": (
        "test_ray_comparison_equals_the_local_one",
    ),
    "benchmarks/test_evaluator_cost.py": (
        "test_quick_run_gives_finite_speedups_ordered_by_evaluations",
    ),
    "benchmarks/test_micro_benchmarks.py": (
        "test_env_speed_in_clutter",
    ),
    "benchmarks/test_search_speed.py": (
        "test_breakdown_stages_add_up_to_the_search",
        "test_small_run_prints_rows_ratios_and_goals",
        "test_without_the_clearance_check_every_candidate_is_scored",
    ),
    "grasp_env/objects/test_catalogue.py": (
        "test_concave_user_mesh_is_decomposed_and_cached_on_disk",
        "test_grasp_hints_fit_the_jaws_and_lie_on_the_object",
        "test_hulls_are_convex_and_frame_is_resting_and_centred",
        "test_object_settles_on_a_plane",
        "test_ycb_mass_matches_the_table",
    ),
    "grasp_env/objects/test_grasp_hints.py": (
        "test_a_handle_is_grasped_where_the_body_is_too_wide",
        "test_reference_grasps_are_best_first",
        "test_reference_grasps_never_meet_the_object_on_the_way_down",
    ),
    "grasp_env/objects/test_large_meshes.py": (
        "test_500k_face_torus_is_simplified_and_loads_in_bounded_time",
        "test_a_concave_mesh_gives_the_same_pieces_quietly_and_under_load",
        "test_the_method_and_the_pieces_digest_are_on_the_model",
        "test_second_load_uses_the_disk_cache_and_settings_change_the_key",
    ),
    "grasp_env/objects/test_visuals.py": (
        "test_every_catalogue_object_is_lifted_by_its_reference_grasp",
        "test_every_catalogue_object_renders_with_its_look",
    ),
    "grasp_env/robots/test_panda.py": (
        "test_a_grasp_moves_the_joints_within_their_ranges_and_velocity_limits",
        "test_every_reference_grasp_of_every_catalogue_object_is_reachable_over_the_workspace",
        "test_gymnasium_and_sb3_check_env_pass_with_the_panda",
    ),
    "grasp_env/tasks/test_single.py": (
        "test_open_cup_first_reference_grasp_lifts_it",
    ),
    "grasp_env/test_clutter_env.py": (
        "test_a_lifted_object_leaves_and_the_next_frame_shows_the_rest",
        "test_bad_requests_fail_before_any_simulation",
        "test_consecutive_failures_and_attempt_limit_truncate",
        "test_reference_oracle_clears_paper_piles",
        "test_registered_and_passes_check_env",
        "test_reset_counts_every_object_on_the_table_or_fallen",
        "test_same_seed_same_round_and_different_seeds_differ",
    ),
    "grasp_env/test_env.py": (
        "test_angles_outside_the_range_are_wrapped_not_refused",
        "test_async_vector_env",
        "test_async_vector_env_after_an_env_rendered_fails_fast_or_works_with_spawn",
        "test_grasp_over_empty_table_misses",
        "test_malformed_action_raises_and_env_stays_usable",
        "test_random_object_is_drawn_from_the_paper_six",
        "test_reference_grasps_lift_paper_objects",
        "test_registered_and_passes_gymnasium_check_env",
        "test_same_seed_same_observation_and_outcome",
        "test_step_after_the_episode_or_after_close_raises",
        "test_step_info_and_video_frames",
        "test_unstable_simulation_is_reported_and_reset_recovers",
    ),
    "grasp_env/test_files.py": (
        "test_a_killed_holder_leaves_a_lock_file_that_blocks_nothing",
    ),
    "grasp_env/test_randomization.py": (
        "test_randomized_looks_vary_and_a_grasp_still_works",
    ),
    "grasp_env/test_sb3_compat.py": (
        "test_check_env_passes_with_only_the_documented_style_warnings",
    ),
    "test_layout.py": (
        "test_light_imports_in_a_fresh_interpreter",
        "test_the_package_top_names_load_on_use",
    ),
    "test_packaging.py": (
        "test_wheel_installs_with_its_assets",
    ),
}


@functools.cache
def _starts_ray(path: str) -> bool:
    """Whether the test module at ``path`` starts Ray (read once a module)."""
    try:
        with open(path, encoding="utf-8") as handle:
            source = handle.read()
    except OSError:
        return False
    return "local_ray" in source or "import ray" in source


# Fixtures that take seconds to make (a Ray instance, a quick comparison, a dataset, a
# decomposed mesh): every test that uses one is slow.
SLOW_FIXTURES = frozenset({"local_ray", "quick_run", "tiny_dataset", "cup"})


def _module_key(item) -> str:
    """The item's module path under tests/, with forward slashes."""
    return item.path.relative_to(TESTS).as_posix()


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """One xdist worker per core, ``--dist loadgroup``, when ``-n`` was not given."""
    option = config.option
    if (not config.pluginmanager.has_plugin("xdist") or hasattr(config, "workerinput")
            or getattr(option, "numprocesses", None) is not None or option.usepdb
            or getattr(option, "dist", "no") != "no"):
        return
    option.numprocesses = "auto"
    option.dist = "loadgroup"


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _starts_ray(str(item.path)):
            item.add_marker(pytest.mark.xdist_group(RAY_GROUP))
        if item.originalname in SLOW_TESTS.get(_module_key(item), ()) or \
                SLOW_FIXTURES.intersection(item.fixturenames):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="module")
def local_ray():
    """A real local Ray instance with 2 CPUs, shared by a module's tests (starting one costs
    seconds) and stopped after them, so that no other test runs beside an idle Ray."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()
