#!/usr/bin/python3
"""docs/ARCHITECTURE.md's recipes ("Where things go") name real files: every backquoted path
there exists in the tree (a `<name>` placeholder stands for a new file, whose folder must
exist), and each "Touches N existing files (...)" lists N existing paths."""
import os
import re
import sys
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
QUOTED = re.compile(r"`([^`\s]+)`")
TOUCHES = re.compile(r"Touches (\d+) existing files \(([^)]*)\)")
PATHLIKE = re.compile(r"^[\w.<>][\w.<>-]*(/[\w.<>-]*)+$|^[\w-]+\.(h|cc|py|md|yaml|txt)$")


def recipes(text):
    """The text of the section "## Where things go", up to the next section."""
    start = text.index("## Where things go")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def named_paths(section):
    return sorted({p.rstrip(".,;:") for p in QUOTED.findall(section) if PATHLIKE.match(p)})


def missing(paths, root=ROOT):
    """The paths that do not exist; for a placeholder, the folder it would go in."""
    out = []
    for path in paths:
        probe = os.path.dirname(path) if "<" in path else path
        if not os.path.exists(os.path.join(root, probe)):
            out.append(path)
    return out


def touch_counts(section):
    """(stated count, paths listed) of every "Touches N existing files (...)"."""
    section = " ".join(section.split())
    return [(int(n), QUOTED.findall(listed)) for n, listed in TOUCHES.findall(section)]


class DocsTest(unittest.TestCase):
    def setUp(self):
        with open(os.path.join(ROOT, "docs", "ARCHITECTURE.md")) as f:
            self.section = recipes(f.read())

    def test_every_named_file_exists(self):
        paths = named_paths(self.section)
        self.assertIn("src/srpose/features/registry.cc", paths)
        self.assertEqual(missing(paths), [])

    def test_each_recipe_counts_the_files_it_lists(self):
        counts = touch_counts(self.section)
        self.assertEqual(len(counts), 3)  # detector, dataset, loss term
        for stated, listed in counts:
            self.assertEqual(stated, len(listed), listed)
            self.assertEqual(missing(listed), [], listed)

    def test_a_missing_file_or_a_wrong_count_is_found(self):
        self.assertEqual(missing(["src/srpose/features/nope.cc", "src/srpose/features/<name>.h",
                                  "nowhere/<name>.h"]),
                         ["src/srpose/features/nope.cc", "nowhere/<name>.h"])
        self.assertEqual(touch_counts("Touches 2 existing files (`a.h`)."), [(2, ["a.h"])])


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:])
