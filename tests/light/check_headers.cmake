# The public umbrella header must stay light: compile a consumer TU that includes it and fail if
# any CGAL, Boost, GMP/MPFR/MPFI or TBB header is pulled in (cmake -DCXX=... -DROOT=... -P).
execute_process(
  COMMAND ${CXX} -std=c++20 -fsyntax-only -H -I${ROOT}/include ${ROOT}/tests/light/consumer.cpp
  RESULT_VARIABLE rc ERROR_VARIABLE includes OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "consumer.cpp does not compile against include/ alone:\n${includes}")
endif()
string(REGEX MATCHALL "[^\n]*(CGAL|boost|gmp|mpfr|mpfi|tbb|oneapi|nlohmann)[^\n]*" heavy "${includes}")
if(heavy)
  message(FATAL_ERROR "the umbrella header pulls in heavy headers:\n${heavy}")
endif()
string(REGEX MATCHALL "\n\\.+ " all "\n${includes}")
list(LENGTH all count)
message(STATUS "fdml/fdml.hpp: ${count} headers included, none from CGAL, Boost, GMP/MPFR, TBB or nlohmann")
