cmake_minimum_required(VERSION 3.16)
project(toa_imu_localization CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# The default deployment file of every tool, test and node (--bs-file / bs_file): the paper's five stations.
add_compile_definitions(TIL_DEFAULT_BS_FILE="${CMAKE_CURRENT_SOURCE_DIR}/config/base_stations.yaml")

# Build variants. The default is the catkin package. Without ROS, the core libraries, the offline tools and the
# unit tests build alone: that is what the sanitizer run (scripts/test --sanitize) and the fuzzers (scripts/fuzz)
# use.
option(TIL_WITH_ROS "the ROS nodes, messages and ROS tests (catkin)" ON)
# The unit, ROS and script tests (gtest binaries, test nodes, ctest entries); OFF builds only what is installed,
# e.g. for a release build or the install-space test (test/scripts/test_install_space.sh).
option(TIL_BUILD_TESTS "the test binaries and ctest entries" ON)
set(TIL_SANITIZE "" CACHE STRING "sanitizers for every target, e.g. address,undefined (empty: none)")
option(TIL_FUZZ "the libFuzzer harnesses of fuzz/ (clang; implies address and undefined sanitizers)" OFF)
if(TIL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TIL_FUZZ needs clang (CXX=clang++): libFuzzer is part of clang")
  endif()
  set(TIL_SANITIZE "address,undefined")
  add_compile_options(-fsanitize=fuzzer-no-link
                      -fsanitize-coverage-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/coverage_ignore.txt)
endif()
if(TIL_SANITIZE)
  add_compile_options(-fsanitize=${TIL_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${TIL_SANITIZE})
endif()

# ---------------------------------------------------------------------------------------------------------------
# Dependencies (all from Debian's packages: scripts/install_deps)
if(TIL_WITH_ROS)
  find_package(catkin REQUIRED COMPONENTS
    roscpp rosbag roslib std_msgs sensor_msgs nav_msgs geometry_msgs visualization_msgs diagnostic_msgs tf2 tf2_ros
    nodelet pluginlib dynamic_reconfigure message_generation std_srvs)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(mrpt-poses REQUIRED)
find_package(mrpt-math REQUIRED)
find_package(mrpt-bayes REQUIRED)
find_package(mrpt-random REQUIRED)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)  # every JSON file the tools write or read (io/json_io.h)
find_package(yaml-cpp REQUIRED)  # every YAML file (common/deployment.h, the scenarios); Debian 0.7: target yaml-cpp
# SuiteSparse 5.x ships no CMake config: find CHOLMOD by hand.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
find_path(FFTW3_INCLUDE_DIR fftw3.h REQUIRED)
find_library(FFTW3_LIBRARY fftw3 REQUIRED)

if(TIL_WITH_ROS)
  add_message_files(FILES ToaRange.msg ToaRangeArray.msg)
  add_service_files(FILES SetPose.srv GetState.srv)  # estimator_node's operation services
  generate_messages(DEPENDENCIES std_msgs geometry_msgs nav_msgs)
  # Runtime reconfiguration of estimator_node (src/ros/reconfigure.cpp): toa_imu_localization/EstimatorConfig.h.
  generate_dynamic_reconfigure_options(cfg/Estimator.cfg)
  # An application package: it exports its messages (and the nodelets, package.xml), no C++ library or header.
  catkin_package(
    CATKIN_DEPENDS roscpp std_msgs sensor_msgs nav_msgs geometry_msgs visualization_msgs diagnostic_msgs tf2 tf2_ros
                   nodelet dynamic_reconfigure message_runtime std_srvs)
else()
  # The same layout as catkin's devel space, so that scripts find the executables in one place.
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/devel/lib/${PROJECT_NAME})
  set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/devel/lib)
endif()

