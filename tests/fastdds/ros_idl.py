"""The IDL of the node's interfaces as rmw_fastrtps names them on the wire.

ROS 2 turns each .msg into IDL with rosidl (`rosidl_adapter`, the first step of
`rosidl_generate_interfaces`); rmw_fastrtps then registers every type in the DDS
namespace `pkg::msg::dds_::Name_` (services: `pkg::srv::dds_::Name_Request_` and
`_Response_`). This script runs the same two steps with Debian's rosidl (system
python3: python3-rosidl) and writes one IDL file in that naming for fastddsgen:

    rosidl_adapter: msg/*.msg, tests/fastdds/interfaces/**/*.{msg,srv} -> IDL
    rosidl_parser:  IDL -> structures -> `module pkg { module msg { module dds_ {
                    struct Name_ {...}; }; }; };` in dependency order

Usage: /usr/bin/python3 ros_idl.py REPO_ROOT OUT.idl

The centroidal_msgs types come from the repository's msg/ (the contract); the few
standard ROS types they and the SetParameters service use (builtin_interfaces,
std_msgs, geometry_msgs, rcl_interfaces) are copied verbatim, as fields, from their
ROS 2 definitions into tests/fastdds/interfaces/, since Debian ships no ROS 2 message
packages.
"""

import pathlib
import sys
import tempfile

from rosidl_adapter.msg import convert_msg_to_idl
from rosidl_adapter.srv import convert_srv_to_idl
from rosidl_parser import definition as d
from rosidl_parser.parser import parse_idl_file

# Plain IDL names fastddsgen 2.3 accepts for rosidl's basic types (same wire sizes).
BASIC = {
    "boolean": "boolean",
    "octet": "octet",
    "char": "char",
    "uint8": "octet",
    "int8": "char",
    "int16": "short",
    "uint16": "unsigned short",
    "int32": "long",
    "uint32": "unsigned long",
    "int64": "long long",
    "uint64": "unsigned long long",
    "float": "float",
    "double": "double",
    "long double": "long double",
}


def dds_name(t: d.NamespacedType) -> str:
    """`pkg::msg::Name` -> `pkg::msg::dds_::Name_` (rmw_fastrtps' type names)."""
    return "::".join(list(t.namespaces) + ["dds_", t.name + "_"])


def idl_type(t) -> str:
    if isinstance(t, d.BasicType):
        return BASIC[t.typename]
    if isinstance(t, d.BoundedString):
        return f"string<{t.maximum_size}>"
    if isinstance(t, d.UnboundedString):
        return "string"
    if isinstance(t, (d.UnboundedWString, d.BoundedWString)):
        return "wstring"
    if isinstance(t, d.NamespacedType):
        return dds_name(t)
    if isinstance(t, d.BoundedSequence):
        return f"sequence<{idl_type(t.value_type)}, {t.maximum_size}>"
    if isinstance(t, d.UnboundedSequence):
        return f"sequence<{idl_type(t.value_type)}>"
    raise ValueError(f"unsupported type {t!r}")


def referenced(t):
    """The NamespacedTypes a member type needs declared first."""
    while isinstance(t, d.AbstractNestedType):
        t = t.value_type
    return [t] if isinstance(t, d.NamespacedType) else []


def member_decl(m: d.Member) -> str:
    if isinstance(m.type, d.Array):
        return f"{idl_type(m.type.value_type)} {m.name}[{m.type.size}];"
    return f"{idl_type(m.type)} {m.name};"


def to_idl_files(root: pathlib.Path, work: pathlib.Path):
    """Runs rosidl_adapter over every interface; yields (package, idl path)."""
    sources = [("centroidal_msgs", root, p.relative_to(root)) for p in sorted((root / "msg").glob("*.msg"))]
    deps = root / "tests/fastdds/interfaces"
    for pkg_dir in sorted(p for p in deps.iterdir() if p.is_dir()):
        for p in sorted(pkg_dir.glob("*/*.*")):
            sources.append((pkg_dir.name, pkg_dir, p.relative_to(pkg_dir)))
    for package, package_dir, rel in sources:
        out = work / package / rel.parent
        out.mkdir(parents=True, exist_ok=True)
        convert = convert_srv_to_idl if rel.suffix == ".srv" else convert_msg_to_idl
        idl = convert(package_dir, package, rel, out)
        yield out.parent, idl.relative_to(out.parent)


def main():
    root, target = pathlib.Path(sys.argv[1]).resolve(), pathlib.Path(sys.argv[2])
    messages = {}  # dds name -> rosidl Message
    with tempfile.TemporaryDirectory() as tmp:
        for base, rel in to_idl_files(root, pathlib.Path(tmp)):
            content = parse_idl_file(d.IdlLocator(base, rel)).content
            found = list(content.get_elements_of_type(d.Message))
            for service in content.get_elements_of_type(d.Service):
                found += [service.request_message, service.response_message]
            for message in found:
                messages[dds_name(message.structure.namespaced_type)] = message

    # Dependency order: a struct after every struct its members use.
    order, done = [], set()

    def visit(name, stack=()):
        if name in done:
            return
        if name in stack:
            raise ValueError(f"recursive types: {stack + (name,)}")
        if name not in messages:
            raise ValueError(f"{name} is used but not defined (add it to tests/fastdds/interfaces)")
        for m in messages[name].structure.members:
            for t in referenced(m.type):
                visit(dds_name(t), stack + (name,))
        done.add(name)
        order.append(name)

    for name in sorted(messages):
        visit(name)

    lines = [
        "// Generated by tests/fastdds/ros_idl.py from msg/ and tests/fastdds/interfaces/",
        "// (rosidl_adapter + rosidl_parser); type names as rmw_fastrtps registers them.",
        "",
    ]
    for name in order:
        message = messages[name]
        *namespaces, _dds, struct = name.split("::")
        lines.append(" ".join(f"module {n} {{" for n in namespaces + ["dds_"]))
        if message.constants:
            lines.append(f"  module {struct}Constants {{")
            for c in message.constants:
                value = c.value if not isinstance(c.value, bool) else str(c.value).upper()
                if isinstance(c.type, d.AbstractString):
                    value = '"' + str(c.value).replace('"', '\\"') + '"'
                lines.append(f"    const {idl_type(c.type)} {c.name} = {value};")
            lines.append("  };")
        lines.append(f"  struct {struct} {{")
        for m in message.structure.members:
            lines.append(f"    {member_decl(m)}")
        lines.append("  };")
        lines.append(" ".join("};" for _ in namespaces + ["dds_"]))
        lines.append("")
    target.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
