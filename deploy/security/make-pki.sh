#!/usr/bin/env bash
# deploy/security/make-pki.sh DIR [DAYS]
# Creates everything qcar's secure mode (qcar run --secure DIR) needs, with
# openssl:
#   identity_ca.pem/.key, permissions_ca.pem/.key    the two CAs
#   <role>.pem/.key                                    one identity per role
#   governance.p7s                                     signed governance
#   permissions_<role>.p7s                             signed permissions
# for the roles orchestrator, plant, controller, actuator and link, and for
# qcar watch --secure (identity watcher, which may only read). The
# permissions let each role publish only its own topics: only the
# controller force commands, only the actuator applied forces, only the
# orchestrator grants and the run configuration. Everything is
# authenticated, access-controlled and encrypted.
# To add a host, copy DIR (or the CAs, the governance and the files of the
# roles it runs) to it; see the README, "Secure mode".
set -euo pipefail
dir=${1:?usage: make-pki.sh DIR [DAYS]}
days=${2:-365}
mkdir -p "$dir"
cd "$dir"
subject() { echo "/C=DE/O=qcar/CN=$1"; }
# The permissions name each subject as the certificate spells it (RFC 4514 order, no spaces).
dn() { echo "CN=$1,O=qcar,C=DE"; }

for ca in identity_ca permissions_ca; do
  [ -e "$ca.pem" ] && continue
  openssl req -x509 -newkey rsa:2048 -nodes -keyout "$ca.key" -out "$ca.pem" -days "$days" \
    -subj "$(subject "qcar $ca")" 2> /dev/null
done

roles=(orchestrator plant controller actuator link watcher)
for role in "${roles[@]}"; do
  [ -e "$role.pem" ] && continue
  openssl req -newkey rsa:2048 -nodes -keyout "$role.key" -out "$role.csr" -subj "$(subject "qcar-$role")" 2> /dev/null
  openssl x509 -req -in "$role.csr" -CA identity_ca.pem -CAkey identity_ca.key -CAcreateserial \
    -out "$role.pem" -days "$days" 2> /dev/null
  rm -f "$role.csr"
done

cat > governance.xml <<'XML'
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML

# Topics each role publishes and subscribes to (docs/protocol.md).
declare -A publishes=(
  [orchestrator]="qcar_run_config qcar_progress qcar_live qcar_grant_plant qcar_grant_controller qcar_grant_actuator qcar_grant_sensor_link qcar_grant_command_link qcar_grants_plant qcar_grants_controller qcar_grants_actuator"
  [plant]="qcar_sensor qcar_road_preview qcar_records_plant qcar_status"
  [controller]="qcar_force_command qcar_records_controller qcar_status"
  [actuator]="qcar_applied_force qcar_records_actuator qcar_status"
  [link]="qcar_sensor_delivered qcar_force_command_delivered qcar_status"
  [watcher]="")
declare -A subscribes=(
  [orchestrator]="qcar_run_config qcar_status qcar_sensor qcar_force_command qcar_applied_force qcar_records_plant qcar_records_controller qcar_records_actuator"
  [plant]="qcar_run_config qcar_status qcar_progress qcar_grant_plant qcar_grants_plant qcar_applied_force qcar_records_actuator"
  [controller]="qcar_run_config qcar_status qcar_progress qcar_grant_controller qcar_grants_controller qcar_sensor qcar_sensor_delivered qcar_road_preview qcar_records_plant"
  [actuator]="qcar_run_config qcar_status qcar_progress qcar_grant_actuator qcar_grants_actuator qcar_force_command qcar_force_command_delivered qcar_records_controller"
  [link]="qcar_run_config qcar_status qcar_progress qcar_grant_sensor_link qcar_grant_command_link qcar_sensor qcar_force_command"
  [watcher]="qcar_run_config qcar_progress qcar_status qcar_live")
# (qcar_run_config for the orchestrator: it looks for another run under its
# name; qcar_status for every role: participants match each other by the
# GUIDs in the statuses; qcar_progress for every participant: when the
# orchestrator aborts a run, its last progress says why; its producer's
# records topic for every component: the blocks of its inputs come there.)
# rule publish|subscribe TOPICS: the allow rule's part, none for no topics.
rule() {
  [ -n "$2" ] || return 0
  printf '        <%s>\n          <topics>\n' "$1"
  for t in $2; do printf '            <topic>%s</topic>\n' "$t"; done
  printf '          </topics>\n          <partitions><partition>*</partition></partitions>\n        </%s>\n' "$1"
}
not_before=$(date -u +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
for role in "${roles[@]}"; do
  cat > "permissions_$role.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="qcar_$role">
      <subject_name>$(dn "qcar-$role")</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
$(rule publish "${publishes[$role]}")
$(rule subscribe "${subscribes[$role]}")
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
done

sign() { openssl smime -sign -in "$1" -text -out "$2" -signer permissions_ca.pem -inkey permissions_ca.key; }
sign governance.xml governance.p7s
for role in "${roles[@]}"; do sign "permissions_$role.xml" "permissions_$role.p7s"; done
chmod 600 ./*.key
echo "qcar PKI in $dir: CAs, identities and signed permissions for ${roles[*]}"
