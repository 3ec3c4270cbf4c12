"""Message access for the kit's own record scanners (damaged ROS 1 bags, mcap files without an end).

Both scanners index every message as a row ``[log_time_ns, connection_id,
chunk, offset, length]`` (``chunk = -1``: the bytes sit in the file itself at
``offset``) and decompress one chunk at a time; this mixin serves messages
from that index the way rosbags' readers do.
"""

from __future__ import annotations

import numpy as np


class IndexedMessages:
    """Mixin: ``messages`` and ``close`` over ``self._index`` (M, 5) int64, ``self._chunk(i)`` and ``self.path``."""

    def messages(self, connections, start: int | None = None, stop: int | None = None):
        """Yield ``(connection, log_time_ns, raw bytes)`` for ``connections`` in ``[start, stop)``, in file order."""
        ids = np.asarray([c.id for c in connections], dtype=np.int64)
        by_id = {c.id: c for c in connections}
        idx = self._index
        mask = np.isin(idx[:, 1], ids)
        if start is not None:
            mask &= idx[:, 0] >= start
        if stop is not None:
            mask &= idx[:, 0] < stop
        for t, cid, chunk, off, n in idx[mask].tolist():
            if chunk >= 0:
                raw = self._chunk(chunk)[off : off + n]
            else:
                with open(self.path, "rb") as f:
                    f.seek(off)
                    raw = f.read(n)
            yield by_id[cid], t, raw

    def close(self) -> None:
        """Drop the decompressed chunk held in memory."""
        self._cache = (-1, b"")
