"""`groundstation.core.ClientCore` by concern: link bookkeeping, STATUSTEXT chunks, repeated messages."""
