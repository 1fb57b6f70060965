#!/usr/bin/env bash
# An SROS2 keystore for the centroidal planner, as `ros2 security create_keystore` and
# `ros2 security create_enclave` lay it out, made with openssl only (no ROS install):
#
#   KEYSTORE/public/ca.cert.pem              the CA (ECDSA P-256, as SROS2), also as
#   KEYSTORE/public/identity_ca.cert.pem     identity CA and
#   KEYSTORE/public/permissions_ca.cert.pem  permissions CA (one CA, as SROS2's default)
#   KEYSTORE/private/ca.key.pem              its key (keep it off the robot)
#   KEYSTORE/enclaves/governance.xml|.p7s    the domain's governance, signed by the CA
#   KEYSTORE/enclaves/ENCLAVE/               identity_ca.cert.pem cert.pem key.pem
#                                            governance.p7s permissions_ca.cert.pem
#                                            permissions.xml permissions.p7s
#
# Usage:
#   scripts/sros2-keystore.sh [--protection ENCRYPT|SIGN] [--metadata-protection KIND] KEYSTORE
#       a new keystore (CA and governance, unless KEYSTORE/public/ca.cert.pem exists)
#       and the two enclaves of a deployment:
#         /centroidal_planner  (role node:  the node, `centroidal node --enclave /centroidal_planner`)
#         /robot_stack         (role robot: publishes plans and states, reads the node's
#                               outputs, calls its parameter services)
#   scripts/sros2-keystore.sh [--days N | --expired] enclave KEYSTORE ENCLAVE ROLE
#       one more enclave of an existing keystore. ROLE: node, robot, robot_no_plan (robot
#       without the permission to publish the plan), robot_no_trajectory (robot without
#       the permission to read the trajectory). --expired: a certificate whose validity
#       ended yesterday, with a grant valid now
#       (for tests).
#
# The permissions list exactly the DDS topics the node creates (ROS 2 names mangled as
# SROS2 does: topics rt/NAME, service requests rq/NAMERequest, replies rr/NAMEReply),
# for the node at the root namespace with the default topic names (no --remap). The
# governance protects every topic with --protection (default ENCRYPT): discovery and
# liveliness ENCRYPT, RTPS messages SIGN, topic data and metadata ENCRYPT (or SIGN),
# read and write access control on, unauthenticated participants not allowed
# (--metadata-protection ENCRYPT, SIGN or NONE: the submessages' protection apart). Domains
# 0-232 (the ones ROS_DOMAIN_ID may name).
set -euo pipefail

protection=ENCRYPT
metadata_protection=
days=3650
expired=0
while [ $# -gt 0 ]; do
  case $1 in
    --protection) protection=$2; shift 2 ;;
    --metadata-protection) metadata_protection=$2; shift 2 ;;
    --days) days=$2; shift 2 ;;
    --expired) expired=1; shift ;;
    -h|--help) sed -n '2,33p' "$0"; exit 0 ;;
    *) break ;;
  esac
done
case $protection in ENCRYPT|SIGN) ;; *) echo "sros2-keystore.sh: --protection ENCRYPT or SIGN" >&2; exit 2 ;; esac
metadata_protection=${metadata_protection:-$protection}
case $metadata_protection in ENCRYPT|SIGN|NONE) ;; *) echo "sros2-keystore.sh: --metadata-protection ENCRYPT, SIGN or NONE" >&2; exit 2 ;; esac
command -v openssl >/dev/null || { echo "sros2-keystore.sh: needs openssl (apt-get install openssl)" >&2; exit 1; }

