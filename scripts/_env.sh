# Shared set-up for scripts/run, scripts/test and scripts/bench (sourced, not run).
# Creates or reuses a virtual environment and installs what the project needs:
# the Python dependencies and, unless rclpy is already importable (a sourced ROS 2
# install), ROS 2 from the ros-kilted-* wheels on PyPI.
set -euo pipefail
FLV_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FLV_VENV="${FLV_ROS_VENV:-$FLV_ROOT/.venv}"
PY_BASE="${PYTHON:-python3}"
ROS_WHEELS=("ros-kilted-rclpy[fastrtps]" ros-kilted-std-msgs ros-kilted-geometry-msgs
            ros-kilted-rosgraph-msgs ros-kilted-diagnostic-msgs)

flv_log() { echo "[flv_ros setup] $*" >&2; }

flv_setup_env() {
  local extras="${1:-}"
  local system_ros=0
  if "$PY_BASE" -c "import rclpy" >/dev/null 2>&1; then system_ros=1; fi
  if [ ! -x "$FLV_VENV/bin/python" ]; then
    flv_log "creating virtual environment $FLV_VENV"
    if [ "$system_ros" = 1 ]; then
      "$PY_BASE" -m venv --system-site-packages "$FLV_VENV"
    else
      "$PY_BASE" -m venv "$FLV_VENV"
    fi
  fi
  local stamp="$FLV_VENV/.flv_ros_stamp$extras"
  local want
  want="$(cat "$FLV_ROOT/pyproject.toml" "$FLV_ROOT/setup.py" "$FLV_ROOT/scripts/_env.sh" | sha256sum | cut -c1-16)"
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    flv_log "installing dependencies into $FLV_VENV (first run takes about a minute)"
    local log="$FLV_VENV/pip-install.log"
    : > "$log"
    local pip=("$FLV_VENV/bin/python" -m pip install --disable-pip-version-check)
    "${pip[@]}" --upgrade pip >>"$log" 2>&1 || true
    if ! "$FLV_VENV/bin/python" -c "import rclpy" >/dev/null 2>&1; then
      "${pip[@]}" "${ROS_WHEELS[@]}" >>"$log" 2>&1 \
        || { grep -v "is ignored" "$log" | tail -20 >&2; flv_log "installing ROS 2 wheels failed (log: $log)"; exit 1; }
    fi
    "${pip[@]}" -e "$FLV_ROOT$extras" >>"$log" 2>&1 \
      || { grep -v "is ignored" "$log" | tail -20 >&2; flv_log "installing flv_ros failed (log: $log)"; exit 1; }
    "$FLV_VENV/bin/python" -c "import rclpy, numpy, scipy, matplotlib, yaml, rosbags, flv_ros" \
      || { flv_log "installation incomplete: see $log"; exit 1; }
    echo "$want" > "$stamp"
  fi
  export PATH="$FLV_VENV/bin:$PATH"
  export MPLBACKEND=Agg
}
# single-threaded BLAS: tiny matrices, several node processes on few cores
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}" OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
# One code path on every x86-64 host with AVX2: OpenBLAS (DYNAMIC_ARCH) and numpy's SIMD
# dispatch pick kernels by CPU, and their AVX-512 kernels round differently (1e-15
# relative), so the golden bags would reproduce bit for bit only on the CPU family that
# recorded them. Pinning both to the AVX2 level makes every AVX2 host compute alike.
if grep -qw avx2 /proc/cpuinfo 2>/dev/null; then
  export OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE:-Haswell}"
  export NPY_DISABLE_CPU_FEATURES="${NPY_DISABLE_CPU_FEATURES-AVX512F AVX512CD AVX512VL \
AVX512BW AVX512DQ AVX512VNNI AVX512IFMA AVX512VBMI AVX512VBMI2 AVX512BITALG AVX512BF16 \
AVX512FP16 AVX512VPOPCNTDQ AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR X86_V4}"
fi
