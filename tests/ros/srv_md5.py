#!/usr/bin/env python3
"""The MD5 sum ROS 1 gives a .srv file, computed here from the text alone.

    python3 srv_md5.py FILE.srv   ->  prints the 32 hex digits

An implementation of genmsg's rule (genmsg/gentools.py, compute_md5_text), written for the
test so that it does not share code with the gencpp that made the plugin's headers: each half
(request, response) becomes its constants as "type name=value" and then its fields as
"type name", one per line, comments and blank lines dropped, whitespace collapsed; the
service's sum is md5(request text + response text). Only built-in field types are accepted
(a nested message would need its own sum in place of its type name), which is all the
QTrobot's services use.
"""
import hashlib
import re
import sys

BUILTIN = {"bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
           "float64", "string", "time", "duration", "byte", "char"}


def half_text(lines, where):
    constants, fields = [], []
    for number, raw in lines:
        line = raw.split("#", 1)[0].strip() if "=" not in raw else raw.strip()
        if not line:
            continue
        if "=" in line:  # a constant: "type NAME=value" (a string constant keeps its '#')
            declared, value = line.split("=", 1)
            type_, name = declared.split()
            if type_ != "string":
                value = value.split("#", 1)[0]
            constants.append("%s %s=%s" % (type_, name.strip(), value.strip()))
            continue
        parts = line.split()
        if len(parts) != 2:
            raise SystemExit("%s:%d: expected 'type name', got %r" % (where, number, raw))
        type_, name = parts
        base = re.sub(r"\[\d*\]$", "", type_)
        if base not in BUILTIN:
            raise SystemExit("%s:%d: %s is not a built-in type" % (where, number, type_))
        fields.append("%s %s" % (type_, name))
    return "\n".join(constants + fields)


def srv_md5(path):
    with open(path) as f:
        lines = list(enumerate(f.read().splitlines(), 1))
    cut = [i for i, (_, line) in enumerate(lines) if re.match(r"^---\s*$", line)]
    if len(cut) != 1:
        raise SystemExit("%s: expected one '---' between request and response" % path)
    request, response = lines[:cut[0]], lines[cut[0] + 1:]
    return hashlib.md5((half_text(request, path) + half_text(response, path)).encode()).hexdigest()


if __name__ == "__main__":
    print(srv_md5(sys.argv[1]))
