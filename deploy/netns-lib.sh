# Sourced by the multi-host scripts: test hosts in network namespaces.
#   netns_up          creates hosts orch, plant, ctrl and act (10.231.7.1-4/24),
#                     each joined by a veth pair to a bridge in a fifth namespace
#   in_host HOST CMD  runs CMD in HOST's namespace on the multi-host DDS configuration
#   netns_down        kills what was started with track_pid and removes everything
# The addresses exist only inside these namespaces. Needs root.
netns_tag="q$$"
netns_hosts=(orch plant ctrl act)
declare -A addr=([orch]=10.231.7.1 [plant]=10.231.7.2 [ctrl]=10.231.7.3 [act]=10.231.7.4)
netns_pids=()

track_pid() { netns_pids+=("$1"); }

netns_down() {
  for p in "${netns_pids[@]}"; do kill "$p" 2>/dev/null || true; done
  [ ${#netns_pids[@]} -eq 0 ] || sleep 0.3  # a moment to exit cleanly; then no mercy
  for p in "${netns_pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  # A tracked pid is in_host's subshell: whatever it started may outlive it
  # (a process left in a deleted namespace keeps running), so kill every
  # process still inside the hosts.
  local h
  for h in "${netns_hosts[@]}" sw; do
    ip netns pids "${netns_tag}${h}" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
  done
  for h in "${netns_hosts[@]}" sw; do ip netns del "${netns_tag}${h}" 2>/dev/null || true; done
}

netns_up() {
  trap netns_down EXIT
  ip netns add "${netns_tag}sw"
  ip -n "${netns_tag}sw" link add br0 type bridge
  ip -n "${netns_tag}sw" link set br0 up
  for h in "${netns_hosts[@]}"; do
    local ns="${netns_tag}${h}"
    ip netns add "$ns"
    ip link add "${netns_tag}${h}0" type veth peer name "${netns_tag}${h}1"
    ip link set "${netns_tag}${h}0" netns "$ns"
    ip link set "${netns_tag}${h}1" netns "${netns_tag}sw"
    ip -n "${netns_tag}sw" link set "${netns_tag}${h}1" master br0 up
    ip -n "$ns" addr add "${addr[$h]}/24" dev "${netns_tag}${h}0"
    ip -n "$ns" link set "${netns_tag}${h}0" up
    ip -n "$ns" link set lo up
  done
}

in_host() {
  local h=$1; shift
  ip netns exec "${netns_tag}${h}" env QCAR_DDS_CONFIG="$source_dir/deploy/cyclonedds-multihost.xml" \
    QCAR_DDS_INTERFACE="${netns_tag}${h}0" QCAR_PEER_1="${addr[orch]}" QCAR_PEER_2="${addr[plant]}" \
    QCAR_PEER_3="${addr[ctrl]}" QCAR_PEER_4="${addr[act]}" "$@"
}