# The node's DDS topics (crates/msgs/src/topics.rs, crates/ros/src/node.rs,
# capture_region.rs, clock.rs; ros2-client's Node: rosout, parameter_events,
# ros_discovery_info and the six parameter services of rcl_interfaces).
node_name=centroidal_planner
services="describe_parameters get_parameter_types get_parameters list_parameters set_parameters set_parameters_atomically"
node_inputs="rt/centroidal/contact_plan rt/centroidal/state"
node_outputs="rt/centroidal/trajectory rt/centroidal/com_path rt/centroidal/markers rt/centroidal/capture_region"
requests=$(for s in $services; do printf 'rq/%s/%sRequest ' $node_name "$s"; done)
replies=$(for s in $services; do printf 'rr/%s/%sReply ' $node_name "$s"; done)
# Every ros2-client node: its graph topic both ways, its log and parameter events out,
# /clock in (the node's use_sim_time clock and ros2-client's spinner).
common_publish="ros_discovery_info rt/rosout rt/parameter_events"
common_subscribe="ros_discovery_info rt/clock"

topics_xml() {  # the <topic> lines of a list
  local t
  for t in $1; do printf '            <topic>%s</topic>\n' "$t"; done
}

permissions_xml() {  # ENCLAVE ROLE NOT_BEFORE NOT_AFTER
  local enclave=$1 role=$2 publish subscribe
  case $role in
    node)
      publish="$node_outputs $replies $common_publish"
      subscribe="$node_inputs $requests $common_subscribe" ;;
    robot|robot_no_plan|robot_no_trajectory)
      publish="$node_inputs $requests $common_publish"
      subscribe="$node_outputs $replies $common_subscribe rt/rosout rt/parameter_events"
      [ "$role" = robot_no_plan ] && publish=${publish//rt\/centroidal\/contact_plan/}
      [ "$role" = robot_no_trajectory ] && subscribe=${subscribe//rt\/centroidal\/trajectory/} ;;
    *) echo "sros2-keystore.sh: unknown role $role (node, robot, robot_no_plan, robot_no_trajectory)" >&2; exit 2 ;;
  esac
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$enclave">
      <subject_name>CN=$enclave</subject_name>
      <validity>
        <not_before>$3</not_before>
        <not_after>$4</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>232</max></id_range>
        </domains>
        <publish>
          <topics>
$(topics_xml "$publish")
          </topics>
        </publish>
        <subscribe>
          <topics>
$(topics_xml "$subscribe")
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
}

governance_xml() {
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>232</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>$metadata_protection</metadata_protection_kind>
          <data_protection_kind>$protection</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
}

sign() {  # IN OUT: S/MIME signed (multipart/signed, text), as SROS2's _sign_bytes
  openssl smime -sign -text -in "$1" -out "$2" -signer "$keystore/public/ca.cert.pem" \
    -inkey "$keystore/private/ca.key.pem"
}

create_keystore() {
  mkdir -p "$keystore/public" "$keystore/private" "$keystore/enclaves"
  chmod 700 "$keystore/private"
  if [ ! -f "$keystore/public/ca.cert.pem" ]; then
    openssl ecparam -name prime256v1 -genkey -noout -out "$keystore/private/ca.key.pem.tmp"
    openssl pkcs8 -topk8 -nocrypt -in "$keystore/private/ca.key.pem.tmp" -out "$keystore/private/ca.key.pem"
    rm -f "$keystore/private/ca.key.pem.tmp"
    openssl req -new -x509 -sha256 -days 3650 -key "$keystore/private/ca.key.pem" \
      -subj "/CN=sros2testCA" -out "$keystore/public/ca.cert.pem" \
      -addext basicConstraints=critical,CA:TRUE,pathlen:1
    for role in identity permissions; do
      cp "$keystore/public/ca.cert.pem" "$keystore/public/${role}_ca.cert.pem"
      cp "$keystore/private/ca.key.pem" "$keystore/private/${role}_ca.key.pem"
    done
  fi
  governance_xml > "$keystore/enclaves/governance.xml"
  sign "$keystore/enclaves/governance.xml" "$keystore/enclaves/governance.p7s"
}

