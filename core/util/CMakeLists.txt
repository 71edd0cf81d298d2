# util: status macros, whole-file IO, JSON of Eigen values, the fork-join thread team, the
# terminal's progress display.
scape_add_library(NAME scape_util
  SRCS file_io.cc fork_join_team.cc json.cc log.cc progress.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor absl::strings absl::str_format spdlog::spdlog
                   Threads::Threads Eigen3::Eigen nlohmann_json::nlohmann_json)
