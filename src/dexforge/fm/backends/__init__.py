"""Model backends. Each turns an :class:`~dexforge.fm.types.FMRequest` into text + token usage."""
