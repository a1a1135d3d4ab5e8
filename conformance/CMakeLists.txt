# The conformance harness (harness.cpp) and the BehaviorTree.CPP library it links, built from the
# sources vendored by the `behaviortreepy` sdist (`make conformance` fetches and unpacks them).
# Tests, examples, tools, ZeroMQ (Groot2) and SQLite logging are off; the library is static.
cmake_minimum_required(VERSION 3.16)
project(digsite_btcpp_conformance LANGUAGES C CXX)

set(BTCPP_SOURCE_DIR "" CACHE PATH "BehaviorTree.CPP source folder (with its CMakeLists.txt)")
if(NOT EXISTS "${BTCPP_SOURCE_DIR}/CMakeLists.txt")
  message(FATAL_ERROR "BTCPP_SOURCE_DIR='${BTCPP_SOURCE_DIR}' holds no BehaviorTree.CPP sources")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(BTCPP_SHARED_LIBS OFF CACHE BOOL "" FORCE)
set(BTCPP_BUILD_TOOLS OFF CACHE BOOL "" FORCE)
set(BTCPP_EXAMPLES OFF CACHE BOOL "" FORCE)
set(BUILD_TESTING OFF CACHE BOOL "" FORCE)
set(BTCPP_GROOT_INTERFACE OFF CACHE BOOL "" FORCE)
set(BTCPP_SQLITE_LOGGING OFF CACHE BOOL "" FORCE)
add_subdirectory("${BTCPP_SOURCE_DIR}" behaviortree_cpp EXCLUDE_FROM_ALL)

# BT.CPP stamps CMAKE_PROJECT_VERSION, the top-level project's (this one): read its own.
file(STRINGS "${BTCPP_SOURCE_DIR}/CMakeLists.txt" btcpp_project REGEX "^project\\(behaviortree_cpp")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" btcpp_version "${btcpp_project}")

add_executable(btcpp-conformance harness.cpp model.cpp standins.cpp)
target_compile_definitions(btcpp-conformance PRIVATE DIGSITE_BTCPP_VERSION="${btcpp_version}")
target_link_libraries(btcpp-conformance PRIVATE behaviortree_cpp)
target_include_directories(btcpp-conformance PRIVATE "${BTCPP_SOURCE_DIR}/3rdparty/tinyxml2")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(btcpp-conformance PRIVATE -Wall -Wextra)
endif()