# ---------------------------------------------------------------------------------------------------------------
# ROS-free core libraries: one per folder of src/, sources picked up by glob so that adding a file needs no edit
# here. None of them links or includes ROS (test/unit/test_layers.cpp checks the includes and links).
function(til_core_library name dir)
  cmake_parse_arguments(arg "" "" "LIBS;INCLUDES" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${dir}/*.cpp)
  if(srcs)
    add_library(${name} STATIC ${srcs})
    set(scope PUBLIC)
    set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  else()
    add_library(${name} INTERFACE)
    set(scope INTERFACE)
  endif()
  target_include_directories(${name} ${scope} ${CMAKE_CURRENT_SOURCE_DIR}/include ${arg_INCLUDES})
  target_link_libraries(${name} ${scope} ${arg_LIBS})
endfunction()

# One library per job, each linking only the layers below it (test/unit/test_layers.cpp checks the includes):
#   common < io < sim; common < backend; common < radio; io, backend < estimation < input < eval < experiment;
#   the ROS layer sits on input, eval, sim and radio, never on experiment.
til_core_library(til_common common LIBS Eigen3::Eigen yaml-cpp)
til_core_library(til_io io LIBS til_common nlohmann_json::nlohmann_json)
til_core_library(til_sim sim LIBS til_io)
til_core_library(til_backend backend LIBS til_common ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY}
                 INCLUDES ${CHOLMOD_INCLUDE_DIR})
til_core_library(til_radio radio LIBS til_common mrpt::poses mrpt::math ${FFTW3_LIBRARY} INCLUDES ${FFTW3_INCLUDE_DIR})
til_core_library(til_estimation estimation LIBS til_backend til_io mrpt::bayes mrpt::random mrpt::poses Threads::Threads)
til_core_library(til_input input LIBS til_estimation)
til_core_library(til_eval eval LIBS til_input til_io)
til_core_library(til_experiment experiment LIBS til_eval til_input til_sim til_radio)
set(TIL_CORE_LIBS til_experiment til_eval til_input til_estimation til_radio til_sim til_backend til_io til_common
    Threads::Threads)
# What the ROS layer may link: everything but the experiments.
set(TIL_ROS_CORE_LIBS til_eval til_input til_estimation til_radio til_sim til_backend til_io til_common Threads::Threads)

# Where tests and benchmarks find the real EuRoC V1_01 files: the copy in data/ (data/euroc_V1_01_easy/SOURCE.md);
# TIL_EUROC_DIR in the environment overrides it.
if(DEFINED ENV{TIL_EUROC_DIR})
  set(TIL_EUROC_DIR $ENV{TIL_EUROC_DIR})
else()
  set(TIL_EUROC_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data/euroc_V1_01_easy)
endif()

# ---------------------------------------------------------------------------------------------------------------
# Offline tools: every tools/*.cpp is an executable of the same name.
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cpp)
foreach(src ${tool_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} ${TIL_CORE_LIBS})
  target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                                             TIL_EUROC_DIR="${TIL_EUROC_DIR}")
  # Installed beside the nodes: the tools that need nothing from the source tree.
  if(name STREQUAL "make_synthetic" OR name STREQUAL "evaluate")
    list(APPEND til_installed_tools ${name})
  endif()
endforeach()

# ---------------------------------------------------------------------------------------------------------------
# ROS layer: a library of thin node classes plus tiny mains in src/nodes/ and the bag converters in tools/ros/.
file(GLOB_RECURSE ros_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/ros/*.cpp)
if(TIL_WITH_ROS AND ros_srcs)
  add_library(til_ros STATIC ${ros_srcs})
  set_target_properties(til_ros PROPERTIES POSITION_INDEPENDENT_CODE ON)  # linked into the nodelet library too
  include_directories(${catkin_INCLUDE_DIRS})
  target_include_directories(til_ros PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(til_ros PUBLIC ${TIL_ROS_CORE_LIBS} ${catkin_LIBRARIES})
  add_dependencies(til_ros ${PROJECT_NAME}_generate_messages_cpp ${PROJECT_NAME}_gencfg)
  target_compile_definitions(til_ros PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  file(GLOB node_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/nodes/*_main.cpp)
  foreach(src ${node_srcs})
    get_filename_component(stem ${src} NAME_WE)
    string(REGEX REPLACE "_main$" "" name ${stem})
    add_executable(${name} ${src})
    target_link_libraries(${name} til_ros)
    list(APPEND til_ros_executables ${name})
    target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endforeach()
  # The bag converters: every tools/ros/*.cpp is an executable of the same name over the ROS layer's bag writer.
  file(GLOB ros_tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/ros/*.cpp)
  foreach(src ${ros_tool_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} til_ros)
    list(APPEND til_ros_executables ${name})
    target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endforeach()
  # The estimator and the generator as nodelets (nodelet_plugins.xml, exported in package.xml).
  add_library(til_nodelets SHARED ${CMAKE_CURRENT_SOURCE_DIR}/src/nodelets/nodelets.cpp)
  target_link_libraries(til_nodelets til_ros)
endif()
if(TIL_WITH_ROS AND ros_srcs AND TIL_BUILD_TESTS)
  # ROS interface tests: every test/ros/*.test is a rostest (own master on a random port) run by ctest through
  # test/ros/run_rostest.sh; every test/ros/test_*.cpp is a gtest node those launch files start (built into the
  # devel space so that rostest finds it by package and type).
  file(GLOB ros_test_node_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/test_*.cpp)
  foreach(src ${ros_test_node_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_link_libraries(${name} til_ros til_experiment GTest::gtest)  # tests may use any layer
    target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endforeach()
  file(GLOB ros_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/*.test)
  foreach(t ${ros_tests})
    get_filename_component(name ${t} NAME_WE)
    add_test(NAME rostest_${name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/run_rostest.sh ${t})
    set_tests_properties(rostest_${name} PROPERTIES TIMEOUT 180
      ENVIRONMENT "TIL_BUILD_DIR=${CMAKE_CURRENT_BINARY_DIR};TIL_EUROC_DIR=${TIL_EUROC_DIR}")
  endforeach()
endif()

# ---------------------------------------------------------------------------------------------------------------
# Tests: every test/unit/test_*.cpp is one gtest binary, registered with ctest (no roscore needed).
enable_testing()
file(GLOB helper_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/helpers/*.cpp)
set(unit_srcs)
if(TIL_BUILD_TESTS)
  file(GLOB unit_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_*.cpp)
endif()
foreach(src ${unit_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${helper_srcs})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
  target_link_libraries(${name} ${TIL_CORE_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                                             TIL_EUROC_DIR="${TIL_EUROC_DIR}"
                                             TIL_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endforeach()
# The threaded code under ThreadSanitizer (the worker-thread input path, the heading search): their unit tests with the threaded sources instrumented (the rest
# of the core as built), when no other sanitizer is configured.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS -fsanitize=thread)
check_cxx_source_compiles("int main() { return 0; }" TIL_HAVE_TSAN)
unset(CMAKE_REQUIRED_FLAGS)
if(TIL_HAVE_TSAN AND NOT TIL_SANITIZE AND NOT TIL_FUZZ)
  add_executable(test_async_sequencer_tsan ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_async_sequencer.cpp ${helper_srcs}
                 ${CMAKE_CURRENT_SOURCE_DIR}/src/input/async_sequencer.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/src/estimation/imu_odometry.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/src/input/epoch_sequencer.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/src/input/input_sequencer.cpp)
  target_include_directories(test_async_sequencer_tsan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
  target_compile_options(test_async_sequencer_tsan PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(test_async_sequencer_tsan PRIVATE -fsanitize=thread)
  target_link_libraries(test_async_sequencer_tsan ${TIL_CORE_LIBS} GTest::gtest GTest::gtest_main)
  add_test(NAME test_async_sequencer_tsan COMMAND test_async_sequencer_tsan)
  set_tests_properties(test_async_sequencer_tsan PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1")
  # The heading search's hypotheses stepped on threads of their own, behind the output's.
  add_executable(test_heading_search_tsan ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_heading_search.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/src/estimation/heading_search.cpp)
  target_compile_options(test_heading_search_tsan PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(test_heading_search_tsan PRIVATE -fsanitize=thread)
  target_link_libraries(test_heading_search_tsan ${TIL_CORE_LIBS} GTest::gtest GTest::gtest_main)
  add_test(NAME test_heading_search_tsan COMMAND test_heading_search_tsan)
  set_tests_properties(test_heading_search_tsan PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1")
endif()
# Script-level tests (tools end to end, ROS interface tests): test/scripts/*.sh, run from the source tree, with
# the ROS build only (they use its devel space).
set(script_tests)
if(TIL_WITH_ROS AND TIL_BUILD_TESTS)
  file(GLOB script_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/scripts/test_*.sh)
endif()
foreach(t ${script_tests})
  get_filename_component(name ${t} NAME_WE)
  add_test(NAME ${name} COMMAND bash ${t})
  # Exit code 77 = skipped (reported by ctest as such), e.g. the RViz screenshot test without RViz installed.
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "TIL_BUILD_DIR=${CMAKE_CURRENT_BINARY_DIR};TIL_EUROC_DIR=${TIL_EUROC_DIR}"
                                          SKIP_RETURN_CODE 77)
endforeach()
# The bag regression once more at 1000x (faster than rosbag reads the bag): lossless fast playback.
if(TIL_WITH_ROS AND TIL_BUILD_TESTS)
  add_test(NAME test_ros_fast_playback COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/scripts/test_ros_bag_regression.sh)
  set_tests_properties(test_ros_fast_playback PROPERTIES ENVIRONMENT
                       "TIL_BUILD_DIR=${CMAKE_CURRENT_BINARY_DIR};TIL_EUROC_DIR=${TIL_EUROC_DIR};TIL_BAG_RATE=1000"
                       SKIP_RETURN_CODE 77)
endif()

# ---------------------------------------------------------------------------------------------------------------
# Install space (catkin_make install; docs/ros.md, "From an install space"): the node executables and the tools a
# ROS user needs beside them (make_synthetic, evaluate: no source-tree defaults), the nodelet library and its
# plugin description, launch files, parameters, deployments and scenarios, the RViz configuration, and the embedded
# EuRoC V1_01 files. The nodes find config/ through ROS_PACKAGE_PATH (ros_layer::packageShareDir()). The other
# offline tools and scripts/ stay in the source tree: they build on demand and read the source tree (scenarios
# and deployments by default, tools/*.py, .venv).
if(TIL_WITH_ROS AND ros_srcs)
  install(TARGETS ${til_ros_executables} ${til_installed_tools} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(TARGETS til_nodelets LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
  install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(DIRECTORY launch config rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(DIRECTORY data/euroc_V1_01_easy DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/data)
endif()

# ---------------------------------------------------------------------------------------------------------------
# Fuzzers: every fuzz/fuzz_*.cpp is a libFuzzer harness of the same name (scripts/fuzz builds and runs them).
if(TIL_FUZZ)
  file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_*.cpp)
  set(fuzz_libs_fuzz_csv til_io)
  set(fuzz_libs_fuzz_scenario til_radio)
  set(fuzz_libs_fuzz_estimator_input til_input)
  set(fuzz_libs_fuzz_estimators til_input)
  foreach(src ${fuzz_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    # Each harness links the layer it tests (a cold sanitizer build of the rest is not needed for it).
    if(DEFINED fuzz_libs_${name})
      target_link_libraries(${name} ${fuzz_libs_${name}})
    else()
      target_link_libraries(${name} ${TIL_CORE_LIBS})
    endif()
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(${name} PRIVATE TIL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endforeach()
endif()
