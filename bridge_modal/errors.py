"""The project's one error type.

Every problem with user input (scenario files, CLI arguments, ROS messages and parameters) is
raised as :class:`BridgeModalError` with a message that names the offending field and value, so a
caller can catch one type and show one line.
"""


class BridgeModalError(ValueError):
    """Invalid input or an impossible request; the message names the field and the value."""
