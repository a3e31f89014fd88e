add_executable(lasernet-infer lasernet_infer_main.cpp)
target_link_libraries(lasernet-infer PRIVATE lasernet_engine)
