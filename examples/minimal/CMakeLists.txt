# A consumer of the installed fdml package:
#   cmake -S examples/minimal -B build-example -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.25)
project(fdml_minimal_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(fdml 0.1 CONFIG REQUIRED)
add_executable(minimal main.cpp)
target_link_libraries(minimal PRIVATE fdml::fdml)
add_executable(robot_loop ../robot_loop/main.cpp)
target_link_libraries(robot_loop PRIVATE fdml::fdml)
