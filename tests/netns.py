"""Running a command on a machine with no network: its own network namespace, holding only loopback.

The course promises to work offline (nothing is downloaded at run time). The tests that check it run the
thing in a namespace made by ``unshare -n`` (root, util-linux's ``unshare`` and iproute2's ``ip``), where
every address but 127.0.0.1 is unreachable, so a download that the code still attempts fails there as it
would on a student's offline laptop.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess

# prefix of a command line: a new network namespace, its loopback up, then the command
OFFLINE = ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$@"', "sh"]


def can_go_offline() -> bool:
    """Whether this machine can make a namespace without network (root, unshare and ip present and allowed)."""
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return False
    return subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode == 0


def online(host: str = "gitlab.kitware.com") -> bool:
    """Whether ``host`` (where trame-vtklocal would download from) answers on port 443 within 5 s."""
    try:
        socket.create_connection((host, 443), timeout=5).close()
        return True
    except OSError:
        return False
