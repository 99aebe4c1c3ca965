#!/usr/bin/env bash
# Installs the Debian packages qcar needs, in one of two sets:
#   deploy/install-deps.sh paper   building qcar and running the paper
#   deploy/install-deps.sh test    that, the figures of `qcar report` and the test tools (the default)
#   deploy/install-deps.sh SET --list   prints the set's packages and installs nothing
# Idempotent: packages already present are left alone. The build skips what
# the paper set lacks (the suites, the benchmarks, the Fast DDS examples,
# qcar-netdelay) and says so when it configures.
set -euo pipefail

usage() { sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; }
set_name=test list=0
for arg in "$@"; do
  case $arg in
    paper | test) set_name=$arg ;;
    --list) list=1 ;;
    -h | --help) usage; exit 0 ;;
    *) echo "deploy/install-deps.sh: unknown argument '$arg' (a set, paper or test, and --list)" >&2; exit 2 ;;
  esac
done

# Building (idlc is in cyclonedds-tools) and running, with the stability
# analysis (libspectra-dev), the live view (cpp-httplib, dygraphs) and the
# paper's HTML page (python3-numpy: 2 packages, 5 MB more).
# libsundials-dev brings most of the weight (MPI, PETSc, hypre: about 135
# packages), and Debian has no lighter CVODE.
paper=(
  build-essential cmake pkg-config
  cyclonedds-dev cyclonedds-tools
  libeigen3-dev libsundials-dev libspectra-dev
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  libcpp-httplib-dev libjs-dygraphs python3 python3-numpy
)
# The PNG figures of `qcar report` (matplotlib: about 47 packages), the
# suites and benchmarks, the browser the live view's tests load it in,
# Fast DDS interop, the network-delay tools (qcar-netdelay, namespaces,
# captures), the fuzzers, secure runs' PKI, load, sweeps on GNU parallel
# and Slurm.
test_tools=(
  python3-matplotlib chromium curl
  git libgtest-dev libgmock-dev libbenchmark-dev
  libfastrtps-dev libfastcdr-dev
  iproute2 tcpdump iptables libnetfilter-queue-dev
  clang libclang-rt-dev openssl
  stress-ng time
  parallel slurm-wlm munge
)
packages=("${paper[@]}")
[ "$set_name" = paper ] || packages+=("${test_tools[@]}")

if [ "$list" = 1 ]; then
  printf '%s\n' "${packages[@]}"
  exit 0
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "deploy: all ${#packages[@]} packages of the $set_name set already installed"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "deploy: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
