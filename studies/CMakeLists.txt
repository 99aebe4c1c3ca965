# Many runs: the sweep (plan, table, execution, merge), the paper's figures
# and the report script that draws them.
add_library(qcar_studies STATIC
  paper.cpp
  sweep.cpp
  sweep_merge.cpp
  sweep_plan.cpp
  sweep_table.cpp)
target_link_libraries(qcar_studies
  PUBLIC qcar_results
  PRIVATE qcar_warnings nlohmann_json::nlohmann_json)
target_compile_definitions(qcar_studies PRIVATE
  QCAR_REPORT_SCRIPT_SOURCE="${CMAKE_CURRENT_SOURCE_DIR}/qcar_report.py")
