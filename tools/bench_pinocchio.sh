#!/usr/bin/env bash
# Same-machine, same-moment reference for the forward-dynamics benchmark: Pinocchio (C++, -O3)
# crba + nonLinearEffects + LLT solve on RABBIT, next to `cargo bench --bench dynamics`.
# Needs: pip install pin==4.1.0 (headers and libraries) and apt-get install libeigen3-dev.
set -euo pipefail
cd "$(dirname "$0")"
P=$(python3 -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), "..", "cmeel.prefix"))' 2>/dev/null || true)
[ -d "$P/include/pinocchio" ] || P=$(python3 -c 'import sys; print(sys.prefix)')/lib/python3.11/site-packages/cmeel.prefix
g++ -O3 -DNDEBUG -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 \
  -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 bench_pinocchio.cpp -I"$P/include" -I/usr/include/eigen3 \
  -L"$P/lib" -lpinocchio_default -Wl,-rpath,"$P/lib" -o /tmp/bench_pinocchio
/tmp/bench_pinocchio
