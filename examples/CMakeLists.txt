# Consumer examples, linked against the aggregate liblasernet.a alone, as an application would.
add_executable(example_run_network run_network.cpp)
target_link_libraries(example_run_network PRIVATE lasernet)
