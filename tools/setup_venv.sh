#!/usr/bin/env bash
# Build or refresh the project venv (.venv) — what `make setup` runs. Idempotent and quick when
# nothing changed. Steps, each keyed on a hash of its inputs (stored under .venv/.setup/):
#   venv        python -m venv + pip install of requirements*.txt with constraints.txt
#               (inputs changed -> the venv is recreated from scratch)
#   fixup       tools/fix_ros_wheels.py: rewrite the wheels' hard-coded build prefix (fix-up A)
#   interfaces  cmake configure/build/install of pr_robot_msgs_py (rosidl) into the venv
#   packages    the seven ament_python packages (PKGS) installed editable in one pip command, pip check
#   bytecode    compileall of the venv's site-packages and the packages (pip ran --no-compile)
#   smoke       a fresh interpreter with no ROS env vars imports rclpy and pr_robot_msgs
# The marker .venv/.setup/ok (the overall key) is written last and removed before any step runs,
# so a failed or interrupted run never leaves a venv that the make targets take as good.
# `tools/setup_venv.sh --check` only reports whether .venv is good (exit 0) or which steps are
# out of date (exit 1). Environment: PYTHON (default python3.11), SETUP_JOBS (default: cores).
set -euo pipefail

cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
STATE=$VENV/.setup
LOGS=$ROOT/build/setup-logs
BUILD_MSGS=$ROOT/build/pr_robot_msgs
PYTHON=${PYTHON:-python3.11}
JOBS=${SETUP_JOBS:-$(nproc 2>/dev/null || echo 2)}
PKGS=(pr_robot_model pr_robot_runtime pr_robot_sim pr_robot_planner pr_robot_control pr_robot_bag pr_robot_bringup)

hash_files() {  # hash_files FILE...: one sha256 over the names and contents of the files
    local f
    for f in "$@"; do printf '%s\n' "$f"; cat "$f"; done | sha256sum | cut -c1-64
}
hash_text() { printf '%s' "$1" | sha256sum | cut -c1-64; }

py_id=$("$PYTHON" -c 'import platform, sys; print(sys.version.split()[0], platform.machine())') \
    || { echo "make setup: FAILED at step 'python': '$PYTHON' does not run" >&2; exit 1; }
case $py_id in
    3.11.*' x86_64') ;;
    *) echo "make setup: FAILED at step 'python': need CPython 3.11 on x86_64 (the ros-* wheels" \
            "are cp311-manylinux_2_28_x86_64); '$PYTHON' is $py_id" >&2; exit 1 ;;
esac

