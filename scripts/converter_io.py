"""What every converter of scripts/ shares: one-line failures, reading a torch file through
the restricted unpickler (scripts/safe_pickle.py), and writes that leave nothing half done
(a torch file through a temporary name; a set of JSON files renamed only once all of them
converted)."""
import json
import os
import sys

import safe_pickle


class Failure(SystemExit):
    """Ends the script with one line `PROG: message` on stderr and exit status 1."""

    def __init__(self, prog, message):
        print(f"{prog}: {message}", file=sys.stderr)
        super().__init__(1)


def first_line(error):
    text = str(error)
    return text.splitlines()[0] if text else ""


def read_torch(prog, src, allow=safe_pickle.TORCH, what="a torch file"):
    """The object in torch file `src`; any refusal or unreadable input is one line."""
    if not os.path.isfile(src):
        raise Failure(prog, f"{src}: no such file")
    try:
        import torch  # noqa: F401  (the writers need it; say so before reading)
    except ImportError:
        raise Failure(prog, "python3-torch is missing; run with Debian's /usr/bin/python3 "
                            "(scripts/setup.sh installs it)")
    try:
        return safe_pickle.load_torch(src, allow=allow)
    except safe_pickle.Refused as e:
        raise Failure(prog, str(e))
    except Exception as e:  # any unreadable input ends with one line
        raise Failure(prog, f"{src}: cannot read as {what} ({type(e).__name__}: {first_line(e)})")


def save_torch(prog, obj, dst):
    """torch.save(obj) to dst through a temporary file (nothing left behind on failure)."""
    import torch

    tmp = f"{dst}.tmp.{os.getpid()}"
    try:
        torch.save(obj, tmp)
        os.replace(tmp, dst)
    except (OSError, RuntimeError) as e:  # torch.save reports a missing folder as RuntimeError
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise Failure(prog, f"{dst}: cannot write ({getattr(e, 'strerror', None) or first_line(e)})")


class PendingJson:
    """JSON files written under temporary names and renamed together by commit(); on any
    exit before that the temporary files are removed, so no half-converted tree is left."""

    def __init__(self, prog):
        self.prog, self.pending = prog, []

    def write(self, target, data):
        tmp = f"{target}.tmp.{os.getpid()}.{len(self.pending)}"
        self.pending.append((tmp, target))
        try:
            with open(tmp, "w") as f:
                json.dump(data, f)
        except OSError as e:
            raise Failure(self.prog, f"{target}: cannot write ({e.strerror})")

    def commit(self):
        for tmp, target in self.pending:
            try:
                os.replace(tmp, target)
            except OSError as e:
                raise Failure(self.prog, f"{target}: cannot write ({e.strerror})")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for tmp, _ in self.pending:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return False
