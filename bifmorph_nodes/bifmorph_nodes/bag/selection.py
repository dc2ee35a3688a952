"""Which topics a recorder records or a replay republishes: include/exclude regexes."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..core.validation import ParameterError

#: rosbag2 does not record these by default either: logging and parameter
#: events of every node, which are not part of an interrogation.
DEFAULT_EXCLUDE = r"/rosout|/parameter_events"


def _compile(name: str, pattern: str) -> re.Pattern | None:
    if not isinstance(pattern, str):
        raise ParameterError(f"{name} must be a regular expression string, got {pattern!r}")
    if pattern == "":
        return None
    try:
        return re.compile(pattern)
    except re.error as error:
        raise ParameterError(
            f"{name} must be a valid regular expression, got {pattern!r} ({error})") from None


@dataclass(frozen=True)
class TopicSelection:
    """Topics whose full name matches ``include`` and does not match ``exclude``.

    Both are Python regular expressions matched against the whole topic name
    (as rosbag2's ``--regex``/``--exclude-regex``); an empty pattern means
    "everything" for ``include`` and "nothing" for ``exclude``.

    Raises
    ------
    ParameterError
        If a pattern is not a valid regular expression.
    """

    include: str = ".*"
    exclude: str = DEFAULT_EXCLUDE
    _include: re.Pattern | None = field(init=False, repr=False, compare=False)
    _exclude: re.Pattern | None = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_include", _compile("include", self.include))
        object.__setattr__(self, "_exclude", _compile("exclude", self.exclude))

    def matches(self, topic: str) -> bool:
        """True if ``topic`` is selected."""
        if self._include is not None and not self._include.fullmatch(topic):
            return False
        return self._exclude is None or not self._exclude.fullmatch(topic)
