#!/usr/bin/env bash
# deploy/security/make-certs.sh: the files exist with the right modes, certificates and signatures
# verify against the CA as Fast DDS checks them, each grant names its certificate's subject, robot
# permissions are confined to the robot, re-runs are idempotent and only add new robots, and bad
# arguments or a DIR without its CA key are refused with a message naming the problem.
# Usage: make_certs_test.sh [path/to/make-certs.sh]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SCRIPT="${1:-$HERE/../../deploy/security/make-certs.sh}"
[ -f "$SCRIPT" ] || { echo "FAIL: no script at $SCRIPT" >&2; exit 1; }
command -v openssl > /dev/null || { echo "SKIP: openssl is not installed"; exit 77; }

work="$(mktemp -d /tmp/colrio_make_certs_XXXXXX)"
trap 'chmod -R u+w "$work" 2> /dev/null; rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
ok() { echo "ok: $*"; }
make_certs() { "$BASH" "$SCRIPT" "$@"; }
# Every file and directory under $1: name, mode, mtime (ns) and, for files, sha256.
snapshot() {
  (cd "$1" && find . -print0 | sort -z | while IFS= read -r -d '' f; do
    if [ -f "$f" ]; then echo "$f $(stat -c '%a %.9Y' "$f") $(sha256sum < "$f" | cut -d' ' -f1)"
    else echo "$f $(stat -c '%a %.9Y' "$f")"; fi
  done)
}
mode_of() { stat -c %a "$1"; }

dir="$work/sec"
participants=(server robot_0 robot_1)

# ---- a swarm of two robots
make_certs "$dir" --robots 2 > "$work/run1.log" 2>&1 || fail "make-certs.sh failed: $(cat "$work/run1.log")"
for f in ca.pem ca.key governance.xml governance.p7s; do
  [ -f "$dir/$f" ] || fail "missing $f"
  grep -q "created $dir/$f" "$work/run1.log" || fail "no line says $f was created"
done
for p in "${participants[@]}"; do
  [ "$(mode_of "$dir/$p")" = 700 ] || fail "$p/ has mode $(mode_of "$dir/$p"), expected 700"
  for f in cert.pem key.pem permissions.xml permissions.p7s; do
    [ -f "$dir/$p/$f" ] || fail "missing $p/$f"
    grep -q "created $dir/$p/$f" "$work/run1.log" || fail "no line says $p/$f was created"
  done
