add_executable(lasernet-eval lasernet_eval_main.cpp)
target_link_libraries(lasernet-eval PRIVATE lasernet_evaluation nlohmann_json::nlohmann_json)
