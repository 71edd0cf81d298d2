# tools: the offline `scape` tool, one file per subcommand (command.h). Depends on core, render,
# proto and the fit flags it shares with scape-client.
add_executable(scape
  scape_main.cc command.cc
  tube_model_command.cc info_command.cc synthesize_command.cc database_command.cc
  learn_command.cc bench_learn_command.cc bench_eval_command.cc preview_command.cc
  synth_command.cc fit_command.cc evaluate_command.cc register_command.cc
  capture_import_command.cc bench_fit_command.cc analyze_command.cc analysis_report.cc
  bench_analyze_command.cc bench_register_command.cc
  database_source.cc learning.cc fitting.cc)
target_link_libraries(scape PRIVATE scape_analysis scape_register scape_capture scape_learn scape_databases scape_render scape_proto
  scape_fit_flags CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::time)
