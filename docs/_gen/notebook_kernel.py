"""Execute a notebook headless on a kernel that talks over local IPC sockets.

nbclient's default kernel listens on TCP and prints a warning that its traffic is not
encrypted. A kernel started by this process for this process has no reason to use the network:
its sockets are files in a private temporary folder, removed with the manager. Used by the site's
hooks (the tour notebook page) and by ``tests/test_notebook.py``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from jupyter_client.manager import AsyncKernelManager
from nbclient import NotebookClient


class IpcKernelManager(AsyncKernelManager):
    """A kernel manager whose kernel's sockets are files in a private temporary folder."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._socket_dir = tempfile.TemporaryDirectory(prefix="ftsmc-kernel-")
        self.transport = "ipc"
        self.ip = str(Path(self._socket_dir.name) / "kernel")


def execute(notebook, folder: str | Path, timeout: float = 600) -> None:
    """Run every cell of ``notebook`` (an nbformat node, changed in place) with ``folder`` as
    its working directory; a cell that raises raises ``nbclient``'s CellExecutionError."""
    NotebookClient(
        notebook,
        timeout=timeout,
        kernel_name="python3",
        kernel_manager_class=IpcKernelManager,
        resources={"metadata": {"path": str(folder)}},
    ).execute()
