"""Independent CDR oracle for tests/cdr_interop.rs: the pure-Python `rosbags` serializer.

The message types are derived from the package's own msg/*.msg files
(`get_types_from_msg`) plus the standard types of rosbags' ROS 2 Jazzy typestore, never
copied by hand, so a .msg file that disagrees with the Rust mirrors shows up as a byte
difference.

    cdr_check.py --msg-dir msg --rust-dir R --python-dir P [--seed N]

Direction 1 (Rust -> rosbags). R/manifest.json lists cases that Rust wrote: NAME.cdr
(Rust's serialization) and NAME.yaml (the same value as YAML, serde field names). For
each case this script builds the message from the YAML, serializes it with rosbags and
requires the bytes to equal Rust's, then decodes Rust's bytes with rosbags and compares
every field with the YAML (floats bit for bit, so -0.0 != 0.0; NaN == NaN). Cases marked
`"expect": "mismatch"` are deliberately inconsistent; they must be caught, which shows
that the comparison can fail. The manifest also lists Rust's message constants, which
must equal the .msg constants exactly.

Direction 2 (rosbags -> Rust). Seeded random messages of every type, generated from the
type definitions alone, are written to P as NAME.le.cdr and NAME.be.cdr (rosbags'
little- and big-endian serializations) and NAME.yaml, listed in P/manifest.json, for
Rust to decode and compare.

Prints one JSON summary line; exits 1 with the differences on any failure.
"""

import argparse
import json
import math
import random
import re
import struct
import sys
from pathlib import Path

import numpy as np
import yaml
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

PACKAGE = "centroidal_msgs"
EXPECTED_TYPES = [
    "Contact",
    "ContactPhase",
    "ContactPlan",
    "CentroidalState",
    "CentroidalKnot",
    "CentroidalTrajectory",
]

INT_RANGES = {
    "bool": (0, 1),
    "byte": (0, 255),
    "char": (0, 255),
    "uint8": (0, 2**8 - 1),
    "int8": (-(2**7), 2**7 - 1),
    "uint16": (0, 2**16 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint32": (0, 2**32 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint64": (0, 2**64 - 1),
    "int64": (-(2**63), 2**63 - 1),
}
FLOAT_TYPES = {"float32", "float64"}
NUMPY_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "uint8": np.uint8, "int8": np.int8,
    "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32, "int32": np.int32,
    "uint64": np.uint64, "int64": np.int64, "float32": np.float32, "float64": np.float64,
}
# Rust's YAML writer prints floats in the shortest round-trip form ("1e300", "5e-324"),
# which YAML 1.2 reads as floats but PyYAML (YAML 1.1) leaves as strings; the field's
# type says a float is meant, so such strings are parsed here, and nothing looser.
FLOAT_TEXT = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")
# YAML's .nan carries no sign or payload, and PyYAML reads it as -inf/inf, a NaN with the
# sign bit set; Rust reads it as the canonical quiet NaN, which both sides then write.
CANONICAL_NAN = struct.unpack("<d", (0x7FF8_0000_0000_0000).to_bytes(8, "little"))[0]


class Mismatch(Exception):
    pass


def load_typestore(msg_dir):
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    files = sorted(Path(msg_dir).glob("*.msg"))
    found = [f.stem for f in files]
    if sorted(found) != sorted(EXPECTED_TYPES):
        raise Mismatch(f"msg files {found}, expected {EXPECTED_TYPES}")
    for path in files:
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"{PACKAGE}/msg/{path.stem}"))
    store.register(types)
    return store


def fields(store, typename):
    return store.fielddefs[typename][1]


def constants(store, typename):
    return store.fielddefs[typename][0]


# ---------------------------------------------------------------- plain data <-> rosbags


def build(store, typename, data, path):
    """A rosbags message from plain data, checking names, ranges and types strictly."""
    if not isinstance(data, dict):
        raise Mismatch(f"{path}: expected a mapping for {typename}, got {data!r:.80}")
    names = [name for name, _ in fields(store, typename)]
    if list(data.keys()) != names:
        raise Mismatch(f"{path}: fields {list(data.keys())} != {typename} fields {names}")
    values = {}
    for name, desc in fields(store, typename):
        values[name] = build_field(store, desc, data[name], f"{path}.{name}")
    return store.types[typename](**values)


def build_field(store, desc, value, path):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return build_base(detail[0], value, path)
    if kind == Nodetype.NAME:
        return build(store, detail, value, path)
    (element_kind, element_detail), count = detail
    if not isinstance(value, list):
        raise Mismatch(f"{path}: expected a list, got {value!r:.80}")
    if kind == Nodetype.ARRAY and len(value) != count:
        raise Mismatch(f"{path}: array of {len(value)}, expected {count}")
    items = [build_field(store, (element_kind, element_detail), v, f"{path}[{i}]") for i, v in enumerate(value)]
    if element_kind == Nodetype.BASE and element_detail[0] in NUMPY_DTYPES:
        # rosbags (de)serializes primitive arrays and sequences as numpy arrays.
        return np.array(items, dtype=NUMPY_DTYPES[element_detail[0]])
    return items


