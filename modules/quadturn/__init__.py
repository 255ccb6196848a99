"""quadturn: turning control for trotting quadrupeds (Lee & Park, HUNTER) as an FMI 2.0 co-simulation."""

__version__ = "0.2.0"

FIELD_DOCSTRINGS = True
"""Whether the pydantic models of scenario and sweep files, when first imported, read their fields' docstrings
(pydantic's ``use_attribute_docstrings``: the descriptions of :mod:`quadturn.schema`'s JSON Schemas). The console
script turns it off for every command but ``quadturn schema``: reading them costs each start-up 20-30 ms."""
