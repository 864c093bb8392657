#!/bin/sh
# Builds and runs bench.cpp against the pip package's Pinocchio (C++ headers and
# libraries in site-packages/cmeel.prefix) and Debian's Eigen 3.4.
set -e
cd "$(dirname "$0")"
python3 emit_model.py ../../tests/fixtures/arm6.urdf > /tmp/arm6_model.inc
P=$(python3 -c "import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), '..', 'cmeel.prefix'))")
g++ -O3 -march=native -DNDEBUG -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DBOOST_FUSION_INVOKE_FUNCTION_OBJECT_MAX_ARITY=12 -DBOOST_FUSION_INVOKE_PROCEDURE_MAX_ARITY=12 bench.cpp -o /tmp/pinocchio_bench \
  -I"$P/include" -I/usr/include/eigen3 -I"$P/include/urdfdom" -L"$P/lib" \
  -lpinocchio_default -Wl,-rpath,"$P/lib"
/tmp/pinocchio_bench
