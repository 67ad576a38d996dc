#!/usr/bin/python3
"""The layering of srpose, checked from the sources: every `#include "..."` of a library's
files must name a header of that library or of one it links (directly or through the
libraries it links), as declared by srpose_library(NAME ... DEPS ...) in the CMakeLists.
The build enforces the same (each library exports only its own headers); this test names
the offending file and line, and also fails on a cycle in the declared links."""
import os
import re
import sys
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
LIBRARY = re.compile(r"srpose_library\(\s*(\w+)(.*?)\)", re.S)
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def read(path):
    with open(path) as f:
        return f.read()


def declared_libraries(root=ROOT):
    """{target: (folder, header prefix, set of srpose_* deps, extra headers)}."""
    libraries = {}
    for folder, _, files in os.walk(root):
        if "CMakeLists.txt" not in files or os.sep + "build" in folder or "/tests" in folder:
            continue
        text = read(os.path.join(folder, "CMakeLists.txt"))
        for name, args in LIBRARY.findall(text):
            words = args.split()
            section, deps, headers = None, set(), set()
            for w in words:
                if w in ("SOURCES", "DEPS", "HEADERS"):
                    section = w
                elif section == "DEPS" and w.startswith("srpose_"):
                    deps.add(w)
                elif section == "HEADERS":
                    headers.add(w)
            rel = os.path.relpath(folder, root)
            prefix = os.path.relpath(folder, os.path.join(root, "src")) if rel.startswith("src") else rel
            libraries[name] = (folder, prefix.replace(os.sep, "/") + "/", deps, headers)
    return libraries


def closure(libraries, name, seen=()):
    if name in seen:
        raise AssertionError("link cycle: " + " -> ".join(seen + (name,)))
    out = set()
    for dep in libraries[name][2]:
        out |= {dep} | closure(libraries, dep, seen + (name,))
    return out


def owner(libraries, header):
    for name, (_, prefix, _, extra) in libraries.items():
        if header.startswith(prefix) or header in extra:
            return name
    return None


def violations(libraries):
    found = []
    for name, (folder, _, _, _) in libraries.items():
        allowed = closure(libraries, name) | {name}
        for sub, _, files in os.walk(folder):
            for f in sorted(files):
                if not f.endswith((".h", ".cc")):
                    continue
                path = os.path.join(sub, f)
                text = read(path)
                for m in INCLUDE.finditer(text):
                    lib = owner(libraries, m.group(1))
                    if lib and lib not in allowed:
                        line = text.count("\n", 0, m.start()) + 1
                        found.append(f"{os.path.relpath(path, ROOT)}:{line}: includes "
                                     f"{m.group(1)} of {lib}, which {name} does not link")
    return found


SYSTEM_INCLUDE = re.compile(r'^\s*#\s*include\s+<([^>]+)>', re.M)


def include_closure(header):
    """Every system header reached from `header` through the repository's own headers."""
    seen, system, todo = set(), set(), [header]
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        text = read(path)
        system |= set(SYSTEM_INCLUDE.findall(text))
        for name in INCLUDE.findall(text):
            for base in (os.path.join(ROOT, "src"), ROOT):
                candidate = os.path.join(base, name)
                if os.path.isfile(candidate):
                    todo.append(candidate)
                    break
    return system


LAYER_LIST = re.compile(r"foreach\(layer ([^)]*)\)")


def layer_order(root=ROOT):
    """The layer folders (under src/srpose/) in the order the top CMakeLists adds them."""
    return LAYER_LIST.search(read(os.path.join(root, "CMakeLists.txt"))).group(1).split()


def folder_arrows(libraries):
    """{(from folder, to folder)}: the layer folders whose files include another's headers."""
    arrows = set()
    for name, (folder, _, _, _) in libraries.items():
        for sub, _, files in os.walk(folder):
            for f in files:
                if not f.endswith((".h", ".cc")):
                    continue
                for header in INCLUDE.findall(read(os.path.join(sub, f))):
                    lib = owner(libraries, header)
                    if lib and lib != name:
                        arrows.add((os.path.basename(folder), os.path.basename(libraries[lib][0])))
    return arrows


class LayersTest(unittest.TestCase):
    def test_the_folders_are_the_layers_in_link_order(self):
        """Every library is a folder of src/srpose/, added bottom-up: a layer links only
        layers added before it, so the include graph drawn folder by folder points down."""
        libraries = declared_libraries()
        order = layer_order()
        folders = {os.path.relpath(v[0], os.path.join(ROOT, "src", "srpose")): k
                   for k, v in libraries.items()}
        self.assertEqual(sorted(folders), sorted(order))
        position = {folders[f]: i for i, f in enumerate(order)}
        for name, (_, _, deps, _) in libraries.items():
            for dep in deps:
                self.assertLess(position[dep], position[name], f"{name} links {dep}, added later")
        rank = {f: i for i, f in enumerate(order)}
        up = sorted((a, b) for a, b in folder_arrows(libraries) if rank[b] >= rank[a])
        self.assertEqual(up, [])


    def test_every_include_is_of_a_linked_layer(self):
        libraries = declared_libraries()
        self.assertIn("srpose_core", libraries)
        self.assertIn("srpose_datasets", libraries)
        self.assertEqual(violations(libraries), [])

    def test_an_include_up_the_layers_is_found(self):
        libraries = declared_libraries()
        core_folder = libraries["srpose_core"][0]
        probe = os.path.join(core_folder, "layers_probe_test_only.h")
        with open(probe, "w") as f:
            f.write('#pragma once\n#include "srpose/model/srpose_model.h"\n')
        try:
            found = violations(libraries)
        finally:
            os.remove(probe)
        self.assertEqual(len(found), 1, found)
        self.assertIn("layers_probe_test_only.h:2: includes srpose/model/srpose_model.h of "
                      "srpose_model, which srpose_core does not link", found[0])

    def test_the_public_header_does_not_pull_in_yaml(self):
        system = include_closure(os.path.join(ROOT, "src", "srpose", "srpose.h"))
        self.assertIn("opencv2/core.hpp", system)
        self.assertEqual([h for h in system if h.startswith("yaml-cpp")], [])

    def test_the_api_header_belongs_to_the_api(self):
        self.assertEqual(owner(declared_libraries(), "srpose/srpose.h"), "srpose_api")


if __name__ == "__main__":
    sys.exit(unittest.main())
