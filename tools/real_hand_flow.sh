#!/usr/bin/env bash
# The real-hand flow of docs/real_hand.md, run here with `mcu_emulator` standing in for the board:
#
#   emulator on a pty -> calibrate on that port -> driver on it -> TEACH -> record an episode of
#   joint_states with recorder + teach -> episodes -> replay through the PID (tracking error)
#   -> train + policy (need camera images: only with simulator bags, see --sim-session)
#   -> DISARMED
#
# The commands are the ones of docs/real_hand.md with the port replaced by the emulator's pty
# link.  Where a person acts on the real hand (the wearer moving the fingers while `calibrate`
# records, the demonstration during `teach`, the keys in `teach`) this script acts instead:
# the emulator's `wearer` control request holds joints at the positions the script chooses
# (the emulated fingers follow them with a 30 ms lag, as a wearer's glove moves the real one).
#
# Usage: tools/real_hand_flow.sh [--out DIR] [--sim-session DIR|auto|none]
#   --out          output folder (default: output/real_hand_flow; replaced if this script made it)
#   --sim-session  a session folder of bags recorded in the simulator (they have camera
#                  images) to show `train` and `policy` on; `auto` (default) uses
#                  output/demo/bags/demo_session when `make demo` left it there, `none` skips.
# Every process started here is stopped on exit, also on failure or Ctrl-C.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/output/real_hand_flow"
SIM_SESSION=auto
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT="$2"; shift 2 ;;
    --sim-session) SIM_SESSION="$2"; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "real_hand_flow: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${HIRO_FLOW_DOMAIN_ID:-$((100 + $$ % 50))}"
export PYTHONUNBUFFERED=1
set +u  # env.sh / setup.bash read unset variables
# shellcheck disable=SC1091
source "$ROOT/env.sh"
set -u

T0=$EPOCHREALTIME
say() { printf '[flow %6.1fs] %s\n' "$(awk -v a="$T0" -v b="$EPOCHREALTIME" 'BEGIN{print b-a}')" "$*"; }
step() { printf '\n==== step %s\n' "$*"; }
fail() { echo "real_hand_flow: FAILED: $*" >&2; exit 1; }

if [ -e "$OUT" ] && [ ! -f "$OUT/.real_hand_flow" ] && [ -n "$(ls -A "$OUT" 2>/dev/null)" ]; then
  echo "real_hand_flow: $OUT exists and was not made by this script; not replacing it" >&2
  exit 2
fi
rm -rf "$OUT"
mkdir -p "$OUT/logs"
touch "$OUT/.real_hand_flow"
LINK="$OUT/hiro_mcu"             # on the real rig: /dev/ttyACM0 (or /dev/hiro_hand, see the doc)
CTL="$OUT/hiro_mcu.sock"
CAL="$OUT/hiro_calibration.yaml"
SESSION_DIR="$OUT/hiro_demos"
PIDS=()