def build_base(type_name, value, path):
    if type_name in FLOAT_TYPES:
        if isinstance(value, str) and FLOAT_TEXT.fullmatch(value):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise Mismatch(f"{path}: expected a float, got {value!r:.80}")
        return CANONICAL_NAN if math.isnan(value) else float(value)
    if type_name in ("string", "wstring"):
        if not isinstance(value, str):
            raise Mismatch(f"{path}: expected a string, got {value!r:.80}")
        return value
    low, high = INT_RANGES[type_name]
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise Mismatch(f"{path}: expected {type_name}, got {value!r:.80}")
    return bool(value) if type_name == "bool" else value


def plain(store, typename, message):
    """Plain data (dicts, lists, numbers, strings) of a rosbags message, in field order."""
    return {name: plain_field(store, desc, getattr(message, name)) for name, desc in fields(store, typename)}


def plain_field(store, desc, value):
    kind, detail = desc
    if kind == Nodetype.BASE:
        if detail[0] in FLOAT_TYPES:
            return float(value)
        return value if isinstance(value, str) else int(value)
    if kind == Nodetype.NAME:
        return plain(store, detail, value)
    element = detail[0]
    return [plain_field(store, element, v) for v in list(value)]


def differences(store, typename, expected, got):
    """Field-by-field comparison of two rosbags messages; floats compared bit for bit."""
    found = []

    def compare(desc, a, b, path):
        kind, detail = desc
        if len(found) >= 10:
            return
        if kind == Nodetype.BASE:
            if detail[0] in FLOAT_TYPES:
                fmt = "<d" if detail[0] == "float64" else "<f"
                same = (math.isnan(a) and math.isnan(b)) or struct.pack(fmt, a) == struct.pack(fmt, b)
            else:
                same = type(a) is type(b) and a == b
            if not same:
                found.append(f"{path}: expected {a!r:.60}, got {b!r:.60}")
        elif kind == Nodetype.NAME:
            for name, sub in fields(store, detail):
                compare(sub, getattr(a, name), getattr(b, name), f"{path}.{name}")
        else:
            a, b = list(a), list(b)
            if len(a) != len(b):
                found.append(f"{path}: expected {len(a)} elements, got {len(b)}")
                return
            for i, (x, y) in enumerate(zip(a, b)):
                compare(detail[0], x, y, f"{path}[{i}]")

    compare((Nodetype.NAME, typename), expected, got, typename.split("/")[-1])
    return found


