# qcar: the command line over every job, a file per subcommand or family.
add_executable(qcar
  qcar_main.cpp
  run_command.cpp
  scenario_commands.cpp
  simulate_command.cpp
  study_commands.cpp)
target_link_libraries(qcar PRIVATE qcar_orchestrator qcar_studies qcar_warnings CLI11::CLI11)
