include(GoogleTest)

# The tests' precompiled header (cmake/SrposeTargets.cmake: srpose_test_compile_options).
add_library(srpose_test_pch STATIC testing/pch.cc)
target_link_libraries(srpose_test_pch PUBLIC torch GTest::gtest)
target_precompile_headers(srpose_test_pch PUBLIC <torch/torch.h> <gtest/gtest.h> <vector> <string> <map>)
srpose_test_compile_options(srpose_test_pch)

# Shared test helpers (fixture paths, tensor comparison, per-test reseeding).
add_library(srpose_testing STATIC testing/testing.cc)
target_include_directories(srpose_testing PUBLIC ${SRPOSE_ROOT}/tests)
target_link_libraries(srpose_testing PUBLIC srpose_core GTest::gtest)
target_precompile_headers(srpose_testing REUSE_FROM srpose_test_pch)
srpose_test_compile_options(srpose_testing)
# The main of every gtest binary (reseeds torch before each test).
add_library(srpose_test_main STATIC testing/main.cc)
target_link_libraries(srpose_test_main PUBLIC srpose_testing)
target_precompile_headers(srpose_test_main REUSE_FROM srpose_test_pch)
srpose_test_compile_options(srpose_test_main)
target_compile_definitions(srpose_testing PRIVATE
  SRPOSE_DEFAULT_BUILD_DIR="${CMAKE_BINARY_DIR}"
  SRPOSE_DEFAULT_SOURCE_DIR="${SRPOSE_ROOT}")

foreach(dir core geometry features datasets model metrics viz api train eval bench jobs cli fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# Python scripts (Debian's python3, standard library + numpy; python3-yaml comes with
# python3-torch), named like the gtest cases (Suite.Case) so that `ctest -R Scripts` selects
# them.
function(script_test name script)
  add_test(NAME ${name} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/${script}
                                ${ARGN})
endfunction()
script_test(Scripts.Sweep sweep_test.py)
script_test(Scripts.ReproduceTablesSkipsMissing reproduce_tables_test.py ReproduceTablesTest)
script_test(Scripts.PaperTablesMatchSource reproduce_tables_test.py PaperTablesJsonTest)
script_test(Scripts.OneCycleMatchesPyTorch one_cycle_test.py $<TARGET_FILE:srpose>)
script_test(Scripts.BenchPipeline bench_pipeline_test.py $<TARGET_FILE:srpose>)
add_test(NAME Scripts.GpuCheckRunsOnTheCpu
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/gpu_check.sh --device cpu --small
          --srpose $<TARGET_FILE:srpose>)
# The GPU bundle (scripts/gpu_bundle.sh) run as on the lent machine; skipped without one.
add_test(NAME Scripts.GpuBundleRehearsal
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/gpu_bundle_rehearsal.sh ${SRPOSE_ROOT}/gpu-bundle
          ${SRPOSE_ROOT}/.deps/torch-2.11.0/torch/lib $<TARGET_FILE:srpose>)
set_tests_properties(Scripts.GpuBundleRehearsal PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
# The side-by-side training scripts refuse bad arguments before anything runs.
script_test(Scripts.SideBySideRefusals side_by_side_test.py $<TARGET_FILE:srpose>)
# The seed-spread script's table is its runs' metrics (two tiny runs), and it refuses bad input.
script_test(Scripts.SeedSpread seed_spread_test.py $<TARGET_FILE:srpose>)
script_test(Scripts.ConvertDetectors convert_detectors_test.py)
script_test(Scripts.LayersIncludeOnlyWhatTheyLink layers_test.py)
script_test(Scripts.DocsRecipesNameRealFiles docs_test.py)
script_test(Scripts.FunctionsAreShort function_length_test.py)
set_tests_properties(Scripts.Sweep Scripts.ReproduceTablesSkipsMissing
  Scripts.PaperTablesMatchSource Scripts.OneCycleMatchesPyTorch Scripts.ConvertDetectors
  Scripts.LayersIncludeOnlyWhatTheyLink Scripts.DocsRecipesNameRealFiles Scripts.FunctionsAreShort
  Scripts.SideBySideRefusals Scripts.SeedSpread PROPERTIES TIMEOUT 120)
# Every converter refuses crafted pickles (scripts/safe_pickle.py); ~20 runs that import torch.
script_test(Scripts.SafePickle safe_pickle_test.py)
set_tests_properties(Scripts.SafePickle PROPERTIES TIMEOUT 400)
# Their bf16 rows are refused where the CPU has no native bf16: rerun under the avx2 profile.
set_tests_properties(Scripts.BenchPipeline Scripts.GpuCheckRunsOnTheCpu PROPERTIES LABELS cpu)

# The Python module's tests (pytest, Debian's python3-pytest): each call beside its CLI
# counterpart, importing srpose from the build folder.
if(SRPOSE_PYTHON)
  foreach(file estimator detect jobs examples)
    add_test(NAME Python.${file}
      COMMAND ${SRPOSE_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
              ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${file}.py)
    set_tests_properties(Python.${file} PROPERTIES TIMEOUT 900
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;SRPOSE_BIN=$<TARGET_FILE:srpose>")
  endforeach()
  # What `pip install .` put in this build's venv (scripts/setup.sh --python: .venv, or
  # .venv-cuda for build-cuda): imported from its site-packages, without the build folder on
  # the path; skipped when there is no such venv.
  set(SRPOSE_VENV ${SRPOSE_ROOT}/.venv CACHE PATH "The venv scripts/setup.sh --python installs this build's module into")
  add_test(NAME Python.Installed
    COMMAND sh -c "test -x \"$1/bin/python\" || exit 77; exec \"$1/bin/python\" -m pytest -q -p no:cacheprovider \"$2\""
            sh ${SRPOSE_VENV} ${CMAKE_CURRENT_SOURCE_DIR}/python/installed_test.py)
  set_tests_properties(Python.Installed PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
    ENVIRONMENT "SRPOSE_BIN=$<TARGET_FILE:srpose>")
endif()
