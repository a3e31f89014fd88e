#!/usr/bin/python3
"""Checks that no object compiled with an ISA's flags defines a global function outside that ISA's
namespace.

An inline function or template instance that such an object emits out of line is a weak symbol;
the baseline objects may emit the same one, and the linker keeps whichever copy it meets first. If
it keeps the AVX-512 copy, every caller runs AVX-512 instructions, and the library dies with
SIGILL on an AVX2-only CPU: nothing on a machine that has AVX-512 would notice. A global function
in the ISA's own namespace (lasernet::kernels::detail::<isa>::), or a template instance whose
arguments name it, exists once per ISA and is safe; a local symbol (the anonymous namespace) is
each object's own.

usage: isa_objects_keep_their_code.py --nm NM --isa NAMESPACE OBJECT... [--isa NAMESPACE OBJECT...]
"""

import argparse
import subprocess
import sys


def parse():
    parser = argparse.ArgumentParser(description="ISA objects define no global function outside their ISA's namespace")
    parser.add_argument("--nm", required=True)
    parser.add_argument(
        "--isa", action="append", nargs="+", required=True, help="NAMESPACE OBJECT...: an ISA and its objects"
    )
    args = parser.parse_args()
    if any(len(group) < 2 for group in args.isa):
        parser.error("every --isa needs a namespace and at least one object")
    return args.nm, [(group[0], group[1:]) for group in args.isa]


def global_symbols(nm, path):
    """(type, demangled name) of every symbol PATH defines with global or weak binding."""
    result = subprocess.run([nm, "--defined-only", "-C", path], capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"{nm} {path}: {result.stderr.strip() or 'exit status ' + str(result.returncode)}")
    symbols = []
    for line in result.stdout.splitlines():
        fields = line.split(" ", 2)
        if len(fields) == 3 and fields[1].isupper():
            symbols.append((fields[1], fields[2]))
    return symbols


def main():
    nm, groups = parse()
    escaped, checked = [], 0
    for namespace, objects in groups:
        own = f"lasernet::kernels::detail::{namespace}::"
        for path in objects:
            symbols = global_symbols(nm, path)
            # An ISA object exports at least its variant's descriptor or entry points; nothing found
            # means nm read nothing useful, and the check below would pass without having looked.
            if not symbols:
                sys.exit(f"{path}: {nm} lists no global symbol (is this an object file of ISA {namespace}?)")
            names = [name for kind, name in symbols if kind in ("T", "W")]
            checked += len(names)
            escaped += [f"{path}: {name}" for name in names if own not in name]
    if escaped:
        print(
            "functions compiled with an ISA's flags but linkable by any caller (the linker may pick "
            "this copy for the baseline code too); give them internal linkage or move them into the "
            "ISA's namespace:",
            *escaped,
            sep="\n  ",
        )
        sys.exit(1)
    print(f"{checked} global functions in {sum(len(o) for _, o in groups)} ISA objects, each in its ISA's namespace")


if __name__ == "__main__":
    main()
