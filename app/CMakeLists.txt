add_executable(osteoscale main.cpp fit_command.cpp crossval_command.cpp scale_command.cpp run_command.cpp batch_command.cpp simulate_command.cpp mesh_commands.cpp landmarks_commands.cpp render_commands.cpp model_commands.cpp fit_options.cpp)
target_link_libraries(osteoscale PRIVATE osteoscale::cohort osteoscale::pipeline osteoscale::simulation osteoscale::report osteoscale::render osteoscale::meshio osteoscale::registration osteoscale::opensim osteoscale::landmarks CLI11::CLI11 fmt::fmt)
target_compile_definitions(osteoscale PRIVATE OSTEOSCALE_VERSION="${PROJECT_VERSION}")
target_compile_options(osteoscale PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)
