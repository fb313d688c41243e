# Sourced before a docs block marked <!-- quick: ... --> (tests/test_docs.py, -m slow). The block's
# commands run as written, except that
#   - runs and benches that take minutes get their quick settings (the table below);
#   - a server (gui, emulator) is started in the background; the GUI is stopped with Ctrl-C once it
#     serves (tests/gui/test_gui.py drives it in chromium), an emulator at the end of the block;
#   - the real board (/dev/ttyUSB0, a deploy that plays without --port) is an SSC-32 emulator on a
#     pseudo-terminal, and a port the docs show as /dev/pts/N is the emulator's;
#   - pip does not install: it checks that the versions and extras it names are installed (the
#     suite's install step did).

_servers=()
_board=""

_stop_servers() {
  local rc=0 p
  for p in "${_servers[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  for p in "${_servers[@]}"; do wait "$p" || rc=$?; done
  return "$rc"
}
trap '_stop_servers || { echo "a server did not stop cleanly on Ctrl-C" >&2; exit 1; }' EXIT

_wait_for() {  # LOG PATTERN PID: until LOG has a line matching PATTERN; fail if PID ends first or after 120 s
  local _
  for _ in $(seq 600); do
    grep -qE "$2" "$1" && return 0
    kill -0 "$3" 2>/dev/null || { cat "$1" >&2; return 1; }
    sleep 0.2
  done
  cat "$1" >&2
  return 1
}

_emulator() {  # start an emulator, leave it running, say its port
  local log pid
  log=$(mktemp)
  command assistive-arm emulator "$@" >"$log" 2>&1 &
  pid=$!
  _servers+=("$pid")
  _wait_for "$log" '^/dev/pts/' "$pid"
  _board=$(grep -m1 '^/dev/pts/' "$log")
  echo "$_board"
}

_ports=()
_real_ports() {  # the arguments with /dev/ttyUSB0 and /dev/pts/N made the emulator's port (one is started if none runs)
  _ports=()
  local a
  for a in "$@"; do
    if [[ "$a" == /dev/ttyUSB0 || "$a" =~ ^/dev/pts/[0-9]+$ ]]; then
      [ -n "$_board" ] || _emulator --board ssc32 --quiet >/dev/null
      a=$_board
    fi
    _ports+=("$a")
  done
}

_gui() {  # serve until the URL is printed, then Ctrl-C: exit 0 and "GUI stopped"
  local log pid port rc=0
  log=$(mktemp)
  port=$(command python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  command assistive-arm gui "$@" --port "$port" >"$log" 2>&1 &
  pid=$!
  _wait_for "$log" 'GUI at http://' "$pid"
  grep -m1 'GUI at' "$log"
  kill -INT "$pid"
  wait "$pid" || rc=$?
  grep -q "GUI stopped" "$log" && [ "$rc" = 0 ] || { cat "$log" >&2; return 1; }
}

_has() {  # FLAG ARGS...: whether ARGS hold FLAG
  local f=$1 a
  shift
  for a in "$@"; do [ "$a" = "$f" ] && return 0; done
  return 1
}

assistive-arm() {
  local cmd=$1
  shift
  _real_ports "$@"
  set -- "${_ports[@]}"
  case "$cmd" in
    train | sweep | rl) _has --help "$@" || _has --resume "$@" || set -- "$@" --quick ;;  # a resumed run keeps its own
    deploy) _has --port "$@" || _has --dry-run "$@" || { _real_ports /dev/ttyUSB0; set -- "$@" --port "${_ports[0]}"; } ;;
  esac
  case "$cmd" in
    gui) _gui "$@" ;;
    emulator) _emulator "$@" ;;
    *) command assistive-arm "$cmd" "$@" ;;
  esac
}

python() {
  case "${1:-}" in
    training/moea_ffnn.py | bench/search.py | bench/moea_vs_rl.py | bench/ray_scaling.py | bench/render.py) command python "$@" --quick ;;
    bench/rollout.py) command python "$@" --P 20 --K 2 --steps 20 --repeats 1 --naive-seconds 0.2 ;;
    bench/quality.py) command python "$@" --heldout 20 ;;
    bench/scene.py) command python "$@" --seconds 0.2 ;;
    bench/search_loop.py) command python "$@" --quick --presets paper --seeds 0 ;;
    *) command python "$@" ;;
  esac
}

git() {  # `git worktree add DIR COMMIT` (the old code to compare with): DIR is this checkout
  if [ "${1:-}" = worktree ] && [ "${2:-}" = add ]; then
    ln -sfn "$PYTHONPATH" "$3"
  else
    command git "$@"
  fi
}

pip() {
  command python - "$@" <<'PY'
import re
import sys
from importlib import metadata

extras = [e for a in sys.argv[1:] for m in re.finditer(r"\.\[([^]]+)\]", a) for e in m[1].split(",")]
for pin in (a for a in sys.argv[1:] if "==" in a):  # e.g. torch==2.13.0: that version is the one installed
    name, version = pin.split("==")
    assert metadata.version(name).split("+")[0] == version, f"{name} {metadata.version(name)} is installed, not {version}"
declared = metadata.metadata("assistive_arm_gym").get_all("Provides-Extra") or []
for extra in extras:
    assert extra in declared, f"pip install names an extra the project does not declare: {extra}"
    for req in metadata.requires("assistive_arm_gym") or []:
        if re.search(rf"extra == ['\"]{extra}['\"]", req):
            metadata.version(re.match(r"[A-Za-z0-9_.-]+", req)[0])  # installed, or PackageNotFoundError
print(f"pip {' '.join(sys.argv[1:])}: installed already ({', '.join(extras) or 'the project'})")
PY
}