def first_byte_difference(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"first difference at byte {i} (body offset {i - 4}): rosbags {x:#04x}, Rust {y:#04x}"
    return f"lengths differ: rosbags {len(a)} bytes, Rust {len(b)} bytes"


# ---------------------------------------------------------------- direction 1: check Rust


def load_yaml(path):
    with open(path, encoding="utf-8") as handle:
        return yaml.load(handle, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def check_rust_case(store, rust_dir, case):
    """The differences between Rust's bytes and rosbags for one case (empty = agree)."""
    typename = case["type"]
    rust_bytes = (rust_dir / case["cdr"]).read_bytes()
    expected = build(store, typename, load_yaml(rust_dir / case["yaml"]), typename.split("/")[-1])
    problems = []
    try:
        ours = bytes(store.serialize_cdr(expected, typename, little_endian=True))
    except Exception as error:  # noqa: BLE001 - the value does not fit the .msg types
        return [f"rosbags cannot serialize the value: {type(error).__name__}: {error}"]
    if ours != rust_bytes:
        problems.append("bytes differ: " + first_byte_difference(ours, rust_bytes))
    try:
        decoded = store.deserialize_cdr(rust_bytes, typename)
    except Exception as error:  # noqa: BLE001 - any failure to decode is the finding
        return problems + [f"rosbags cannot decode Rust's bytes: {error}"]
    problems += differences(store, typename, expected, decoded)
    return problems


def check_constants(store, rust_constants):
    ours = sorted(
        (typename, name, type_name, value)
        for typename in (f"{PACKAGE}/msg/{t}" for t in EXPECTED_TYPES)
        for name, type_name, value in constants(store, typename)
    )
    theirs = sorted((c["type"], c["name"], c["ros_type"], c["value"]) for c in rust_constants)
    if ours != theirs:
        return [f"constants differ: .msg {ours}, Rust {theirs}"]
    return []


# ---------------------------------------------------------------- direction 2: random messages

SPECIAL_FLOATS = [
    0.0, -0.0, math.inf, -math.inf, math.nan,
    5e-324, -5e-324,                      # smallest subnormal
    2.225073858507201e-308,               # largest subnormal
    2.2250738585072014e-308,              # smallest normal
    1.7976931348623157e308, -1.7976931348623157e308,
    1.0 / 3.0, -math.pi, 9.81, 1e-300, 1e300,
]
TRICKY_STRINGS = [
    "", "left_foot", "right_hand", "a" * 300, "Öl fließt", "日本語の接触", "🦿🦾", "tab\tand\nnewline",
    "quote \" and ' and \\", "  padded  ", "~!@#$%^&*()", "μ = 0.8 · √2", "null", "1e300", ".nan",
]


def random_float(rng):
    choice = rng.random()
    if choice < 0.3:
        return rng.choice(SPECIAL_FLOATS)
    if choice < 0.6:
        return rng.uniform(-10.0, 10.0)
    # Any bit pattern except NaNs (YAML carries no NaN payload; the canonical NaN is covered).
    while True:
        value = struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0]
        if not math.isnan(value):
            return value


def random_string(rng):
    if rng.random() < 0.6:
        return rng.choice(TRICKY_STRINGS)
    alphabet = [chr(c) for c in range(0x20, 0x7F)] + list("éßøλΩжщ中文字ひらがな🙂🚀")
    return "".join(rng.choice(alphabet) for _ in range(rng.randrange(0, 40)))


def random_base(rng, type_name, constants_of_type):
    if type_name == "float64":
        return random_float(rng)
    if type_name == "float32":
        with np.errstate(over="ignore"):  # out-of-range values become +-inf, still valid
            return float(np.float32(random_float(rng)))
    if type_name == "string":
        return random_string(rng)
    low, high = INT_RANGES[type_name]
    choice = rng.random()
    if constants_of_type and choice < 0.5:
        return rng.choice(constants_of_type)
    if choice < 0.7:
        return rng.choice([low, high, 0])
    return rng.randint(low, high)


def random_plain(store, typename, rng, long_sequences):
    """Random plain data for any message type, from its definition alone."""
    uint8_constants = [value for _, type_name, value in constants(store, typename) if type_name == "uint8"]

    def field(desc):
        kind, detail = desc
        if kind == Nodetype.BASE:
            return random_base(rng, detail[0], uint8_constants if detail[0] == "uint8" else [])
        if kind == Nodetype.NAME:
            return random_plain(store, detail, rng, long_sequences)
        (element_kind, element_detail), count = detail
        if kind == Nodetype.ARRAY:
            length = count
        elif long_sequences and element_kind == Nodetype.NAME and element_detail.startswith(PACKAGE):
            length = long_sequences  # e.g. 1000 knots
        else:
            length = rng.choice([0, 0, 1, 2, 3, 5])
        return [field((element_kind, element_detail)) for _ in range(length)]

    return {name: field(desc) for name, desc in fields(store, typename)}


def write_python_cases(store, python_dir, seed):
    rng = random.Random(seed)
    python_dir.mkdir(parents=True, exist_ok=True)
    cases = []
    for short in EXPECTED_TYPES:
        typename = f"{PACKAGE}/msg/{short}"
        for index in range(12):
            long_sequences = {10: 1000, 11: 40}.get(index, 0)
            data = random_plain(store, typename, rng, long_sequences)
            message = build(store, typename, data, short)
            name = f"{short}_{index}"
            le = bytes(store.serialize_cdr(message, typename, little_endian=True))
            be = bytes(store.serialize_cdr(message, typename, little_endian=False))
            (python_dir / f"{name}.le.cdr").write_bytes(le)
            (python_dir / f"{name}.be.cdr").write_bytes(be)
            # Dump the decoded message, not `data`, so the YAML holds what rosbags wrote.
            dumped = plain(store, typename, store.deserialize_cdr(le, typename))
            with open(python_dir / f"{name}.yaml", "w", encoding="utf-8") as handle:
                yaml.dump(dumped, handle, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                          allow_unicode=True, sort_keys=False, width=2**30)
            cases.append({"name": name, "type": typename, "le": f"{name}.le.cdr", "be": f"{name}.be.cdr",
                          "yaml": f"{name}.yaml"})
    (python_dir / "manifest.json").write_text(json.dumps({"cases": cases}, indent=1))
    return len(cases)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--msg-dir", required=True, type=Path)
    parser.add_argument("--rust-dir", required=True, type=Path)
    parser.add_argument("--python-dir", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=20240611)
    args = parser.parse_args()

    store = load_typestore(args.msg_dir)
    manifest = json.loads((args.rust_dir / "manifest.json").read_text())
    failures = check_constants(store, manifest["constants"])
    checked = detected = 0
    for case in manifest["cases"]:
        try:
            problems = check_rust_case(store, args.rust_dir, case)
        except Mismatch as error:
            problems = [str(error)]
        if case.get("expect", "match") == "mismatch":
            if problems:
                detected += 1
            else:
                failures.append(f"{case['name']}: deliberately inconsistent case was NOT detected")
        else:
            checked += 1
            failures += [f"{case['name']} ({case['type']}): {p}" for p in problems]
    written = write_python_cases(store, args.python_dir, args.seed)
    print(json.dumps({"rust_cases_checked": checked, "mismatches_detected": detected,
                      "python_cases_written": written, "failures": len(failures)}))
    if failures:
        print("\n".join(failures[:50]), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
