# A consumer of the installed package, built outside this source tree's build:
#   cmake -S examples/embed -B build-embed -DCMAKE_PREFIX_PATH=<install prefix> && cmake --build build-embed
cmake_minimum_required(VERSION 3.20)
# CXX is enabled because liblasernet.a needs the C++ and OpenMP runtimes at the link.
project(lasernet_embed_example LANGUAGES C CXX)

find_package(LaserNet 0.2 REQUIRED)

add_executable(embed_detect main.c)
target_link_libraries(embed_detect PRIVATE LaserNet::lasernet)
