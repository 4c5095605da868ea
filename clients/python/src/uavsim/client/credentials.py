"""The credentials of sessions: join tickets, owner tokens and join secrets.

A session's id names it but is no credential. Its creator gets an *owner
token* (joins and closes it) and a *join secret* (joins only); a partner
process is handed the *join ticket* ``"<session_id>:<join_secret>"``.
"""

from __future__ import annotations

import threading

__all__ = ["CredentialStore", "make_join_ticket", "parse_join_ticket"]

#: Separates a join ticket's session id from its join secret (session ids
#: never contain it).
_TICKET_SEP = ":"


def parse_join_ticket(ticket: str) -> tuple[str, str | None]:
    """Split a join ticket ``"<session_id>:<join_secret>"`` into its parts.

    A bare session id (no ``":"``) gives ``(session_id, None)``.

    Raises:
        ValueError: an empty id, or a ticket with an empty secret.
    """
    text = str(ticket).strip()
    sid, sep, secret = text.partition(_TICKET_SEP)
    if not sid:
        raise ValueError(f"not a session id or join ticket: {ticket!r}")
    if not sep:
        return sid, None
    if not secret:
        raise ValueError(f"join ticket {ticket!r} has an empty join secret")
    return sid, secret


def make_join_ticket(session_id: str, join_secret: str | None) -> str | None:
    """The join ticket of a session, or ``None`` without its join secret."""
    return f"{session_id}{_TICKET_SEP}{join_secret}" if join_secret else None


class CredentialStore:
    """The owner tokens and join secrets one client knows, by session id.

    Thread-safe, as a :class:`uavsim.Client` is: several threads may create
    and join sessions through one client.
    """

    def __init__(self):
        """Start empty."""
        self._owner_tokens: dict[str, str] = {}
        self._join_secrets: dict[str, str] = {}
        self._lock = threading.Lock()

    def remember(self, session_id: str, owner_token: str | None = None, join_secret: str | None = None) -> None:
        """Keep the credentials given (``None`` or empty ones are skipped)."""
        with self._lock:
            if owner_token:
                self._owner_tokens[session_id] = owner_token
            if join_secret:
                self._join_secrets[session_id] = join_secret

    def owner_token(self, session_id: str) -> str | None:
        """The owner token of a session (a bare id), else ``None``."""
        with self._lock:
            return self._owner_tokens.get(session_id)

    def join_secret(self, session_id: str) -> str | None:
        """The join secret of a session (a bare id), else ``None``."""
        with self._lock:
            return self._join_secrets.get(session_id)

    def resolve(self, session: str) -> tuple[str, str | None, bool]:
        """Parse a session id or join ticket into ``(session_id, join_secret
        or None, whether the secret came from the ticket)``; a bare id gets
        the secret remembered for it."""
        sid, secret = parse_join_ticket(session)
        if secret is not None:
            return sid, secret, True
        return sid, self.join_secret(sid), False

    def forget(self, session_id: str) -> None:
        """Drop a closed session's credentials."""
        with self._lock:
            self._owner_tokens.pop(session_id, None)
            self._join_secrets.pop(session_id, None)
