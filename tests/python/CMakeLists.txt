# The Python client package (python/): its pytest suite against real servers on loopback, run from
# this checkout, and again after `pip install ./python` into a fresh venv (no package index).
# Debian's interpreter explicitly: a python3 earlier on PATH may lack Debian's modules.
set(RAPIDPLAN_SYSTEM_PYTHON /usr/bin/python3)
add_test(NAME python_package_test
         COMMAND ${RAPIDPLAN_SYSTEM_PYTHON} -m pytest -q -p no:cacheprovider
                 ${PROJECT_SOURCE_DIR}/python/tests)
add_test(NAME python_pip_install_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pip_install_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(python_package_test python_pip_install_test PROPERTIES
  ENVIRONMENT "RAPIDPLAN_SERVER_BINARY=$<TARGET_FILE:rapidplan-server>;PYTHONDONTWRITEBYTECODE=1"
  TIMEOUT 300 LABELS e2e)
