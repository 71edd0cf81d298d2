# util: status macros, whole-file IO, the fork-join thread team.
scape_add_library(NAME scape_util
  SRCS file_io.cc log.cc fork_join_team.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor absl::strings absl::str_format spdlog::spdlog
                   Threads::Threads)