create_enclave() {  # ENCLAVE ROLE
  local enclave=$1 role=$2
  case $enclave in /*) ;; *) echo "sros2-keystore.sh: enclave $enclave: must start with '/'" >&2; exit 2 ;; esac
  [ -f "$keystore/enclaves/governance.p7s" ] || { echo "sros2-keystore.sh: $keystore: no keystore (run without 'enclave' first)" >&2; exit 1; }
  local dir=$keystore/enclaves${enclave} tmp
  mkdir -p "$dir"
  tmp=$(mktemp -d)
  # One-off CA database for `openssl ca`, which (unlike `x509 -req`) sets both ends of
  # the validity, so that --expired can date a certificate in the past.
  touch "$tmp/index.txt"
  cat > "$tmp/ca.cnf" <<EOF
[ca]
default_ca = enclave_ca
[enclave_ca]
database = $tmp/index.txt
new_certs_dir = $tmp
serial = $tmp/serial
default_md = sha256
policy = any
copy_extensions = none
unique_subject = no
[any]
commonName = supplied
[leaf]
basicConstraints = critical,CA:FALSE
keyUsage = critical,digitalSignature,keyAgreement
EOF
  openssl rand -hex 16 > "$tmp/serial"
  openssl ecparam -name prime256v1 -genkey -noout -out "$tmp/key.pem"
  openssl pkcs8 -topk8 -nocrypt -in "$tmp/key.pem" -out "$dir/key.pem"
  chmod 600 "$dir/key.pem"
  openssl req -new -sha256 -key "$dir/key.pem" -subj "/CN=${enclave//\//\\/}" -out "$tmp/req.pem"
  local start end
  if [ "$expired" = 1 ]; then
    start=$(date -u -d '-30 days' +%Y%m%d%H%M%SZ)
    end=$(date -u -d '-1 day' +%Y%m%d%H%M%SZ)
  else
    start=$(date -u -d '-1 hour' +%Y%m%d%H%M%SZ)
    end=$(date -u -d "+$days days" +%Y%m%d%H%M%SZ)
  fi
  openssl ca -batch -notext -config "$tmp/ca.cnf" -extensions leaf \
    -cert "$keystore/public/identity_ca.cert.pem" -keyfile "$keystore/private/identity_ca.key.pem" \
    -startdate "$start" -enddate "$end" -in "$tmp/req.pem" -out "$dir/cert.pem" 2>/dev/null
  rm -rf "$tmp"
  cp "$keystore/public/identity_ca.cert.pem" "$keystore/public/permissions_ca.cert.pem" "$dir/"
  cp "$keystore/enclaves/governance.p7s" "$dir/governance.p7s"
  # The grant's validity (ISO 8601, UTC): the certificate's, but for --expired, whose
  # grant is valid now, so that only the certificate has expired.
  local not_before not_after
  not_before=$(date -u -d "$(openssl x509 -noout -startdate -in "$dir/cert.pem" | cut -d= -f2)" +%Y-%m-%dT%H:%M:%S)
  not_after=$(date -u -d "$(openssl x509 -noout -enddate -in "$dir/cert.pem" | cut -d= -f2)" +%Y-%m-%dT%H:%M:%S)
  if [ "$expired" = 1 ]; then
    not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
  fi
  permissions_xml "$enclave" "$role" "$not_before" "$not_after" > "$dir/permissions.xml"
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  echo "sros2-keystore.sh: enclave $enclave ($role) in $dir" >&2
}

if [ "${1:-}" = enclave ]; then
  [ $# -eq 4 ] || { echo "usage: scripts/sros2-keystore.sh [--days N | --expired] enclave KEYSTORE ENCLAVE ROLE" >&2; exit 2; }
  keystore=$2
  create_enclave "$3" "$4"
else
  [ $# -eq 1 ] || { echo "usage: scripts/sros2-keystore.sh [--protection ENCRYPT|SIGN] KEYSTORE" >&2; exit 2; }
  keystore=$1
  create_keystore
  create_enclave /centroidal_planner node
  create_enclave /robot_stack robot
fi