mapfile -t msg_files < <(ls pr_robot_msgs_py/CMakeLists.txt pr_robot_msgs_py/package.xml \
    pr_robot_msgs_py/msg/*.msg pr_robot_msgs_py/srv/*.srv pr_robot_msgs_py/action/*.action)
mapfile -t pkg_files < <(for p in "${PKGS[@]}"; do
    printf '%s\n' "$p/setup.py" "$p/setup.cfg" "$p/package.xml" "$p/resource/$p"; done)

# Bump a step's recipe version when its commands below change in a way that needs a rerun
# (editing this script does not by itself invalidate a good venv).
RECIPE_VENV=1
RECIPE_FIXUP=1
RECIPE_INTERFACES=1
RECIPE_PACKAGES=6
RECIPE_BYTECODE=1
key_venv=$(hash_text "$RECIPE_VENV $py_id $(hash_files constraints.txt requirements*.txt)")
key_fixup=$(hash_text "$RECIPE_FIXUP $key_venv $(hash_files tools/fix_ros_wheels.py)")
key_interfaces=$(hash_text "$RECIPE_INTERFACES $key_fixup $(hash_files "${msg_files[@]}")")
key_packages=$(hash_text "$RECIPE_PACKAGES $key_interfaces $(hash_files "${pkg_files[@]}")")
key_bytecode=$(hash_text "$RECIPE_BYTECODE $key_packages")
key_ok=$key_bytecode

elapsed() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }
stored() { cat "$STATE/$1" 2>/dev/null || true; }

up_to_date() { [[ -x $VENV/bin/python && "$(stored ok)" == "$key_ok" ]]; }

if [[ ${1:-} == --check ]]; then  # report only: exit 0 if .venv is good for this checkout
    if up_to_date; then echo 'make setup: .venv is up to date'; exit 0; fi
    for s in venv fixup interfaces packages bytecode; do
        want_var=key_$s
        [[ "$(stored "$s")" == "${!want_var}" ]] || echo "make setup: step '$s' is out of date"
    done
    echo 'make setup: .venv is not marked good' >&2
    exit 1
fi

if up_to_date; then
    echo 'make setup: .venv is up to date'
    exit 0
fi

# One set-up at a time per checkout (parallel `make test` runs would otherwise build the same
# venv twice at once); the one that waited finds the venv good and returns.
mkdir -p "$LOGS"
exec 9> "$ROOT/build/.setup.lock"
if ! flock -n 9; then
    echo 'make setup: another make setup is running in this checkout; waiting for it'
    flock 9
fi
if up_to_date; then
    echo 'make setup: .venv is up to date'
    exit 0
fi
step=''
step_log=''
t_all=$EPOCHREALTIME
on_error() {
    local rc=$?
    echo "make setup: FAILED at step '$step' (exit $rc); last lines of $step_log:" >&2
    [[ -f $step_log ]] && tail -n 40 "$step_log" >&2
    echo "make setup: FAILED at step '$step'; .venv is not marked good (rerun make setup)" >&2
    exit "$rc"
}
trap on_error ERR

begin() {  # begin STEP: announce, open its log
    step=$1
    step_log=$LOGS/$1.log
    : > "$step_log"
    t_step=$EPOCHREALTIME
    printf 'make setup: %-10s ... ' "$step"
}
done_step() {  # done_step KEY: record the step's key, print its time
    printf '%s\n' "$1" > "$STATE/$step"
    echo "ok ($(elapsed "$t_step") s)"
}

# Whatever happens below, the venv is not good until the end.
rm -f "$STATE/ok"

if [[ ! -x $VENV/bin/python || "$(stored venv)" != "$key_venv" ]]; then
    begin venv
    rm -rf "$VENV" "$BUILD_MSGS"
    "$PYTHON" -m venv "$VENV" >> "$step_log" 2>&1
    mkdir -p "$STATE"
    # colcon must not crawl into the venv when the repo is used as a workspace.
    touch "$VENV/COLCON_IGNORE"
    # --no-compile: bytecode is written on first import instead; halves pip's CPU time here.
    "$VENV/bin/python" -m pip install --no-input --progress-bar off --no-compile \
        -c constraints.txt -r requirements-ros.txt -r requirements.txt -r requirements-dev.txt \
        >> "$step_log" 2>&1
    done_step "$key_venv"
fi

if [[ "$(stored fixup)" != "$key_fixup" ]]; then
    begin fixup
    "$VENV/bin/python" tools/fix_ros_wheels.py >> "$step_log" 2>&1
    "$VENV/bin/python" tools/fix_ros_wheels.py --check >> "$step_log" 2>&1
    done_step "$key_fixup"
fi

if [[ "$(stored interfaces)" != "$key_interfaces" ]]; then
    begin interfaces
    # The previous install stays usable until the new one overwrites it; afterwards, files only
    # the previous install had (a deleted .msg) are removed.
    old_manifest=$STATE/interfaces.manifest
    if [[ -f $BUILD_MSGS/install_manifest.txt ]]; then
        cp "$BUILD_MSGS/install_manifest.txt" "$old_manifest"
    fi
    rm -rf "$BUILD_MSGS"
    mkdir -p "$ROOT/build"
    touch "$ROOT/build/COLCON_IGNORE"
    # -O1: the generated typesupport code builds in ~30 s instead of ~50 s at -O2 (2 cores).
    "$VENV/bin/python" -c 'pass'  # the bootstrapper is in place before cmake runs python
    cmake -S pr_robot_msgs_py -B "$BUILD_MSGS" -DCMAKE_BUILD_TYPE=Release \
        -DCMAKE_C_FLAGS_RELEASE='-O1 -DNDEBUG' -DCMAKE_CXX_FLAGS_RELEASE='-O1 -DNDEBUG' \
        -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
        -DPython3_EXECUTABLE="$VENV/bin/python3" -DBUILD_TESTING=OFF >> "$step_log" 2>&1
    cmake --build "$BUILD_MSGS" -j "$JOBS" >> "$step_log" 2>&1
    cmake --install "$BUILD_MSGS" >> "$step_log" 2>&1
    if [[ -f $old_manifest ]]; then
        while IFS= read -r f; do
            if [[ $f == "$VENV"/* ]]; then rm -f -- "$f"; fi
        done < <(sort "$old_manifest" | comm -23 - <(sort "$BUILD_MSGS/install_manifest.txt"))
        rm -f "$old_manifest"
    fi
    done_step "$key_interfaces"
fi

if [[ "$(stored packages)" != "$key_packages" ]]; then
    begin packages
    editable=()
    for p in "${PKGS[@]}"; do editable+=(-e "./$p"); done
    # Uninstall first: a console script that moved from one package to another (issue 12's
    # layout: pr_record, pr-robot) would otherwise be deleted by the old package's uninstall.
    "$VENV/bin/python" -m pip uninstall --no-input -y "${PKGS[@]}" >> "$step_log" 2>&1 || true
    # --use-pep517: PEP 660 editable installs, so the console scripts land in .venv/bin (the
    # legacy `setup.py develop` path would follow setup.cfg's script_dir to .venv/lib/<pkg>).
    "$VENV/bin/python" -m pip install --no-input --progress-bar off --no-build-isolation \
        --use-pep517 -c constraints.txt "${editable[@]}" >> "$step_log" 2>&1
    "$VENV/bin/python" -m pip check >> "$step_log" 2>&1
    done_step "$key_packages"
fi

if [[ "$(stored bytecode)" != "$key_bytecode" ]]; then
    begin bytecode
    # pip installs with --no-compile (above), counting on Python to write the bytecode at the
    # first import; with PYTHONDONTWRITEBYTECODE set (CI, this project's machines) it never
    # does, and every process compiled numpy, scipy and numba from source at each start: 2-5 s
    # per node, most of `pr-robot launch`'s start-up (issue 15). compileall writes it anyway;
    # a file that does not compile (a package's py2-only test data) stays source, as before.
    "$VENV/bin/python" -m compileall -q -j "$JOBS" "$VENV"/lib/python3.11/site-packages \
        "${PKGS[@]}" >> "$step_log" 2>&1 \
        || echo 'some files did not compile; they are imported from source' >> "$step_log"
    done_step "$key_bytecode"
fi

begin smoke
(cd / && env -u LD_LIBRARY_PATH -u PYTHONPATH -u AMENT_PREFIX_PATH -u ROS_DOMAIN_ID \
    -u _ROS_WHEELS_BOOTSTRAP_COMPLETE "$VENV/bin/python" -c '
import rclpy, std_srvs.srv, sensor_msgs.msg, rosgraph_msgs.msg
import pr_robot_msgs.msg, pr_robot_msgs.srv, pr_robot_msgs.action
import pr_robot_model, pr_robot_runtime, pr_robot_sim, pr_robot_planner, pr_robot_control, pr_robot_bag, pr_robot_bringup
print("imports ok")') >> "$step_log" 2>&1
# Every console script the three packages declare is on the venv's PATH (.venv/bin).
"$VENV/bin/python" - "${PKGS[@]}" >> "$step_log" 2>&1 <<'PY'
import importlib.metadata as md, os, sys
bin_dir = os.path.dirname(sys.executable)
names = [ep.name for pkg in sys.argv[1:]
         for ep in md.distribution(pkg).entry_points if ep.group == 'console_scripts']
missing = [n for n in names if not os.access(os.path.join(bin_dir, n), os.X_OK)]
print('console scripts:', ' '.join(names))
sys.exit(f'missing console scripts in {bin_dir}: {missing}' if missing or not names else 0)
PY
printf 'ok\n'

trap - ERR
printf '%s\n' "$key_ok" > "$STATE/ok"
echo "make setup: done in $(elapsed "$t_all") s"
