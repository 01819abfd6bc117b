"""Small numeric helpers the metrics share."""

from __future__ import annotations


def percent(numerator: int, denominator: int) -> float | None:
    """100 * numerator / denominator to 2 places; None (not 0) where nothing was counted."""
    return round(100.0 * numerator / denominator, 2) if denominator else None


def flatten(tree, prefix: str = "", into_lists: bool = False) -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}: nested mappings to dotted keys; with `into_lists`, list
    items too, by index ("a.0"); other values as they are."""
    nested = (dict, list) if into_lists else (dict,)
    items = tree.items() if isinstance(tree, dict) else enumerate(tree)
    flat = {}
    for key, value in items:
        name = f"{prefix}{key}"
        if isinstance(value, nested):
            flat.update(flatten(value, f"{name}.", into_lists))
        else:
            flat[name] = value
    return flat
