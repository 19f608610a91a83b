#!/usr/bin/env bash
# Creates, with openssl, the files the Fast DDS DDS-Security built-in plugins (builtin.PKI-DH,
# builtin.Access-Permissions, builtin.AES-GCM-GMAC) need for one central server and robots 0..N-1.
# Idempotent: what exists is kept byte for byte. Run with --help for the layout and deployment.
set -euo pipefail

PROG="make-certs.sh"
ORG="CoLRIO-DDS"
DOMAIN_MIN=0 DOMAIN_MAX=232
MAX_ROBOTS=1000 MAX_DAYS=36500

usage() {
  cat <<'EOF'
Usage: deploy/security/make-certs.sh DIR --robots N [--days D]

Creates with openssl what the Fast DDS DDS-Security plugins (builtin.PKI-DH,
builtin.Access-Permissions, builtin.AES-GCM-GMAC) need for a central server and robots 0..N-1:

  DIR/ca.pem            the swarm CA, self-signed, EC prime256v1: identity CA and permissions CA
  DIR/ca.key            its private key (mode 600): stays with the operator, never on a robot
  DIR/governance.xml    domains 0..232: only participants with a certificate of this CA may join;
  DIR/governance.p7s      discovery, liveliness and every topic are access-controlled and encrypted
                          (the .p7s is the .xml signed by the CA, S/MIME; Fast DDS reads the .p7s)
  DIR/server/           cert.pem key.pem permissions.xml permissions.p7s, subject CN=server,O=CoLRIO-DDS
  DIR/robot_<i>/        the same for robot i, subject CN=robot_<i>,O=CoLRIO-DDS

  robot i may publish keyframes (pose parts and clouds), ranges, status and colrio/world_pose/i
  only in its own partition robot_i (it can speak only as robot i) and read only
  colrio/correction/i and colrio/receipt/i; the server reads keyframes, clouds, ranges and status
  from every robot_* partition and writes colrio/correction/*, colrio/receipt/* and its status.
  Everything else is denied.

Options:
  --robots N   number of robots, 1..1000 (required)
  --days D     validity of newly made certificates and permissions in days (default 3650;
               permissions start yesterday so that clock skew does not lock a robot out)
  -h, --help   this text

Re-running is safe: existing files are never rewritten, keys never, so the same N changes
nothing and N+1 adds robot_N only. An edited .xml is signed again on the next run. To renew a
participant, delete its subdirectory and re-run. DIR needs ca.key to sign anything new.

Deployment: copy to each machine only ca.pem, governance.p7s and that machine's own
subdirectory, keeping the layout, for example
  ssh robot3 'mkdir -p /etc/colrio/security'
  scp -r DIR/ca.pem DIR/governance.p7s DIR/robot_3 robot3:/etc/colrio/security/
  ssh robot3 'chown -R root:colrio /etc/colrio/security && chmod -R u=rwX,g=rX,o= /etc/colrio/security'
(the services of deploy/systemd run as user colrio, which must read its key: docs/DEPLOY.md).
ca.key and the other participants' keys stay with the operator. Then start
  central_server --security /etc/colrio/security      robot_node --security /etc/colrio/security ...
or set dds.security to that directory in the YAML configuration; each process takes its own
subdirectory (server or robot_<id>).

Exit status: 0 done, 1 failure, 2 bad arguments.
EOF
}

usage_error() { echo "$PROG: $*" >&2; echo "Try '$PROG --help'." >&2; exit 2; }
die() { echo "$PROG: $*" >&2; exit 1; }

# ---- temporary files: one directory inside DIR (so that moves are atomic renames), made only
# when something has to be created, so that a run with nothing to do leaves DIR untouched.
WORK=""
cleanup() { if [ -n "$WORK" ]; then rm -rf -- "$WORK"; fi; }
trap cleanup EXIT
trap 'exit 1' INT TERM HUP
work() {
  if [ -z "$WORK" ]; then WORK="$(mktemp -d "$DIR/.make-certs.XXXXXX")" || die "cannot create a temporary directory in $DIR"; fi
}

# Runs openssl; on failure dies with what it said. $1 names the file concerned.
ossl() {
  local what="$1" out
  shift
  if ! out="$(openssl "$@" 2>&1)"; then die "openssl $1 failed for $what: $(printf '%s' "$out" | tail -n 3)"; fi
  printf '%s' "$out"
}

# Moves a finished temporary file into place with the given mode; never replaces an existing file
# unless asked to (only signatures are ever replaced).
install_file() {
  local tmp="$1" dest="$2" mode="$3" replace="${4:-}"
  chmod "$mode" "$tmp"
  if [ -n "$replace" ]; then mv -f -- "$tmp" "$dest"; else mv -n -- "$tmp" "$dest"; fi
  [ ! -e "$tmp" ] || die "$dest appeared while it was being made; left it as it is"
}

new_key() {
  work
  local tmp="$WORK/key.pem"
  ossl "$1" genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -pkeyopt ec_param_enc:named_curve \
    -out "$tmp" > /dev/null
  install_file "$tmp" "$1" 600
  echo "created $1 (EC prime256v1 private key)"
}

# A minimal openssl configuration of our own, so that the system's openssl.cnf adds nothing.
write_config() {
  local file="$1" cn="$2"
  cat > "$file" <<EOF
[req]
distinguished_name = dn
prompt = no
string_mask = utf8only
utf8 = yes
x509_extensions = ca_ext
[dn]
O = $ORG
CN = $cn
[ca_ext]
basicConstraints = critical, CA:TRUE
# digitalSignature: the CA itself signs governance and permissions (S/MIME rejects it otherwise)
keyUsage = critical, keyCertSign, cRLSign, digitalSignature
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid:always
[participant_ext]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature, keyAgreement
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid:always
EOF
}

make_ca() {
  [ -e "$DIR/ca.key" ] || new_key "$DIR/ca.key"
  work
  write_config "$WORK/ca.cnf" "$ORG CA"
  ossl "$DIR/ca.pem" req -config "$WORK/ca.cnf" -x509 -new -key "$DIR/ca.key" -sha256 -days "$DAYS" \
    -set_serial "0x$(openssl rand -hex 16)" -out "$WORK/ca.pem" > /dev/null
  install_file "$WORK/ca.pem" "$DIR/ca.pem" 644
  echo "created $DIR/ca.pem (CA certificate, CN=$ORG CA,O=$ORG, $DAYS days)"
}

# The RFC 2253 subject Fast DDS compares a grant's <subject_name> with, RDN by RDN in this order.
subject_of() { echo "CN=$1,O=$ORG"; }

# Dies unless cert.pem was issued by this CA to this participant and belongs to key.pem.
check_identity() {
  local name="$1" cert="$DIR/$1/cert.pem" key="$DIR/$1/key.pem" subject cert_pub key_pub
  [ -e "$key" ] || die "$cert exists but $key does not; delete $DIR/$name to make a new identity"
  ossl "$cert" verify -CAfile "$DIR/ca.pem" -check_ss_sig -policy_check "$cert" > /dev/null
  subject="$(ossl "$cert" x509 -in "$cert" -noout -subject -nameopt RFC2253,-esc_msb)"
  [ "$subject" = "subject=$(subject_of "$name")" ] || die "$cert has $subject, expected $(subject_of "$name")"
  cert_pub="$(ossl "$cert" x509 -in "$cert" -noout -pubkey)"
  key_pub="$(ossl "$key" pkey -in "$key" -pubout)"
  [ "$cert_pub" = "$key_pub" ] || die "$key is not the key of $cert"
}

issue_cert() {
  local name="$1" cert="$DIR/$1/cert.pem"
  [ -e "$DIR/$name/key.pem" ] || new_key "$DIR/$name/key.pem"
  work
  write_config "$WORK/$name.cnf" "$name"
  ossl "$cert" req -config "$WORK/$name.cnf" -new -key "$DIR/$name/key.pem" -sha256 -out "$WORK/$name.csr" > /dev/null
  ossl "$cert" x509 -req -in "$WORK/$name.csr" -CA "$DIR/ca.pem" -CAkey "$DIR/ca.key" -sha256 -days "$DAYS" \
    -set_serial "0x$(openssl rand -hex 16)" -extfile "$WORK/$name.cnf" -extensions participant_ext \
    -out "$WORK/$name.pem" > /dev/null
  install_file "$WORK/$name.pem" "$cert" 644
  echo "created $cert (identity certificate, $(subject_of "$name"), $DAYS days)"
}

# Signs xml into p7s (S/MIME, text/plain, as Fast DDS reads it) unless p7s already holds this
# very content signed by this CA.
sign() {
  local xml="$1" p7s="$2" verified
  if [ -e "$p7s" ] && verified="$(openssl smime -verify -text -CAfile "$DIR/ca.pem" -in "$p7s" 2> /dev/null)" &&
     [ "$(printf '%s' "$verified" | tr -d '\r')" = "$(tr -d '\r' < "$xml")" ]; then
    return 0
  fi
  local replace="" verb="created"
  if [ -e "$p7s" ]; then replace=1 verb="re-signed"; fi
  work
  ossl "$p7s" smime -sign -text -in "$xml" -out "$WORK/signed.p7s" -signer "$DIR/ca.pem" -inkey "$DIR/ca.key" > /dev/null
  install_file "$WORK/signed.p7s" "$p7s" 644 "$replace"
  echo "$verb $p7s (signed by the CA)"
}

domains_xml() {
  local pad="$1"
  printf '%s<domains>\n%s  <id_range>\n%s    <min>%d</min>\n%s    <max>%d</max>\n%s  </id_range>\n%s</domains>\n' \
    "$pad" "$pad" "$pad" "$DOMAIN_MIN" "$pad" "$DOMAIN_MAX" "$pad" "$pad"
}

write_governance() {
  work
  local tmp="$WORK/governance.xml"
  {
    cat <<'EOF'
<?xml version="1.0" encoding="UTF-8"?>
<!-- CoLRIO-DDS domain governance, made by deploy/security/make-certs.sh. On domains 0..232 only
     participants holding a certificate of the swarm CA may join (join access control), so a
     stranger on the radio network cannot even discover the swarm. Discovery and liveliness are
     encrypted, and on every topic reading and writing need a grant in the participant's signed
     permissions, with metadata and payload encrypted: nobody outside the swarm can read, forge or
     replay keyframes, ranges or corrections. RTPS-message protection is off because submessage
     and payload encryption already cover every sample. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
EOF
    domains_xml "      "
    cat <<'EOF'
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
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
EOF
  } > "$tmp"
  install_file "$tmp" "$DIR/governance.xml" 644
  echo "created $DIR/governance.xml (domain governance)"
}

# <publish> or <subscribe> of topics ($3...) in one partition ($2; empty: the default partition).
criteria_xml() {
  local kind="$1" partition="$2" topic
  shift 2
  printf '        <%s>\n          <topics>\n' "$kind"
  for topic in "$@"; do printf '            <topic>%s</topic>\n' "$topic"; done
  printf '          </topics>\n'
  if [ -n "$partition" ]; then
    printf '          <partitions>\n            <partition>%s</partition>\n          </partitions>\n' "$partition"
  fi
  printf '        </%s>\n' "$kind"
}

permissions_comment() {
  local name="$1"
  if [ "$name" = server ]; then
    cat <<'EOF'
<!-- Permissions of the central server, made by deploy/security/make-certs.sh. It reads keyframes,
     their clouds, ranges and status from every robot's partition (robot_*) and writes the
     corrections and receipts of every robot (colrio/correction/*, colrio/receipt/*) and its own
     status in the default partition. It may not publish in
     a robot's partition, so not even the server can speak as a robot. Everything else is denied. -->
EOF
  else
    local i="${name#robot_}"
    cat <<EOF
<!-- Permissions of $name, made by deploy/security/make-certs.sh. $name may speak only as
     $name: it publishes keyframes, their clouds, ranges, status and its world pose only in its
     own partition $name, so it cannot forge another robot's data, and the server knows whose
     data it reads. It subscribes only to its own corrections and receipts, colrio/correction/$i
     and colrio/receipt/$i (default partition), so it reads nothing meant for another robot. Everything else is denied. -->
EOF
  fi
}

write_permissions() {
  local name="$1" not_before not_after
  not_before="$(date -u -d yesterday +%Y-%m-%d)"
  not_after="$(date -u -d "$not_before + $DAYS days" +%Y-%m-%d)"
  work
  local tmp="$WORK/permissions.xml"
  {
    echo '<?xml version="1.0" encoding="UTF-8"?>'
    permissions_comment "$name"
    cat <<EOF
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>$(subject_of "$name")</subject_name>
      <validity>
        <not_before>${not_before}T00:00:00</not_before>
        <not_after>${not_after}T00:00:00</not_after>
      </validity>
      <allow_rule>
EOF
    domains_xml "        "
    if [ "$name" = server ]; then
      criteria_xml publish "" "colrio/correction/*" "colrio/receipt/*" colrio/status
      criteria_xml subscribe "robot_*" colrio/keyframe colrio/keyframe_cloud colrio/range colrio/status
    else
      local i="${name#robot_}"
      criteria_xml publish "$name" colrio/keyframe colrio/keyframe_cloud colrio/range colrio/status "colrio/world_pose/$i"
      criteria_xml subscribe "" "colrio/correction/$i" "colrio/receipt/$i"
    fi
    cat <<'EOF'
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  } > "$tmp"
  install_file "$tmp" "$DIR/$name/permissions.xml" 644
  echo "created $DIR/$name/permissions.xml (permissions of $name, $DAYS days)"
}

participant() {
  local name="$1"
  if [ -e "$DIR/$name" ] && [ ! -d "$DIR/$name" ]; then die "$DIR/$name exists and is not a directory"; fi
  if [ ! -d "$DIR/$name" ]; then
    mkdir -m 700 -- "$DIR/$name" || die "cannot create $DIR/$name"
    echo "created $DIR/$name/"
  fi
  if [ -e "$DIR/$name/cert.pem" ]; then check_identity "$name"; else issue_cert "$name"; fi
  [ -e "$DIR/$name/permissions.xml" ] || write_permissions "$name"
  sign "$DIR/$name/permissions.xml" "$DIR/$name/permissions.p7s"
}

# ---- arguments
DIR="" ROBOTS="" DAYS=3650
# True when $1 is a decimal integer from 1 to $2.
in_range() { [[ "$1" =~ ^[0-9]{1,6}$ ]] && [ "$((10#$1))" -ge 1 ] && [ "$((10#$1))" -le "$2" ]; }
parse_args() {
  while [ $# -gt 0 ]; do
    case "$1" in
      -h|--help) usage; exit 0 ;;
      --robots|--days)
        [ $# -ge 2 ] || usage_error "$1 needs a value"
        if [ "$1" = --robots ]; then ROBOTS="$2"; else DAYS="$2"; fi
        shift 2 ;;
      --robots=*) ROBOTS="${1#*=}"; shift ;;
      --days=*) DAYS="${1#*=}"; shift ;;
      -*) usage_error "unknown option '$1'" ;;
      *) [ -z "$DIR" ] || usage_error "one DIR only (got '$DIR' and '$1')"
         DIR="$1"; shift ;;
    esac
  done
  [ -n "$DIR" ] || usage_error "missing DIR (where to put the certificates)"
  [ -n "$ROBOTS" ] || usage_error "missing --robots N"
  in_range "$ROBOTS" $MAX_ROBOTS || usage_error "--robots must be an integer from 1 to $MAX_ROBOTS, got '$ROBOTS'"
  in_range "$DAYS" $MAX_DAYS || usage_error "--days must be an integer from 1 to $MAX_DAYS, got '$DAYS'"
  ROBOTS=$((10#$ROBOTS)) DAYS=$((10#$DAYS))
}

# ---- DIR and its CA
prepare_dir() {
  if [ ! -e "$DIR" ]; then
    (umask 022 && mkdir -p -- "$(dirname -- "$DIR")") || die "cannot create the parent of $DIR"
    mkdir -m 700 -- "$DIR" || die "cannot create $DIR"
    echo "created $DIR/"
  fi
  [ -d "$DIR" ] || die "$DIR exists and is not a directory"
  if [ ! -w "$DIR" ] || [ ! -x "$DIR" ]; then die "$DIR is not writable"; fi
  if [ -e "$DIR/ca.pem" ] && [ ! -e "$DIR/ca.key" ]; then
    die "$DIR/ca.pem exists but $DIR/ca.key does not: cannot sign (run this where the CA key is kept)"
  fi
  if [ ! -e "$DIR/ca.pem" ] && [ -e "$DIR/ca.key" ]; then
    die "$DIR/ca.key exists but $DIR/ca.pem does not; restore ca.pem (a new CA would invalidate every certificate)"
  fi
  if [ ! -e "$DIR/ca.pem" ]; then
    local existing
    existing="$(find "$DIR" -mindepth 2 -maxdepth 2 -name cert.pem -print -quit)"
    [ -z "$existing" ] || die "$existing exists but the CA that issued it (ca.pem, ca.key) is missing in $DIR"
    make_ca
  else
    local ca_pub key_pub
    ca_pub="$(ossl "$DIR/ca.pem" x509 -in "$DIR/ca.pem" -noout -pubkey)"
    key_pub="$(ossl "$DIR/ca.key" pkey -in "$DIR/ca.key" -pubout)"
    [ "$ca_pub" = "$key_pub" ] || die "$DIR/ca.key is not the key of $DIR/ca.pem"
  fi
}

main() {
  parse_args "$@"
  command -v openssl > /dev/null || die "openssl not found in PATH (Debian: apt-get install openssl)"
  DIR="${DIR%/}"
  [ -n "$DIR" ] || DIR="/"
  umask 077
  prepare_dir
  [ -e "$DIR/governance.xml" ] || write_governance
  sign "$DIR/governance.xml" "$DIR/governance.p7s"
  participant server
  local i
  for ((i = 0; i < ROBOTS; ++i)); do participant "robot_$i"; done
}

main "$@"
