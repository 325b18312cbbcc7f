"""The one error type of the contract."""


class MessageError(ValueError):
    """A message or array does not match the contract; the text names the offending field."""
