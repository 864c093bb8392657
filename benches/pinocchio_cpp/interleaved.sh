#!/bin/sh
# gaintune and Pinocchio's C++ interleaved in one process (interleaved.rs): builds
# pinbench.cpp as a shared library like run.sh builds bench.cpp, builds
# interleaved.rs as a temporary example linked against it, runs it, removes it.
# Usage: benches/pinocchio_cpp/interleaved.sh [rounds, default 3000]
set -e
cd "$(dirname "$0")"
python3 emit_model.py ../../tests/fixtures/arm6.urdf > /tmp/arm6_model.inc
P=$(python3 -c "import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), '..', 'cmeel.prefix'))")
g++ -shared -fPIC -O3 -march=native -DNDEBUG -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DBOOST_FUSION_INVOKE_FUNCTION_OBJECT_MAX_ARITY=12 -DBOOST_FUSION_INVOKE_PROCEDURE_MAX_ARITY=12 pinbench.cpp -o /tmp/libpinbench.so \
  -I"$P/include" -I/usr/include/eigen3 -I"$P/include/urdfdom" -L"$P/lib" \
  -lpinocchio_default -Wl,-rpath,"$P/lib"
cd ../..
cp benches/pinocchio_cpp/interleaved.rs examples/pinocchio_interleaved.rs
trap 'rm -f examples/pinocchio_interleaved.rs' EXIT
cargo rustc --release --example pinocchio_interleaved -- -L /tmp -l dylib=pinbench -C link-arg=-Wl,-rpath,/tmp
"${CARGO_TARGET_DIR:-target}/release/examples/pinocchio_interleaved" "$@"
