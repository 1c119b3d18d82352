find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Libraries for the loader's error paths; kept out of the default search path.
set(LIQUEFY_TEST_PLUGIN_DIR ${PROJECT_BINARY_DIR}/tests/plugins)
foreach(name bad_abi no_manifest throwing crashing)
  add_library(test_plugin_${name} MODULE plugins/${name}.cpp)
  target_link_libraries(test_plugin_${name} PRIVATE liquefy_core)
  set_target_properties(test_plugin_${name} PROPERTIES PREFIX "" OUTPUT_NAME "test-${name}"
                        LIBRARY_OUTPUT_DIRECTORY ${LIQUEFY_TEST_PLUGIN_DIR})
endforeach()

add_executable(liquefy_tests
  main.cpp support.cpp
  test_contact_collision.cpp test_dem_integration.cpp test_plugins.cpp test_scenario.cpp
  test_hpp_driver_measure.cpp test_runs.cpp test_fluid.cpp test_diagnostics.cpp test_matrix.cpp
  test_contact_laws.cpp test_composing.cpp test_bad_input.cpp test_checkpoint.cpp test_safety.cpp test_surface.cpp)
target_link_libraries(liquefy_tests PRIVATE liquefy_core liquefy_pressure liquefy_warnings Catch2::Catch2)
target_compile_definitions(liquefy_tests PRIVATE
  LIQUEFY_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  LIQUEFY_TEST_PLUGIN_DIR="${LIQUEFY_TEST_PLUGIN_DIR}"
  LIQUEFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LIQUEFY_CLI="$<TARGET_FILE:liquefy>")
add_dependencies(liquefy_tests liquefy test_plugin_bad_abi test_plugin_no_manifest test_plugin_throwing
                 test_plugin_crashing)
target_include_directories(liquefy_tests PRIVATE ${PROJECT_SOURCE_DIR}/plugins/solid/dem2d)  # thread_choice.hpp
set_target_properties(liquefy_tests PROPERTIES BUILD_RPATH "$ORIGIN/../lib")
catch_discover_tests(liquefy_tests WORKING_DIRECTORY ${PROJECT_BINARY_DIR})

