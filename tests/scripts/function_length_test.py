#!/usr/bin/python3
"""No function of the libraries, the CLI, the Python module or the examples is over 60 lines,
except the parsers listed in PARSERS (a state machine over a file format reads best as one
switch). A function is a brace block whose head ends like a signature (`) {`, `) const {`,
...) outside any other function; lambdas, control blocks and class bodies are not counted
on their own. Lines are counted from the head's line to the closing brace's."""
import os
import re
import sys
import tempfile
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FOLDERS = ("src", "python", "examples")
LIMIT = 60
PARSERS = {  # (file, function): why it stays whole
    ("src/srpose/core/pickle_check.cc", "Step"): "the pickle opcode machine, one case each",
    ("src/srpose/core/npz.cc", "ParseNpy"): "the .npy header parser",
}

COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
RAW_STRING = re.compile(r'R"([^(\s]*)\(.*?\)\1"', re.S)
STRING = re.compile(r'"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'')
SIGNATURE_END = re.compile(r"\)\s*(?:const|override|final|noexcept|mutable|\s)*(?:->[^{;]*)?$")
CONTROL = re.compile(r"\b(?:if|for|while|switch|catch)\s*\(")
LAMBDA = re.compile(r"\]\s*(?:\([^{;]*\))?\s*(?:mutable\s*)?(?:->[^{;]*)?$")
NAME = re.compile(r"([A-Za-z_~][\w:~]*)\s*\($")


def blank(match):
    """The match replaced by its newlines only, so that line numbers stay."""
    return "\n" * match.group(0).count("\n")


def strip(text):
    return STRING.sub('""', RAW_STRING.sub(blank, COMMENT.sub(blank, text)))


def function_name(head):
    """The name before the signature's opening parenthesis (at depth 0)."""
    depth = 0
    for i in range(len(head) - 1, -1, -1):
        if head[i] == ")":
            depth += 1
        elif head[i] == "(":
            depth -= 1
            if depth == 0:
                m = NAME.search(head[: i + 1])
                return m.group(1).split("::")[-1] if m else "?"
    return "?"


def is_function(head):
    """Whether a block whose text before `{` is `head` is a function body."""
    tail = head.rstrip()
    if not SIGNATURE_END.search(tail) or LAMBDA.search(tail):
        return False
    # The statement's own parenthesis: `if (...) {` and friends are control blocks.
    depth, start = 0, len(tail)
    for i in range(len(tail) - 1, -1, -1):
        depth += {")": 1, "(": -1}.get(tail[i], 0)
        if depth == 0 and tail[i] == "(":
            start = i
            break
    return not CONTROL.search(tail[max(0, start - 8): start + 1]) and not tail[:start].rstrip().endswith(("=", "return"))


def long_functions(path, limit=LIMIT):
    """[(lines, first line, name)] of the functions in `path` over `limit` lines."""
    with open(path) as f:
        text = strip(f.read())
    found, stack, line, head_start = [], [], 1, 0
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c == "{":
            head = text[head_start:i]
            inside = any(is_fn for is_fn, _, _ in stack)
            stack.append((not inside and is_function(head), line, function_name(head.rstrip())))
            head_start = i + 1
        elif c == "}":
            if stack:
                is_fn, first, name = stack.pop()
                if is_fn and line - first + 1 > limit:
                    found.append((line - first + 1, first, name))
            head_start = i + 1
        elif c == ";":
            head_start = i + 1
    return found


def violations(root=ROOT):
    out, exempt_seen = [], set()
    for folder in FOLDERS:
        for sub, _, files in os.walk(os.path.join(root, folder)):
            for f in sorted(files):
                if not f.endswith(".cc"):
                    continue
                path = os.path.join(sub, f)
                rel = os.path.relpath(path, root)
                for lines, first, name in long_functions(path):
                    if (rel, name) in PARSERS:
                        exempt_seen.add((rel, name))
                    else:
                        out.append(f"{rel}:{first}: {name} is {lines} lines (limit {LIMIT})")
    return out, exempt_seen


class FunctionLengthTest(unittest.TestCase):
    def test_no_function_outside_the_parsers_is_over_the_limit(self):
        found, _ = violations()
        self.assertEqual(found, [])

    def test_the_exempt_parsers_are_still_long(self):
        """An exemption that no longer applies is removed, not kept."""
        _, seen = violations()
        self.assertEqual(sorted(seen), sorted(PARSERS))

    def test_the_scanner_counts_functions_not_blocks(self):
        body = "".join(f"  x += {i};  // {{ not a block\n" for i in range(LIMIT - 2))
        source = (
            "namespace a {\n"
            f"int Short(int x) {{\n{body}}}\n"  # exactly LIMIT lines
            f"int Long(int x) const {{\n  if (x) {{\n{body}  }}\n}}\n"  # LIMIT + 2
            "struct S {\n"
            f"  void Method() override {{\n    auto f = [&](int y) {{\n{body}    }};\n  }}\n"
            "};\n"
            f"const char* k = R\"(\n{body})\";\n"
            "}  // namespace a\n")
        with tempfile.NamedTemporaryFile("w", suffix=".cc", delete=False) as f:
            f.write(source)
        try:
            found = long_functions(f.name)
        finally:
            os.remove(f.name)
        self.assertEqual([(n, lines) for lines, _, n in found], [("Long", LIMIT + 2),
                                                                 ("Method", LIMIT + 2)])


if __name__ == "__main__":
    sys.exit(unittest.main())
