//! The integration suite, one test binary: each file of this folder is a module named after the
//! contract it checks (`cargo test --release --test suite coupled_dump_physics::` runs one file).
//! One binary links the library, Rerun and DDS once instead of once per file, which is most of the
//! test build's time on a small machine.

mod common;

mod broad_phase_finds_every_contact;
mod cavity_matches_ghia_benchmark;
mod cli_runs_the_main_job;
mod coupled_dump_physics;
mod coupled_spheres_and_fluid_in_3d;
mod ctrl_c_stops_a_run_cleanly;
mod damaged_or_foreign_recordings;
mod default_dump_comes_to_rest_on_a_covered_floor;
mod default_rolling_friction_gives_natural_sand_repose;
mod docs_are_self_contained_and_agree;
mod dump_bad_input_and_blow_up;
mod dump_in_3d_rests_and_keeps_its_bits;
mod figures_are_written;
mod fluid_bad_input_is_refused;
mod fluid_in_three_dimensions;
mod fluid_nodes_can_be_swapped;
mod fuzzed_inputs_give_errors_not_panics;
mod grain_grid_transfer_is_exact_and_adjoint;
mod grain_on_slope_sticks_below_friction_angle;
mod independent_readers_accept_recordings;
mod killed_runs_resume_from_their_recording;
mod live_view_follows_the_run;
mod lock_exchange_front_froude_number;
mod messages_match_msgs_files;
mod momentum_reaction_balances_the_fluid_forces;
mod nodes_over_dds_match_in_process;
mod nodes_run_across_two_hosts;
mod normal_impact_returns_set_restitution;
mod packed_division_gives_the_bits_of_scalar_division;
mod physics_bits_match_the_committed_golden_digest;
mod physics_core_imports_no_transport_clock_or_threads;
mod poiseuille_flow_converges_at_second_order;
mod pressure_multigrid_converges_independently_of_grid;
mod projection_leaves_divergence_at_round_off;
mod recorder_records_whole_runs;
mod recordings_have_the_rosbag2_mcap_layout;
mod replay_node_against_a_recording;
mod replay_streams_to_viewers;
mod rest_fraction_ends_the_run_when_that_share_of_grains_rests;
mod resumed_runs_end_on_the_uninterrupted_bits;
mod rolling_resistance_follows_closed_forms;
mod runs_beyond_the_machine_are_refused_before_they_start;
mod same_seed_gives_identical_state;
mod sample_recording_replays;
mod scenario_files_refuse_bad_input;
mod secured_runs_refuse_strangers;
mod settled_load_is_at_rest;
mod single_grain_reaches_terminal_speed;
mod sphere_grid_transfer_is_exact_and_adjoint;
mod spheres_follow_closed_forms;
mod stratified_fluid_stays_at_rest;
mod sweep_reports_mean_and_sd_over_seeds;
mod symmetric_dump_induces_mirror_symmetric_flow;
mod threads_give_the_same_bits;