done
ok "ca.pem ca.key governance.xml/.p7s and server, robot_0, robot_1 (cert, key, permissions .xml/.p7s) exist"
for key in "$dir/ca.key" "$dir"/*/key.pem; do
  [ "$(mode_of "$key")" = 600 ] || fail "${key#"$dir"/} has mode $(mode_of "$key"), expected 600"
done
for pub in "$dir"/*.pem "$dir"/*.xml "$dir"/*.p7s "$dir"/*/cert.pem "$dir"/*/permissions.*; do
  [ "$(mode_of "$pub")" = 644 ] || fail "${pub#"$dir"/} has mode $(mode_of "$pub"), expected 644"
done
ok "keys are mode 600, participant directories 700, certificates and documents 644"

# ---- the CA, and every certificate verified against it as Fast DDS does (PKIDH.cpp)
ca_text="$(openssl x509 -in "$dir/ca.pem" -noout -text)"
grep -q "CA:TRUE" <<< "$ca_text" || fail "ca.pem is not a CA certificate"
grep -q "prime256v1" <<< "$ca_text" || fail "ca.pem's key is not EC prime256v1"
grep -q "ecdsa-with-SHA256" <<< "$ca_text" || fail "ca.pem is not signed with ecdsa-with-SHA256 (Fast DDS needs it)"
[ "$(openssl x509 -in "$dir/ca.pem" -noout -subject)" = "$(openssl x509 -in "$dir/ca.pem" -noout -issuer | sed 's/^issuer/subject/')" ] ||
  fail "ca.pem is not self-signed"
[ "$(openssl x509 -in "$dir/ca.pem" -noout -pubkey)" = "$(openssl pkey -in "$dir/ca.key" -pubout)" ] || fail "ca.key is not ca.pem's key"
for p in "${participants[@]}"; do
  openssl verify -CAfile "$dir/ca.pem" -check_ss_sig -policy_check "$dir/$p/cert.pem" > /dev/null 2>&1 ||
    fail "$p/cert.pem does not verify against ca.pem"
  grep -q prime256v1 <<< "$(openssl pkey -in "$dir/$p/key.pem" -noout -text)" || fail "$p/key.pem is not EC prime256v1"
  [ "$(openssl x509 -in "$dir/$p/cert.pem" -noout -pubkey)" = "$(openssl pkey -in "$dir/$p/key.pem" -pubout)" ] ||
    fail "$p/key.pem is not the key of $p/cert.pem"
  [ "$(openssl x509 -in "$dir/$p/cert.pem" -noout -subject -nameopt RFC2253)" = "subject=CN=$p,O=CoLRIO-DDS" ] ||
    fail "$p/cert.pem has subject $(openssl x509 -in "$dir/$p/cert.pem" -noout -subject -nameopt RFC2253)"
done
ok "ca.pem is a self-signed EC CA; each certificate verifies against it, holds its key and names O=CoLRIO-DDS, CN=<name>"

# ---- signatures: each .p7s verifies against the CA and carries exactly its .xml
for doc in governance server/permissions robot_0/permissions robot_1/permissions; do
  openssl smime -verify -text -CAfile "$dir/ca.pem" -in "$dir/$doc.p7s" -out "$work/content" 2> "$work/verify.log" ||
    fail "$doc.p7s does not verify: $(cat "$work/verify.log")"
  # S/MIME text content is canonical CRLF; the XML parser of Fast DDS reads either.
  cmp -s <(tr -d '\r' < "$work/content") "$dir/$doc.xml" || fail "$doc.p7s does not carry $doc.xml"
done
ok "governance.p7s and each permissions.p7s verify against ca.pem and carry their .xml"

# ---- grants: the subject each grant names is its certificate's subject (Fast DDS compares the
# RFC 2253 form RDN by RDN, in order), one grant per file, default DENY
subject_name() { sed -n 's:.*<subject_name>\(.*\)</subject_name>.*:\1:p' "$1"; }
for p in "${participants[@]}"; do
  xml="$dir/$p/permissions.xml"
  cert_subject="$(openssl x509 -in "$dir/$p/cert.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')"
  [ "$(subject_name "$xml")" = "$cert_subject" ] || fail "$p grants '$(subject_name "$xml")', its certificate is '$cert_subject'"
  [ "$(grep -c '<grant ' "$xml")" = 1 ] || fail "$p/permissions.xml has not exactly one grant"
  grep -q '<default>DENY</default>' "$xml" || fail "$p/permissions.xml does not deny by default"
  if ! grep -q "<min>0</min>" "$xml" || ! grep -q "<max>232</max>" "$xml"; then fail "$p/permissions.xml does not cover domains 0..232"; fi
  grep -Eq '<not_before>[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}</not_before>' "$xml" ||
    fail "$p/permissions.xml has no not_before in the format Fast DDS reads (%Y-%m-%dT%H:%M:%S)"
  not_before="$(sed -n 's:.*<not_before>\(.*\)T.*:\1:p' "$xml")"
  [ "$(date -u -d "$not_before" +%s)" -lt "$(date -u +%s)" ] || fail "$p's permissions are not valid yet ($not_before)"
  [ "$(sed -n 's:.*<not_after>\(.*\)T.*:\1:p' "$xml")" = "$(date -u -d "$not_before + 3650 days" +%F)" ] ||
    fail "$p's permissions do not last the default 3650 days"
done
ok "each permissions grant names its certificate's subject, covers domains 0..232, runs 3650 days from yesterday, denies by default"

# ---- what each grant allows
r1="$dir/robot_1/permissions.xml"
publish_of() { sed -n '/<publish>/,/<\/publish>/p' "$1"; }
subscribe_of() { sed -n '/<subscribe>/,/<\/subscribe>/p' "$1"; }
for t in colrio/keyframe colrio/keyframe_cloud colrio/range colrio/status colrio/world_pose/1; do
  publish_of "$r1" | grep -q "<topic>$t</topic>" || fail "robot_1 may not publish $t"
done
publish_of "$r1" | grep -q "<partition>robot_1</partition>" || fail "robot_1 does not publish in partition robot_1"
[ "$(grep -c '<partition>' "$r1")" = 1 ] || fail "robot_1's permissions name more than its own partition"
[ "$(subscribe_of "$r1" | grep '<topic>' | tr -d ' ' | tr -d '\n')" = "<topic>colrio/correction/1</topic><topic>colrio/receipt/1</topic>" ] ||
  fail "robot_1 subscribes to more or other than colrio/correction/1 and colrio/receipt/1: $(subscribe_of "$r1" | grep '<topic>')"
subscribe_of "$r1" | grep -q "<partitions>" && fail "robot_1's corrections are not in the default partition"
grep -Eq 'robot_0|/0<|/\*<|robot_\*' "$r1" && fail "robot_1's permissions mention robot_0 or a wildcard: $(grep -E 'robot_0|/0<|\*' "$r1")"
ok "robot_1 publishes keyframe, keyframe_cloud, range, status, world_pose/1 only in partition robot_1 and reads only colrio/correction/1 and colrio/receipt/1"
s="$dir/server/permissions.xml"
for t in 'colrio/correction/\*' 'colrio/receipt/\*' colrio/status; do publish_of "$s" | grep -q "<topic>$t</topic>" || fail "server may not publish $t"; done
publish_of "$s" | grep -q "<partitions>" && fail "server publishes outside the default partition"
for t in colrio/keyframe colrio/keyframe_cloud colrio/range colrio/status; do subscribe_of "$s" | grep -q "<topic>$t</topic>" || fail "server may not read $t"; done
subscribe_of "$s" | grep -q '<partition>robot_\*</partition>' || fail "server does not read partition robot_*"
ok "server publishes colrio/correction/*, colrio/receipt/* and colrio/status (default partition), reads keyframe, keyframe_cloud, range, status in robot_*"

# ---- governance: element order matters (Fast DDS's GovernanceParser accepts only the XSD order)
g="$dir/governance.xml"
expected=(dds domain_access_rules domain_rule domains id_range min max allow_unauthenticated_participants
  enable_join_access_control discovery_protection_kind liveliness_protection_kind rtps_protection_kind
  topic_access_rules topic_rule topic_expression enable_discovery_protection enable_liveliness_protection
  enable_read_access_control enable_write_access_control metadata_protection_kind data_protection_kind)
found="$(grep -o '<[a-z_]*[ >]' "$g" | tr -d '<> ' | tr '\n' ' ')"
[ "$found" = "${expected[*]} " ] || fail "governance.xml elements are not in the order Fast DDS parses: $found"
for kv in allow_unauthenticated_participants=false enable_join_access_control=true discovery_protection_kind=ENCRYPT \
          liveliness_protection_kind=ENCRYPT rtps_protection_kind=NONE 'topic_expression=\*' enable_discovery_protection=true \
          enable_liveliness_protection=true enable_read_access_control=true enable_write_access_control=true \
          metadata_protection_kind=ENCRYPT data_protection_kind=ENCRYPT; do
  grep -q "<${kv%%=*}>${kv#*=}</${kv%%=*}>" "$g" || fail "governance.xml lacks <${kv%%=*}>${kv#*=}"
done
ok "governance.xml: elements in parser order, join control on, discovery/liveliness/metadata/data encrypted"
for xml in "$g" "$dir"/*/permissions.xml; do
  [ "$(grep -c '<!--' "$xml")" = 1 ] || fail "${xml#"$dir"/} should have exactly one explaining comment"
