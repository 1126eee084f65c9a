"""The one base of roboreel's errors: what a user can act on, as opposed to a bug.

Every package may import ``schemas`` (ARCHITECTURE.md section 1), so the base lives here and every
error class of roboreel derives from it, keeping a builtin base too where callers catch that
(``class EpisodeReadError(RoboreelError, OSError)``). The ``reel`` command prints a RoboreelError as
one line and exits 2; any other exception is a bug and keeps its traceback. So a RoboreelError's
message names the thing (file, topic, setting, node) and the fix.
"""

from __future__ import annotations


class RoboreelError(Exception):
    """A problem the user can fix; the message says which thing and how."""