cleanup() {
  local code=$?
  trap - EXIT INT TERM
  for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do
    local pid=${PIDS[i]}
    if kill -0 "$pid" 2>/dev/null; then
      kill -INT "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -KILL "$pid" 2>/dev/null || true
    fi
    wait "$pid" 2>/dev/null || true
  done
  [ "$code" -eq 0 ] || echo "real_hand_flow: stopped every process it started (exit $code); logs in $OUT/logs" >&2
  exit "$code"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# start NAME READY_REGEX TIMEOUT_S CMD...: run CMD in the background (log in logs/NAME.log),
# wait for READY_REGEX in its log.
start() {
  local name=$1 ready=$2 timeout=$3; shift 3
  local log="$OUT/logs/$name.log"
  "$@" >"$log" 2>&1 &
  local pid=$!
  PIDS+=("$pid")
  eval "PID_${name}=$pid"
  local end=$(( $(date +%s) + timeout ))
  until grep -Eq "$ready" "$log"; do
    kill -0 "$pid" 2>/dev/null || { cat "$log" >&2; fail "$name exited before it was ready"; }
    [ "$(date +%s)" -lt "$end" ] || { cat "$log" >&2; fail "$name not ready within ${timeout} s"; }
    sleep 0.1
  done
  say "$name running (pid $pid, log logs/$name.log)"
}

stop() {  # stop NAME: SIGINT (the nodes' clean shutdown), wait, report the exit code
  local name=$1 pid_var="PID_$1" code=0
  local pid=${!pid_var}
  kill -INT "$pid" 2>/dev/null || true
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && { kill -KILL "$pid"; say "$name did not stop on SIGINT: killed"; }
  wait "$pid" 2>/dev/null || code=$?
  say "stopped $name (exit code $code)"
}

# set_mode N: the driver's set_mode service without ros2cli (`hiro_driver set_mode`).
set_mode() {
  local names=(disarmed teach position pwm)
  hiro set_mode "${names[$1]}" --timeout 10
}

# ctl JSON: one control request to the emulator (a stand-in for the wearer's hand, faults, status)
ctl() { hiro mcu_emulator --control "$CTL" --ctl "$1"; }

say "ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery $ROS_AUTOMATIC_DISCOVERY_RANGE, output $OUT"

# ---------------------------------------------------------------------------------------------
step "1: the board -- here mcu_emulator on a pty (on the rig: the USB board, /dev/ttyACM0)"
start mcu_emulator 'mcu_emulator: ready' 30 \
  hiro mcu_emulator --link "$LINK" --control "$CTL" --seed 1
say "port: $LINK -> $(readlink "$LINK")"

# ---------------------------------------------------------------------------------------------
step "2: calibrate (driver stopped: calibrate opens the port itself)"
say "the scripted wearer holds each joint at rest, then moves it through its whole range"
# The wearer reacts to calibrate's per-joint prompt: rest for --rest-s, then lower..upper..rest.
WEARER_CAL='
import sys, time
import numpy as np
from hiro_driver.emulator import request
from hiro_driver.limits import default_limits
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES
ctl, rest_s, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
lim = default_limits()
def hold(q):
    request(ctl, {"cmd": "wearer", "positions": {n: float(v) for n, v in zip(JOINT_NAMES, q)}})
hold(np.zeros(len(JOINT_NAMES)))
for line in sys.stdin:
    print("    " + line.rstrip(), flush=True)
    if not line.startswith("calibrate: joint "):
        continue
    i = JOINT_INDEX[line.split()[2].rstrip(":")]
    t0 = time.monotonic()  # calibrate records rest from now on for rest_s, then the motion
    lo, hi = lim.lower[i], lim.upper[i]
    start, span = rest_s + 0.1, 0.75 * (seconds - 0.1)
    time.sleep(start)
    q = np.zeros(len(JOINT_NAMES))
    # rest -> upper (the first excursion is the positive direction), dwell -> lower, dwell -> rest
    while (u := (time.monotonic() - t0 - start) / span) < 1.0:
        q[i] = np.interp(u, [0.0, 0.2, 0.35, 0.6, 0.8, 1.0], [0.0, hi, hi, lo, lo, 0.0])
        hold(q)
        time.sleep(0.01)
    q[i] = 0.0
    hold(q)
request(ctl, {"cmd": "wearer", "positions": {}})
'
hiro calibrate --port "$LINK" --output "$CAL" --rest-s 0.3 --seconds 1.2 2>&1 \
  | python3 -c "$WEARER_CAL" "$CTL" 0.3 1.2 \
  || fail "calibrate failed (output above)"
python3 - "$CAL" <<'EOF'
import sys
import numpy as np
from hiro_driver.calibration import Calibration, default_calibration_path
new, ref = Calibration.load(sys.argv[1]), Calibration.load(default_calibration_path())
print(f"    calibration vs the emulator's potentiometer mounting: offset max |diff| "
      f"{np.max(np.abs(new.offset - ref.offset)):.1f} counts, scale max rel. diff "
      f"{np.max(np.abs(new.scale / ref.scale - 1)) * 100:.1f} %, signs "
      f"{'all equal' if np.array_equal(new.sign, ref.sign) else 'DIFFER'}")
EOF

# ---------------------------------------------------------------------------------------------
step "3: the driver on the port, with that calibration (starts DISARMED)"
# link_timeout_s 1.0 instead of 0.25: this machine's 2 cores are shared by several jobs, and a
# starved emulator misses 0.25 s of STATE often enough to drop the link (DISARMED, reconnect).
# On the rig keep the default (the board is not starved).
start driver 'DISARMED' 60 \
  hiro driver --ros-args -p port:="$LINK" -p calibration_file:="$CAL" -p link_timeout_s:=1.0

# ---------------------------------------------------------------------------------------------
step "4: TEACH (set_mode 1: motors off, the wearer moves the hand)"
set_mode 1 || fail "set_mode TEACH"

# ---------------------------------------------------------------------------------------------
step "5: record one episode (recorder + teach; no camera on the emulator)"
start recorder 'recorder ready' 60 \
  hiro recorder --ros-args -p output_dir:="$SESSION_DIR" -p session_name:=emulator_day1 \
  -p calibration_file:="$CAL"
# The demonstration: the scripted wearer closes every finger and opens it again (a power grasp).
WEARER_DEMO='
import sys, time
import numpy as np
from hiro_driver.emulator import request
from hiro_driver.limits import default_limits
from hiro_msgs_py.joints import JOINT_NAMES
import os
ctl, seconds, go = sys.argv[1], float(sys.argv[2]), sys.argv[3]
lim = default_limits()
goal = np.where(lim.lower < 0, 0.5 * lim.upper, 0.7 * lim.upper)  # rolls: half, flexion: 70 %
while not os.path.exists(go):                                   # started, waiting for its cue
    time.sleep(0.005)
t0 = time.monotonic()
while (t := time.monotonic() - t0) < seconds:
    s = 0.5 - 0.5 * np.cos(2 * np.pi * t / seconds)                # open -> closed -> open
    request(ctl, {"cmd": "wearer", "positions": {n: float(v) for n, v in zip(JOINT_NAMES, s * goal)}})
    time.sleep(0.02)
request(ctl, {"cmd": "wearer", "positions": {}})
'
# teach reads keys from stdin; with --num-episodes 1 --episode-time-s 4 it needs none: a pipe that
# stays open stands in for the keyboard.
set_mode 1 >/dev/null || fail "set_mode TEACH"   # again: a link loss would have DISARMED it
LOSSES_BEFORE=$(grep -c 'link lost' "$OUT/logs/driver.log" || true)
exec {KEYS}< <(sleep 60)
PIDS+=("$!")
say "teach: one 4 s episode, task cup, operator emulator; the wearer demonstrates"
# The wearer (started now, so that its start-up is over) demonstrates on its cue: when teach says
# the episode is recording (teach's own start-up takes a second or more), as a person would.
# (teach's lines are read straight from it, it flushes each: a filter such as tr in between would
# hold them in its buffer until teach exits.)
GO="$OUT/wearer_go"
rm -f "$GO"
python3 -c "$WEARER_DEMO" "$CTL" 4.0 "$GO" &
PID_wearer=$!
PIDS+=("$PID_wearer")
hiro teach --task cup --operator emulator --num-episodes 1 --episode-time-s 4 <&"$KEYS" \
  | while IFS= read -r line; do
      line=${line%$'\r'}
      printf '    %s\n' "$line"
      if [[ "$line" == "recording episode"* ]]; then touch "$GO"; fi
    done || fail "teach failed"
[ -f "$GO" ] || fail "teach never started the episode"
wait "$PID_wearer" || fail "the scripted wearer failed"
exec {KEYS}<&-
stop recorder
LOSSES=$(( $(grep -c 'link lost' "$OUT/logs/driver.log" || true) - LOSSES_BEFORE ))
if [ "$LOSSES" -gt 0 ]; then
  say "WARNING: the driver lost the board link $LOSSES time(s) while recording (CPU starvation?):"
  say "         it went DISARMED for that part of the episode; see logs/driver.log"
else
  say "the driver stayed in TEACH, link up, for the whole episode"
fi
BAG="$SESSION_DIR/emulator_day1/episode_0000"
[ -f "$BAG/metadata.yaml" ] || fail "no finalised bag at $BAG"
say "bag: $BAG"

# ---------------------------------------------------------------------------------------------
step "6: inspect the episodes"
hiro episodes "$SESSION_DIR/emulator_day1" | sed 's/^/    /' || fail "episodes failed"

# ---------------------------------------------------------------------------------------------
step "7: replay the episode through the PID (switches the driver to POSITION)"
LOSSES_BEFORE=$(grep -c 'link lost' "$OUT/logs/driver.log" || true)
hiro replay --ros-args -p bag:="$BAG" -p output:="$OUT/tracking.yaml" 2>&1 | sed 's/^/    /' \
  || fail "replay failed (output above)"
[ -f "$OUT/tracking.yaml" ] || fail "replay wrote no tracking error"
say "tracking error per joint: $OUT/tracking.yaml"
LOSSES=$(( $(grep -c 'link lost' "$OUT/logs/driver.log" || true) - LOSSES_BEFORE ))
[ "$LOSSES" -eq 0 ] || say "WARNING: $LOSSES link loss(es) during the replay: the errors above include DISARMED time"

# ---------------------------------------------------------------------------------------------
step "8: train"
if [ "$SIM_SESSION" = auto ]; then
  SIM_SESSION="$ROOT/output/demo/bags/demo_session"
  [ -d "$SIM_SESSION" ] || SIM_SESSION=none
fi
echo "    The emulator has no camera, so the episode above has no camera/image_raw: train needs"
echo "    images paired with joint states, and the policy needs a live camera. On the rig a USB"
echo "    camera node (apt: ros-jazzy-v4l2-camera) publishes camera/image_raw; see docs/real_hand.md."
CHECKPOINT=""
if [ "$SIM_SESSION" = none ]; then
  echo "    No simulator session given (--sim-session DIR, or run 'make demo' first): no training,"
  echo "    no policy; stopping the flow here."
else
  say "train on the simulator's bags in $SIM_SESSION (reduced: 1 epoch x 3 steps, shows the command)"
  hiro train --data "$SIM_SESSION" --out "$OUT/train" --epochs 1 --steps-per-epoch 3 \
    --batch-size 16 --threads 2 --val-fraction 0 --cache-dir "$OUT/cache" --no-progress 2>&1 \
    | sed 's/^/    /' || fail "train failed (output above)"
  [ -f "$OUT/train/best.pt" ] || fail "train wrote no checkpoint"
  CHECKPOINT="$OUT/train/best.pt"
fi

# ---------------------------------------------------------------------------------------------
step "9: policy (driver in POSITION)"
if [ -z "$CHECKPOINT" ]; then
  echo "    skipped: no checkpoint (see step 8)"
else
  set_mode 2 || fail "set_mode POSITION"
  start policy 'policy ready' 120 hiro policy --ros-args -p checkpoint:="$CHECKPOINT"
  # what the policy does without a camera: its /diagnostics and the joint_step it publishes
  python3 - <<'EOF'
import time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hiro_interfaces.msg import JointStep
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
rclpy.init()
node = rclpy.create_node("flow_policy_watch")
steps, last = [0], {}
node.create_subscription(JointStep, T.JOINT_STEP, lambda m: steps.__setitem__(0, steps[0] + 1),
                         Q.to_rclpy(Q.COMMAND_QOS))
def on_diag(msg):
    for st in msg.status:
        if "policy" in st.name:
            last.update({kv.key: kv.value for kv in st.values}, message=st.message)
node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, on_diag, Q.to_rclpy(Q.DIAGNOSTICS_QOS))
end = time.monotonic() + 4.0
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
print(f"    policy for 4 s without a camera: {steps[0]} joint_step messages; its /diagnostics: "
      f"state {last.get('state', '?')}, images_received {last.get('images_received', '?')}, "
      f"steps_published {last.get('steps_published', '?')}, message {last.get('message', '')!r}")
node.destroy_node()
rclpy.shutdown()
EOF
  stop policy
fi

# ---------------------------------------------------------------------------------------------
step "10: DISARM and stop the driver"
set_mode 0 || fail "set_mode DISARMED"
stop driver
python3 - "$CTL" "$OUT/board_status.json" <<'EOF'
import json, sys
from hiro_driver.emulator import request
st = request(sys.argv[1], {"cmd": "status"})
json.dump(st, open(sys.argv[2], "w"), indent=1)
pwm = st["last_pwm"] or []
print(f"    board after the driver stopped: mode {st['mode']}, last frame {st['last_frame_type']}, "
      f"last PWM max |duty| {max(map(abs, pwm), default=0.0):.3f}")
if st["mode"] != "DISARMED" or any(pwm):
    sys.exit("the board is not DISARMED with zero PWM")
EOF
stop mcu_emulator

say "done"