done
if command -v xmllint > /dev/null; then
  for xml in "$g" "$dir"/*/permissions.xml; do xmllint --noout "$xml" || fail "${xml#"$dir"/} is not well-formed XML"; done
  ok "xmllint: every document is well-formed"
else
  echo "skip: xmllint not installed, well-formedness not checked"
fi

# ---- idempotence: the same N changes nothing (contents, modes, mtimes, directory entries)
snapshot "$dir" > "$work/before"
sleep 1.1
make_certs "$dir" --robots 2 > "$work/run2.log" 2>&1 || fail "re-run failed: $(cat "$work/run2.log")"
grep -q created "$work/run2.log" && fail "re-run with the same N created something: $(cat "$work/run2.log")"
snapshot "$dir" > "$work/after"
diff "$work/before" "$work/after" > /dev/null || fail "re-run with the same N changed: $(diff "$work/before" "$work/after")"
ok "re-run with --robots 2 changes no file, mode or mtime"

# ---- N+1 adds robot_2 and touches nothing else
make_certs "$dir" --robots 3 > "$work/run3.log" 2>&1 || fail "run with --robots 3 failed: $(cat "$work/run3.log")"
snapshot "$dir" > "$work/after3"
diff <(grep -v '^\. ' "$work/before") <(grep -v -e '^\./robot_2' -e '^\. ' "$work/after3") > /dev/null ||
  fail "--robots 3 changed existing files: $(diff "$work/before" "$work/after3")"
for f in cert.pem key.pem permissions.xml permissions.p7s; do [ -f "$dir/robot_2/$f" ] || fail "--robots 3 did not make robot_2/$f"; done
[ "$(grep -c created "$work/run3.log")" = 5 ] || fail "--robots 3 should report robot_2/ and its 4 files: $(cat "$work/run3.log")"
grep -v robot_2 "$work/run3.log" | grep -q . && fail "--robots 3 reported more than robot_2: $(cat "$work/run3.log")"
openssl verify -CAfile "$dir/ca.pem" "$dir/robot_2/cert.pem" > /dev/null 2>&1 || fail "robot_2/cert.pem does not verify"
ok "--robots 3 adds robot_2 (4 files, verified) and leaves everything else as it was"

# ---- an edited document is signed again, nothing else changes
sed -i 's:<max>232</max>:<max>100</max>:' "$dir/robot_2/permissions.xml"
make_certs "$dir" --robots 3 > "$work/run4.log" 2>&1 || fail "run after an edit failed: $(cat "$work/run4.log")"
[ "$(cat "$work/run4.log")" = "re-signed $dir/robot_2/permissions.p7s (signed by the CA)" ] ||
  fail "an edited permissions.xml should be re-signed, and only that: $(cat "$work/run4.log")"
openssl smime -verify -text -CAfile "$dir/ca.pem" -in "$dir/robot_2/permissions.p7s" 2> /dev/null | grep -q '<max>100</max>' ||
  fail "the re-signed permissions.p7s does not carry the edit"
ok "an edited permissions.xml is re-signed on the next run"

# ---- refusals
expect_error() {  # expect_error STATUS PATTERN ARGS...: fails unless make-certs.sh exits STATUS naming PATTERN
  local status="$1" pattern="$2" rc=0
  shift 2
  make_certs "$@" > "$work/err.out" 2> "$work/err.log" || rc=$?
  [ "$rc" = "$status" ] || fail "make-certs.sh $* exited $rc, expected $status: $(cat "$work/err.log")"
  grep -q -- "$pattern" "$work/err.log" || fail "make-certs.sh $* did not say '$pattern': $(cat "$work/err.log")"
  echo "ok: refused ($rc): make-certs.sh $* -> $(head -n 1 "$work/err.log")"
}
expect_error 2 "--robots must be an integer from 1 to 1000, got '0'" "$work/bad" --robots 0
expect_error 2 "--robots must be an integer from 1 to 1000, got 'abc'" "$work/bad" --robots abc
expect_error 2 "got '1001'" "$work/bad" --robots 1001
expect_error 2 "missing DIR" --robots 2
expect_error 2 "missing --robots" "$work/bad"
expect_error 2 "--robots needs a value" "$work/bad" --robots
expect_error 2 "unknown option '--bogus'" "$work/bad" --robots 2 --bogus
expect_error 2 "--days must be an integer" "$work/bad" --robots 2 --days -5
[ ! -e "$work/bad" ] || fail "a refused run created its DIR"

cp -a "$dir" "$work/nokey"
rm "$work/nokey/ca.key"
snapshot "$work/nokey" > "$work/nokey.before"
expect_error 1 "ca.key does not: cannot sign" "$work/nokey" --robots 4
snapshot "$work/nokey" > "$work/nokey.after"
diff "$work/nokey.before" "$work/nokey.after" > /dev/null || fail "the refused run changed files in a DIR without ca.key"

cp -a "$dir" "$work/lostkey"
rm "$work/lostkey/robot_0/key.pem"
expect_error 1 "robot_0/key.pem does not" "$work/lostkey" --robots 3
[ ! -e "$work/lostkey/robot_0/key.pem" ] || fail "a lost key was silently replaced"

mkdir "$work/nobin"
rc=0
PATH="$work/nobin" "$BASH" "$SCRIPT" "$work/bad" --robots 2 2> "$work/err.log" || rc=$?
if [ "$rc" != 1 ] || ! grep -q "openssl not found" "$work/err.log"; then fail "without openssl: exit $rc, $(cat "$work/err.log")"; fi
echo "ok: refused (1): make-certs.sh without openssl in PATH -> $(cat "$work/err.log")"

echo "not a directory" > "$work/file"
expect_error 1 "is not a directory" "$work/file" --robots 1
if [ "$(id -u)" != 0 ]; then
  mkdir "$work/ro" && chmod 500 "$work/ro"
  expect_error 1 "is not writable" "$work/ro" --robots 1
else
  echo "skip: running as root, an unwritable DIR cannot be made with chmod"
fi
echo "PASS"
