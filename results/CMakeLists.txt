# What a run leaves: its recorder, summary, comfort metric, output directory
# and progress, and the recorded run over any transport (execute_run).
add_library(qcar_results STATIC
  comfort.cpp
  output_dir.cpp
  progress.cpp
  recorded_run.cpp
  recorder.cpp)
target_link_libraries(qcar_results
  PUBLIC qcar_engine qcar_analysis
  PRIVATE qcar_warnings nlohmann_json::nlohmann_json)
