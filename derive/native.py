"""What C++ libraries print past Python (urdfdom, console_bridge, assimp): captured at the file
descriptor, so a parse failure is one line of ifpc's and not their chatter."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile


@contextlib.contextmanager
def native_stderr(sink: list[str]):
    """Capture what C++ libraries (urdfdom, console_bridge) write to file descriptor 2 while the
    block runs, and append it to `sink`, so a parse failure is one line and not their chatter."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            sink.append(tmp.read().decode(errors="replace"))