# The reference page is generated from the plugins' declarations: it must not drift.
add_test(NAME docs_reference_is_current
  COMMAND sh -c "LIQUEFY_CLI=$<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}/tools/gen-reference ${PROJECT_BINARY_DIR}/reference.md >/dev/null && diff -u ${PROJECT_SOURCE_DIR}/docs/reference.md ${PROJECT_BINARY_DIR}/reference.md"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# The plot tools on the small committed run folder (needs python3-numpy/matplotlib: setup-deps).
add_test(NAME plot_tools
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-plot-tools.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/plot-tools-test)
set_tests_properties(plot_tools PROPERTIES SKIP_RETURN_CODE 77)
# tools/independence (issue 28): verdicts on a synthetic matrix, the committed export read back.
add_test(NAME independence_tool
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-independence.sh ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/independence-test)

# Matrices (label `matrix`): the runner through the CLI (failures and crashes recorded, kill and
# resume, locks, changed inputs, reproduction from resolved.ini, gather), a real single-node SLURM
# (skipped where it cannot start), and the shipped matrices whose expectations are the test.
add_test(NAME matrix_cli
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-matrix.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${LIQUEFY_TEST_PLUGIN_DIR} ${PROJECT_BINARY_DIR}/matrix-cli-test)
add_test(NAME matrix_slurm
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-matrix-slurm.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/matrix-slurm-test)
set_tests_properties(matrix_slurm PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
add_test(NAME matrix_smoke
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-matrix-smoke.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/matrix-tests/smoke)
foreach(m verify-restitution-linear verify-restitution-hertz verify-terzaghi stability-explicit-dpp
          stability-verlet accuracy-restitution)
  add_test(NAME matrix_${m}
    COMMAND sh -c "rm -rf '${PROJECT_BINARY_DIR}/matrix-tests/${m}' && $<TARGET_FILE:liquefy> matrix '${PROJECT_SOURCE_DIR}/scenarios/matrices/${m}.ini' --out '${PROJECT_BINARY_DIR}/matrix-tests/${m}' --progress 60"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endforeach()
set_tests_properties(matrix_cli matrix_slurm matrix_verify-restitution-linear matrix_verify-restitution-hertz
                     matrix_verify-terzaghi matrix_stability-explicit-dpp matrix_stability-verlet
                     matrix_accuracy-restitution matrix_smoke PROPERTIES LABELS matrix)
# The paper's matrices are valid as shipped: every cell resolved and checked as `check` does.
foreach(m paper-fig3 paper-fig3-replicas paper-fig4 speed-accuracy packing-protocol independence-narrow independence
          paper-claims paper-claims-long wall-velocity)
  add_test(NAME matrix_${m}_valid
    COMMAND $<TARGET_FILE:liquefy> matrix ${PROJECT_SOURCE_DIR}/scenarios/matrices/${m}.ini --list
            --out ${PROJECT_BINARY_DIR}/matrix-tests/${m}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(matrix_${m}_valid PROPERTIES LABELS matrix)
endforeach()
# The matrix plots on a tiny matrix (needs python3-numpy/matplotlib: setup-deps).
add_test(NAME plot_matrix
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-plot-matrix.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/plot-matrix-test)
set_tests_properties(plot_matrix PROPERTIES SKIP_RETURN_CODE 77 LABELS matrix)
# tools/paper-claims: every verdict of the claim-by-claim table on constructed matrices (issue 13).
add_test(NAME paper_claims
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check-paper-claims.py ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/paper-claims-test)
set_tests_properties(paper_claims PROPERTIES LABELS matrix)
# tools/paper-claims --claims / --long: the DPP claims with packings as replicas, each verdict both
# ways, the presets table, pending cells, refusals (issue 28).
add_test(NAME paper_claims_replicas
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check-paper-claims-replicas.py ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/paper-claims-replicas-test)
set_tests_properties(paper_claims_replicas PROPERTIES LABELS matrix)
# tools/settling-rows: the row means of a constructed run's profiles against Eq. 22 and Darcy.
add_test(NAME settling_rows
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check-settling-rows.py ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/settling-rows-test)
add_test(NAME docs_paper_claims_current
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-paper-claims-current.sh ${PROJECT_SOURCE_DIR})
# SIGTERM / SIGINT stop a run with its outputs and an "interrupted" summary (issue 12).
add_test(NAME run_interrupt COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-interrupt.sh $<TARGET_FILE:liquefy>
         ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/interrupt-test)
# Checkpoints and resume: SIGKILL per fluid model, SIGTERM, refusals (outputs byte for byte).
add_test(NAME run_resume COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-resume.sh $<TARGET_FILE:liquefy>
         ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/resume-test)
# A disk that fills up during a run: a summary with its status, CSVs cut to whole rows (root).
# Issue 27: --force replaces only run folders, outputs stay inside the run folder, titles
# round-trip through kill and resume, a failed set-up leaves a status.
add_test(NAME run_folder_safety COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-safety.sh $<TARGET_FILE:liquefy>
         ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/safety-test)
add_test(NAME full_disk COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-full-disk.sh $<TARGET_FILE:liquefy>
         ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/full-disk-test)
set_tests_properties(full_disk PROPERTIES SKIP_RETURN_CODE 77)
# The shipped presets apply to the case they were measured on and warn outside it.
add_test(NAME presets COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-presets.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR})
# docs/speed-accuracy.md's two plot commands, on the matrices the suite ran above.
set_tests_properties(matrix_accuracy-restitution PROPERTIES FIXTURES_SETUP restitution_runs)
set_tests_properties(matrix_stability-verlet PROPERTIES FIXTURES_SETUP verlet_runs)
add_test(NAME speed_accuracy_plots
  COMMAND sh -c "/usr/bin/python3 -c 'import numpy, matplotlib' 2>/dev/null || exit 77; tools/plot-matrix '${PROJECT_BINARY_DIR}/matrix-tests/accuracy-restitution' --y collision.restitution --x dt --lines velocity --logx && tools/plot-matrix '${PROJECT_BINARY_DIR}/matrix-tests/stability-verlet' --y compaction.ke_max_j --x f --lines case --logy"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(speed_accuracy_plots PROPERTIES SKIP_RETURN_CODE 77 LABELS matrix
                     FIXTURES_REQUIRED "restitution_runs;verlet_runs")
# Speed against accuracy on a tiny one-knob-at-a-time matrix (tools/work-precision).
add_test(NAME work_precision
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-work-precision.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/work-precision-test)
set_tests_properties(work_precision PROPERTIES SKIP_RETURN_CODE 77 LABELS matrix)

# The SDK: install, build examples/out-of-tree-plugin against it, run the user's laws (label sdk).
add_test(NAME sdk_out_of_tree
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-sdk.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/sdk-test)
set_tests_properties(sdk_out_of_tree PROPERTIES LABELS sdk)

# The plugin guide's code blocks are regions of examples/out-of-tree-plugin (built by sdk_out_of_tree).
add_test(NAME docs_snippets
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check-doc-snippets.py ${PROJECT_SOURCE_DIR} docs/plugin-guide.md)

# Every command the README and docs show, run short (or validated), so the docs follow the CLI.
add_test(NAME docs_commands
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check-doc-commands.py ${PROJECT_SOURCE_DIR}
          $<TARGET_FILE:liquefy> ${PROJECT_BINARY_DIR}/doc-commands
          README.md docs/user-guide.md docs/plugin-guide.md docs/validation.md docs/performance.md docs/speed-accuracy.md)

# The input fuzzer: a bounded, seeded sample of one-key mutations of the demo, 12 cases of each
# other kind (scenario text, special files, packings, matrices, --force, kill and resume) and
# every regression it ever found (tests/fuzz/regressions*.txt); none may crash, exit 3, hang,
# write outside its run folder, leave a folder without a status, disagree with check, or give an
# error naming no file or key; the first 40 that check accepts also run 0.2 ms (a summary with a
# status, whole CSV rows).
add_test(NAME fuzz_scenarios
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz-scenarios.py $<TARGET_FILE:liquefy>
          ${PROJECT_SOURCE_DIR}/scenarios/demo.ini ${PROJECT_BINARY_DIR}/fuzz --count 300 --seed 7
          --regressions ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions.txt --runs 40
          --file-regressions ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions-files.txt --cases 12)
set_tests_properties(fuzz_scenarios PROPERTIES TIMEOUT 900)

# The DEM benchmarks (bench/), run tiny so that the commands docs/performance.md shows keep
# working; their figures are not checked here (speed is measured by the benchmarks themselves).
# dem-throughput needs the LAMMPS peer's settled bed beside the checkout (../shared).
add_test(NAME bench_smoke
  COMMAND sh -c "if [ -f ../shared/peers/lammps/settled-positions.txt ]; then bench/dem-throughput --no-lammps --steps 300 --repeats 1 --threads 1,auto --cli $<TARGET_FILE:liquefy> --build again=$<TARGET_FILE:liquefy> --build-threads 1,auto --out ${PROJECT_BINARY_DIR}/bench-smoke/throughput.json; else echo 'no ../shared/peers/lammps: dem-throughput not run'; fi && bench/dem-scaling --steps 100 --repeats 1 --sizes demo,1,4 --threads auto --out ${PROJECT_BINARY_DIR}/bench-smoke/scaling.json --plot ${PROJECT_BINARY_DIR}/bench-smoke/scaling.png && test -s ${PROJECT_BINARY_DIR}/bench-smoke/scaling.png"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
