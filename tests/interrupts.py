"""Start a command as a user's terminal would, so that a test can press Ctrl-C at it.

A shell without job control starts its background jobs with SIGINT ignored, and the ignore is
inherited (CI runners, ``nohup``, ``cmd &`` in a script); Python then installs no
KeyboardInterrupt handler and a SIGINT sent to the child is lost. The child here gets SIGINT's
default back before it executes, so Python installs its handler as under a terminal.
"""

from __future__ import annotations

import signal
import subprocess


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen_interruptible(args: list[str], **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(args, **kwargs)`` with SIGINT at its default in the child."""
    return subprocess.Popen(args, preexec_fn=_default_sigint, **kwargs)
