"""The embedded session store: teaching sessions in one SQLite file (WAL mode).

See :class:`Store`. Events are kept as their session-file lines
(:func:`bayesteach.session.event_to_json`), so a stored session exports to exactly the file
:func:`bayesteach.session.write_session` writes.
"""

from bayesteach.store.db import (
    APPLICATION_ID,
    SCHEMA_VERSION,
    SessionInfo,
    Store,
    StoreError,
    UnknownSessionError,
    default_db_path,
)

__all__ = [
    "APPLICATION_ID",
    "SCHEMA_VERSION",
    "SessionInfo",
    "Store",
    "StoreError",
    "UnknownSessionError",
    "default_db_path",
]
