#!/usr/bin/env python3
"""Writes a variant of the QoS profiles for experiments (deploy/qos-sweep.sh): the shipped
qos/colrio_profiles.xml with a few settings changed, so each run differs from the shipped QoS in
exactly the settings named.

  qos_variant.py --base qos/colrio_profiles.xml --out variant.xml [SETTING=VALUE ...]

Settings:
  max_message_size=BYTES   UDP transport maxMessageSize: samples above it are sent as RTPS fragments
  heartbeat_ms=MS          heartbeat period of the reliable keyframe, keyframe cloud and range writers
  nack_suppression_ms=MS   time the keyframe and keyframe cloud writers ignore NACKs of a sample just sent
  lease_s=S                liveliness lease of the keyframe writer and reader
"""
import sys
import xml.etree.ElementTree as ET

NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
Q = "{" + NS + "}"


def child(parent, tag):
    """The child element `tag`, created if missing."""
    node = parent.find(Q + tag)
    if node is None:
        node = ET.SubElement(parent, Q + tag)
    return node


def set_duration(parent, seconds):
    for old in list(parent):
        parent.remove(old)
    whole = int(seconds)
    child(parent, "sec").text = str(whole)
    nanos = int(round((seconds - whole) * 1e9))
    if nanos:
        child(parent, "nanosec").text = str(nanos)


def profile(root, kind, name):
    for node in root.iter(Q + kind):
        if node.get("profile_name") == name:
            return node
    sys.exit(f"qos_variant: no {kind} profile '{name}' in the base file")


def main(argv):
    if "-h" in argv or "--help" in argv or "--base" not in argv or "--out" not in argv:
        print(__doc__.strip())
        return 0 if ("-h" in argv or "--help" in argv) else 2
    base = argv[argv.index("--base") + 1]
    out = argv[argv.index("--out") + 1]
    settings = [a for i, a in enumerate(argv) if "=" in a and argv[i - 1] not in ("--base", "--out")]
    ET.register_namespace("", NS)
    tree = ET.parse(base)
    root = tree.getroot()
    for setting in settings:
        key, _, value = setting.partition("=")
        try:
            number = float(value)
        except ValueError:
            sys.exit(f"qos_variant: '{setting}': value is not a number")
        if not number > 0:
            sys.exit(f"qos_variant: '{setting}': value must be positive")
        if key == "max_message_size":
            for transport in root.iter(Q + "transport_descriptor"):
                if transport.find(Q + "type").text == "UDPv4":
                    child(transport, "maxMessageSize").text = str(int(number))
        elif key == "heartbeat_ms":
            for name in ("colrio.keyframe.writer", "colrio.keyframe_cloud.writer", "colrio.range.writer"):
                times = child(profile(root, "data_writer", name), "times")
                set_duration(child(times, "heartbeatPeriod"), number / 1e3)
        elif key == "nack_suppression_ms":
            for name in ("colrio.keyframe.writer", "colrio.keyframe_cloud.writer"):
                times = child(profile(root, "data_writer", name), "times")
                set_duration(child(times, "nackSupressionDuration"), number / 1e3)
        elif key == "lease_s":
            for kind, name in (("data_writer", "colrio.keyframe.writer"), ("data_reader", "colrio.keyframe.reader")):
                liveliness = profile(root, kind, name).find(Q + "qos/" + Q + "liveliness")
                set_duration(child(liveliness, "lease_duration"), number)
        else:
            sys.exit(f"qos_variant: unknown setting '{key}' (see --help)")
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
